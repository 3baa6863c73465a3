"""The benchmark's figure stage: Fig. 3/4/5 with the main predictor, curves of every run, Fig. 6 copies."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from semsight_bench.benchmark.config import BenchmarkConfig
from semsight_bench.figure_data import write_figures
from semsight_bench.lightning.checkpoint import load_predictor


def benchmark_figures(cfg: BenchmarkConfig, data_dir: Path, paths: Any,
                      results: list[dict[str, Any]]) -> list[Path]:
    learned = [r for r in results if r.get("train_seconds", 0) > 0]
    # the figures show the first learned run with unexplored supervision, else the first learned one
    main = next((r for r in learned if r.get("supervision") == "unexplored"), learned[0] if learned else None)
    model = load_predictor(paths.resolve(main["checkpoint"]), main["model"], device="auto") if main else None
    logs = {r["name"] + (f" s{r['seed']}" if len(cfg.seeds) > 1 else ""): paths.resolve(r["metrics_csv"])
            for r in learned if paths.resolve(r["metrics_csv"]).is_file()}
    samples = {"samples": int(cfg.figures["samples"])} if "samples" in cfg.figures else {}  # else its default
    written = write_figures(paths.figures, data_dir, model, logs,
                            model_name=main["name"] if main else "model", **samples)
    for png in sorted(paths.navigation.glob("*.png"))[:2]:  # Fig. 6 trajectories from `navigate --render`
        dest = paths.figures / f"fig6_{png.name}"
        shutil.copyfile(png, dest)
        written.append(dest)
    return written
