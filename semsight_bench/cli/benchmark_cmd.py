"""`semsight-bench benchmark`: the main job from one YAML (data, training, tests, navigation, report)."""

from __future__ import annotations

import argparse
from pathlib import Path

from semsight_bench.errors import UserError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("benchmark", description=__doc__,
                       help="run a whole benchmark from one YAML (reuses finished stages on rerun)")
    p.add_argument("--config", required=True, type=Path,
                   help="benchmark YAML, e.g. configs/benchmark/quick.yaml")
    p.add_argument("--out", type=Path, help="output directory (results.md, results.csv, runs, figures); "
                                            "required unless --dry-run")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one field of the resolved YAML (after extends) before validation, "
                        "repeatable: dotted KEY (an integer indexes a list), VALUE in YAML, e.g. "
                        "--set trainer.max_steps=50 --set models.0.init_args.lr=1e-3")
    p.add_argument("--dry-run", action="store_true",
                   help="validate the config (overrides included), print it fully resolved as YAML and exit; "
                        "writes nothing, builds no data or model")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from semsight_bench.benchmark.config import (  # lazy: imports Lightning and the predictors (~14 s)
        PlainDumper,
        check_data_paths,
        load_config,
    )

    if args.out is None and not args.dry_run:
        raise UserError("benchmark: --out is required (except with --dry-run)")
    cfg = load_config(args.config, args.overrides)
    check_data_paths(cfg)
    if args.dry_run:
        import yaml  # lazy: PyYAML (~40 ms)

        print(yaml.dump(cfg.resolved(), Dumper=PlainDumper, sort_keys=False), end="")
        return 0
    from semsight_bench.benchmark.figures_stage import benchmark_figures  # lazy: Lightning (~14 s)
    from semsight_bench.benchmark.runner import run_benchmark  # lazy: Lightning and the predictors (~14 s)

    print(run_benchmark(cfg, args.out, figures_fn=benchmark_figures))
    return 0
