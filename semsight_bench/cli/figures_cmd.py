"""`semsight-bench figures`: paper-style figures (Fig. 3, 4, 5, training curves) as PNGs."""

from __future__ import annotations

import argparse
from pathlib import Path

from semsight_bench.errors import UserError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("figures", help="write Fig. 3/4/5-style figures and training curves as PNG",
                       description=__doc__ + " Fig. 6 (trajectories) comes from `navigate --render K`.")
    p.add_argument("--data", required=True, type=Path,
                   help="a `semsight-bench generate` directory (test split is used)")
    p.add_argument("--out", required=True, type=Path, help="output directory for the PNGs")
    p.add_argument("--ckpt", type=Path, help="predictor checkpoint (needed for fig4/fig5)")
    p.add_argument("--model", help="predictor class name when the checkpoint does not record it, or a "
                                   "non-learned one")
    p.add_argument("--logs", nargs="*", default=[], metavar="NAME=metrics.csv",
                   help="CSVLogger files for the training curves, as NAME=PATH")
    p.add_argument("--kinds", default="fig3,fig4,fig5,curves",
                   help="comma-separated subset of fig3,fig4,fig5,curves")
    p.add_argument("--samples", type=int, default=3, help="rows of Fig. 5 (default 3)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from semsight_bench.figure_data import write_figures  # lazy: numba, OpenCV (~0.7 s)

    kinds = [k.strip() for k in args.kinds.split(",") if k.strip()]
    logs = {}
    for item in args.logs:
        name, sep, path = item.partition("=")
        if not sep or not Path(path).is_file():
            raise UserError(f"--logs {item!r}: expected NAME=PATH to an existing metrics.csv")
        logs[name] = path
    model = None
    if args.ckpt is not None or args.model is not None:
        from semsight_bench.lightning.checkpoint import load_predictor  # lazy: torch, Lightning (~14 s)

        model = load_predictor(args.ckpt, args.model, args.data, "auto")
    elif any(k in kinds for k in ("fig4", "fig5")):
        raise UserError("--kinds fig4/fig5: need a predictor: pass --ckpt (or --model for a non-learned one)")
    if args.samples < 1:
        raise UserError(f"--samples: must be >= 1, got {args.samples}")
    for p in write_figures(args.out, args.data, model, logs, kinds, args.samples,
                           model_name=type(model).__name__ if model is not None else "model"):
        print(p)
    return 0
