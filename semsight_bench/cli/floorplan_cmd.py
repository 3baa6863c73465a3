"""`semsight-bench floorplan` (render one plan, save its arrays) and `floorplan-stats` (statistics table)."""

from __future__ import annotations

import argparse
import io
import json
from pathlib import Path

_SOURCES = ("procedural", "rplan")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("floorplan", help="render one floorplan (procedural or RPLAN) as a colour PNG with legend",
                              description="Render one floorplan as a colour PNG with a legend; optionally save its "
                                          "arrays (labels: channel codes uint8, instances) as .npz.")
    p.add_argument("--source", choices=_SOURCES, default="procedural", help="plan source (default: procedural)")
    p.add_argument("--seed", type=int, default=0, help="procedural seed (default: 0)")
    p.add_argument("--path", type=Path, help="RPLAN PNG file (with --source rplan)")
    p.add_argument("--out", type=Path, required=True, help="output image (.png)")
    p.add_argument("--npz", type=Path, help="also save arrays `labels` and `instances` to this .npz")
    p.add_argument("--scale", type=int, default=2, help="nearest-neighbour upscale of the image (default: 2)")
    p.set_defaults(func=run)

    s = subparsers.add_parser("floorplan-stats", help="statistics table of a set of floorplans",
                              description="Print statistics of procedural plans (seeds SEED..SEED+COUNT-1) or of "
                                          "RPLAN PNGs (a file or a directory, optionally filtered by a split file).")
    s.add_argument("--source", choices=_SOURCES, default="procedural", help="plan source (default: procedural)")
    s.add_argument("--count", type=int, default=500, help="number of procedural plans (default: 500)")
    s.add_argument("--seed", type=int, default=0, help="first procedural seed (default: 0)")
    s.add_argument("--path", type=Path, help="RPLAN PNG file or directory (with --source rplan)")
    s.add_argument("--split", type=Path, help="split file listing plan names, one per line (with a directory --path)")
    s.add_argument("--json", type=Path, help="also write the statistics as JSON to this file")
    s.set_defaults(func=run_stats)


def _check_suffix(path: Path, suffix: str, option: str) -> None:
    from semsight_bench.errors import UserError

    if path.suffix.lower() != suffix:
        raise UserError(f"{option} {path}: expected a {suffix} file name")


def load_plan_from_args(args: argparse.Namespace):
    """The one Floorplan named by --source/--seed/--path (shared by `floorplan` and `explore`)."""
    from semsight_bench.errors import UserError

    if args.source == "procedural":
        from semsight_bench.floorplans.procedural import generate_floorplan

        if args.path is not None:
            raise UserError("--path: only used with --source rplan")
        return generate_floorplan(args.seed)
    from semsight_bench.floorplans.rplan import load_rplan

    if args.path is None:
        raise UserError("--path: required with --source rplan (an RPLAN PNG file)")
    if args.path.is_dir():
        raise UserError(f"--path {args.path}: expected one PNG file, got a directory")
    return load_rplan(args.path)


def render_plan(plan, scale: int = 2):
    """RGB image of a plan: upscaled colour map with a title bar and the class legend on the right."""
    from semsight_bench import render
    from semsight_bench import semantics as sem

    img = render.titled(render.upscale(sem.colorize(plan.labels), scale), f"{plan.id} ({plan.source})")
    return render.hstack([img, render.legend(img.shape[0])])


def run(args: argparse.Namespace) -> int:
    import cv2
    import numpy as np

    from semsight_bench.dataset.format import atomic_write_bytes
    from semsight_bench.errors import UserError

    _check_suffix(args.out, ".png", "--out")
    if args.npz is not None:
        _check_suffix(args.npz, ".npz", "--npz")
    if not 1 <= args.scale <= 8:
        raise UserError(f"--scale: must be 1-8, got {args.scale}")
    plan = load_plan_from_args(args)
    rgb = render_plan(plan, args.scale)
    ok, buf = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    if not ok:
        raise UserError(f"--out {args.out}: PNG encoding failed")
    atomic_write_bytes(args.out, buf.tobytes())
    print(f"wrote {args.out} ({plan.id}: {len(plan.rooms)} rooms, {len(plan.doors)} doors)")
    if args.npz is not None:
        bio = io.BytesIO()
        np.savez_compressed(bio, labels=plan.labels, instances=plan.instances)
        atomic_write_bytes(args.npz, bio.getvalue())
        print(f"wrote {args.npz} (labels {plan.labels.shape} uint8 channel codes, instances)")
    return 0


def run_stats(args: argparse.Namespace) -> int:
    from semsight_bench.dataset.format import atomic_write_bytes
    from semsight_bench.errors import UserError
    from semsight_bench.floorplans.stats import floorplan_stats, format_stats_table

    if args.source == "procedural":
        from semsight_bench.floorplans.procedural import generate_floorplan

        if args.path is not None or args.split is not None:
            raise UserError("--path/--split: only used with --source rplan")
        if args.count < 1:
            raise UserError(f"--count: must be >= 1, got {args.count}")
        plans = (generate_floorplan(s) for s in range(args.seed, args.seed + args.count))
    else:
        from semsight_bench.floorplans.rplan import iter_rplan, rplan_paths

        if args.path is None:
            raise UserError("--path: required with --source rplan (an RPLAN PNG file or directory)")
        rplan_paths(args.path, args.split)  # validate the selection before loading anything
        plans = iter_rplan(args.path, args.split)
    if args.json is not None:
        _check_suffix(args.json, ".json", "--json")
    stats = floorplan_stats(plans)
    print(format_stats_table(stats))
    if args.json is not None:
        atomic_write_bytes(args.json, (json.dumps(stats, indent=2) + "\n").encode())
        print(f"wrote {args.json}")
    return 0
