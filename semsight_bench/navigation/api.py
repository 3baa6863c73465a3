"""The navigation library entry point: `run_navigation` on a generated dataset split.

One call does what `semsight-bench navigate` does (the command and the benchmark call it): load the
split's layouts and the dataset's `SimConfig` (the movement model), draw the seeded episode list
(or reuse ``episodes_file``), run ``config.policies`` on it, summarise, write the result JSON to
``out`` (and ``config.render`` trajectory PNGs next to it) and return the `NavResults`.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from semsight_bench.errors import UserError
from semsight_bench.floorplans.frame import frame_of
from semsight_bench.navigation.config import NavigationConfig
from semsight_bench.navigation.data import load_split_plans
from semsight_bench.navigation.episodes import load_episodes, make_episodes
from semsight_bench.navigation.policies import make_policy
from semsight_bench.navigation.records import NavResults, write_results
from semsight_bench.navigation.render import write_figures
from semsight_bench.navigation.runner import make_predictor, model_device, run_policies
from semsight_bench.sim import SimConfig


def run_navigation(data_dir: str | Path, split: str = "test", config: NavigationConfig | None = None,
                   predictor: Any = None, episodes_file: str | Path | None = None,
                   out: str | Path | None = None, meta: dict[str, Any] | None = None,
                   sim: SimConfig | None = None) -> NavResults:
    """Run the navigation protocol; ``predictor`` (a model mapping (x, q) to (global, target) logits) steers
    ``semsight`` unless ``config.pq_source == "truth"``; ``meta`` is recorded in the result's config; ``sim``
    replaces the dataset's sensor and motion (the sensor sweep runs the same plans at several ranges)."""
    config = (config or NavigationConfig()).validate()
    data_dir = Path(data_dir)
    plans, sim_config, manifest = load_split_plans(data_dir, split, config.layouts)
    sim_config = sim or sim_config
    frame = frame_of(manifest.config, f"{data_dir}/manifest.json")
    if frame.jitter:
        raise UserError(f"{data_dir}/manifest.json: config.frame.jitter is {frame.jitter}: a jittered "
                        "dataset checks the placement invariance of predictions; navigation places each "
                        "episode's start at the canvas centre and needs an unjittered dataset")
    if episodes_file is not None:
        episodes = load_episodes(episodes_file)
        episodes.check_plans(plans, str(episodes_file))
        if episodes.sim != sim_config.to_dict():
            raise UserError(f"{episodes_file}: made with another sim config than {data_dir}")
    else:
        source = {"data": str(data_dir), "split": split, "layouts": len(plans)}
        episodes = make_episodes(plans, config.episodes, config.seed, sim_config, config.max_steps, source,
                                 frame=frame)
    agent_predictor = make_predictor(config.pq_source, predictor, config.batch_size, config.precision)
    if "semsight" in config.policies and agent_predictor is None:
        raise UserError(f"--pq-source {config.pq_source}: the semsight policy needs a predictor "
                        "(a checkpoint or model), or use --pq-source truth")
    policies = [make_policy(n, config) for n in config.policies]
    keep = {e.index for e in episodes.episodes[: config.render]}
    t0 = time.perf_counter()
    records, traces, stats = run_policies(plans, episodes, policies, sim_config, agent_predictor,
                                          config.lockstep, keep)
    elapsed = time.perf_counter() - t0
    device = None
    if predictor is not None and hasattr(predictor, "parameters") and config.pq_source != "truth":
        device = str(model_device(predictor))
    run_config = {
        "protocol": 2, "data": str(data_dir), "split": split, "navigation": config.to_dict(),
        "policies": [p.config() for p in policies],
        "model": None if predictor is None or config.pq_source == "truth" else type(predictor).__name__,
        "device": device,
        "precision": getattr(getattr(agent_predictor, "precision_choice", None), "to_dict", dict)(),
        "max_steps": episodes.max_steps, "seed": episodes.seed, "sim": sim_config.to_dict(),
        "timing": {**stats.to_json(), "total_s": elapsed}, **(meta or {}),
    }
    results = NavResults(episodes, records, run_config, traces, stats)
    if out is not None:
        out = Path(out)
        if out.is_dir():
            raise UserError(f"--out {out}: is a directory, expected a JSON file path")
        write_results(out, results)
        if config.render:
            write_figures(out.parent, lambda e: e.plan(plans).labels, episodes.episodes[: config.render],
                          traces, prefix=out.stem)
    return results
