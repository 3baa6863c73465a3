"""`semsight-bench navigate`: closed-loop target-room navigation on a dataset split (DESIGN.md section 9).

Draws a seeded episode list (or reads one with --episodes-file), runs the chosen policies on the
same episodes, prints the table (mean +-95% CI overall and per target class, paired Steps
difference vs frontier) and writes one JSON with the episode list, per-episode records, summary and
config; --render K writes side-by-side trajectory PNGs of the first K episodes next to the JSON.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from semsight_bench.errors import UserError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("navigate", help="closed-loop navigation to a target room: frontier vs semsight vs oracle",
                       description=__doc__)
    p.add_argument("--data", required=True, type=Path, help="a `semsight-bench generate` output directory")
    p.add_argument("--split", default="test", choices=("train", "val", "test"), help="split whose layouts to use (default test)")
    p.add_argument("--episodes", type=int, default=100, help="number of episodes (default 100)")
    p.add_argument("--episodes-file", type=Path, default=None,
                   help="reuse the episode list of an earlier result JSON or episode file instead of drawing one")
    p.add_argument("--policies", default="frontier,semsight,oracle",
                   help="comma-separated subset of frontier,semsight,oracle (default all three)")
    p.add_argument("--ckpt", type=Path, default=None, help="Lightning checkpoint of the predictor (semsight)")
    p.add_argument("--model", default=None,
                   help="predictor class name (when the checkpoint does not record it, or a non-learned baseline "
                        "such as CopyObserved / FrequencyPrior without a checkpoint)")
    p.add_argument("--out", required=True, type=Path, help="result JSON path")
    p.add_argument("--max-steps", type=int, default=300, help="step budget per episode (default 300)")
    p.add_argument("--lambda-px", type=float, default=64.0, help="semsight distance scale lambda in px (default 64)")
    p.add_argument("--repredict-every", type=int, default=10, help="semsight: refresh P_q at most every k steps (default 10)")
    p.add_argument("--window-px", type=int, default=32, help="semsight: half-size r of the P_q window around frontier cells (default 32)")
    p.add_argument("--margin-px", type=float, default=0.0,
                   help="semsight: ignore unknown cells within this distance of explored ones when scoring (default 0)")
    p.add_argument("--pq-source", default="target", choices=("target", "global"),
                   help="semsight: P_q from the query-conditioned target head (default) or the global head's q channel")
    p.add_argument("--seed", type=int, default=0, help="episode-list seed (default 0)")
    p.add_argument("--layouts", type=int, default=None, help="use only the first N layouts of the split")
    p.add_argument("--render", type=int, default=0, metavar="K", help="write trajectory PNGs of the first K episodes")
    p.add_argument("--device", default="auto", choices=("auto", "cpu", "cuda"), help="predictor device (default auto)")
    p.add_argument("--batch-size", type=int, default=32, help="predictor batch size (default 32)")
    p.add_argument("--lockstep", type=int, default=64, help="semsight episodes advanced together (default 64)")
    p.add_argument("--no-per-class", action="store_true", help="print only the overall rows")
    p.set_defaults(func=run)


def _check_args(args: argparse.Namespace, policies: list[str]) -> None:
    if args.episodes < 1:
        raise UserError(f"--episodes: must be >= 1, got {args.episodes}")
    if args.max_steps < 1:
        raise UserError(f"--max-steps: must be >= 1, got {args.max_steps}")
    if args.render < 0:
        raise UserError(f"--render: must be >= 0, got {args.render}")
    if args.batch_size < 1 or args.lockstep < 1:
        raise UserError("--batch-size and --lockstep: must be >= 1")
    if args.layouts is not None and args.layouts < 1:
        raise UserError(f"--layouts: must be >= 1, got {args.layouts}")
    if "semsight" in policies and args.ckpt is None and args.model is None:
        raise UserError("--policies semsight: needs a predictor: pass --ckpt model.ckpt and/or --model NAME")
    if not args.data.is_dir():
        raise UserError(f"--data {args.data}: directory not found")
    if args.out.exists() and args.out.is_dir():
        raise UserError(f"--out {args.out}: is a directory, expected a JSON file path")


def run(args: argparse.Namespace) -> int:
    from semsight_bench.navigation.data import load_split_plans
    from semsight_bench.navigation.episodes import load_episodes, make_episodes
    from semsight_bench.navigation.metrics import format_table
    from semsight_bench.navigation.policies import make_policy, parse_policies
    from semsight_bench.navigation.records import NavResults, write_results
    from semsight_bench.navigation.runner import run_navigation

    names = parse_policies(args.policies)
    _check_args(args, names)
    plans, sim_config, manifest = load_split_plans(args.data, args.split, args.layouts)
    if args.episodes_file is not None:
        episodes = load_episodes(args.episodes_file)
        episodes.check_plans(plans, str(args.episodes_file))
        if episodes.sim != sim_config.to_dict():
            raise UserError(f"{args.episodes_file}: made with another sim config than {args.data}")
    else:
        source = {"data": str(args.data), "split": args.split, "layouts": len(plans)}
        episodes = make_episodes(plans, args.episodes, args.seed, sim_config, args.max_steps, source)
    model = None
    if "semsight" in names:
        from semsight_bench.navigation.checkpoint import load_predictor

        model = load_predictor(args.ckpt, args.model, args.data, args.device)
    from semsight_bench.navigation.checkpoint import model_device

    policies = [make_policy(n, sim_config, args.lambda_px, args.repredict_every, args.window_px, args.margin_px) for n in names]
    keep = {e.index for e in episodes.episodes[: args.render]}
    t0 = time.perf_counter()
    records, traces, stats = run_navigation(plans, episodes, policies, sim_config, model, args.batch_size,
                                            args.lockstep, keep, pq_source=args.pq_source)
    elapsed = time.perf_counter() - t0
    config = {
        "data": str(args.data),
        "split": args.split,
        "policies": [p.config() for p in policies],
        "ckpt": None if args.ckpt is None else str(args.ckpt),
        "model": args.model if args.model else (type(model).__name__ if model is not None else None),
        "device": None if model is None else str(model_device(model)),
        "max_steps": episodes.max_steps,
        "seed": episodes.seed,
        "batch_size": args.batch_size,
        "pq_source": args.pq_source,
        "lockstep": args.lockstep,
        "sim": sim_config.to_dict(),
        "timing": {**stats.to_json(), "total_s": elapsed},
    }
    results = NavResults(episodes, records, config)
    write_results(args.out, results)
    print(format_table(results.summary, per_class=not args.no_per_class))
    print(f"{len(episodes)} episodes x {len(policies)} policies in {elapsed:.1f} s; results: {args.out}")
    if args.render:
        from semsight_bench.navigation.render import write_figures

        files = write_figures(args.out.parent, lambda i: plans[i].labels, episodes.episodes[: args.render], traces,
                              prefix=args.out.stem)
        print(f"wrote {len(files)} trajectory figure(s) to {args.out.parent}")
    return 0
