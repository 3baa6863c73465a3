"""`semsight-bench generate`: build an episode dataset (manifest + shards), in parallel and resumably."""

from __future__ import annotations

import argparse
import dataclasses
import resource
import sys
from pathlib import Path

from semsight_bench.cli.explore_cmd import add_sim_arguments, sim_config_from_args
from semsight_bench.errors import UserError

#: The `SimConfig` fields offered as flags (``--step-px``, ...): the planner's are left at their defaults.
SIM_FIELDS = ("step_px", "range_px", "fov_deg", "resolution_deg", "max_steps", "frame_every", "num_frames",
              "robot_radius", "sensor_drop")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("generate", help="simulate exploration on floorplans and write an episode dataset",
                       description=__doc__)
    p.add_argument("--source", choices=("procedural", "rplan", "r2v"), default="procedural")
    p.add_argument("--layouts", type=int, default=None,
                   help="number of layouts (procedural: seeds SEED..SEED+N-1; default 2000; rplan, r2v: "
                        "default all (accepted) files)")
    p.add_argument("--out", required=True, type=Path, help="output directory")
    p.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    p.add_argument("--rplan-dir", type=Path, help="directory of RPLAN PNGs (--source rplan)")
    p.add_argument("--r2v-dir", type=Path, help="folder of R2V .txt plans, searched recursively (--source "
                                                "r2v)")
    p.add_argument("--split-file", type=Path, help="optional text file listing the RPLAN file names to use")
    p.add_argument("--skip-bad", action="store_true",
                   help="rplan, r2v: skip unreadable/invalid files (each reported by name, listed in the "
                        "manifest) instead of failing")
    p.add_argument("--splits", default="0.8,0.1,0.1",
                   help="train,val,test fractions, or layout counts summing to --layouts (default "
                        "0.8,0.1,0.1)")
    p.add_argument("--frame", choices=("robot", "centred"), default="robot",
                   help="placement on the canvas: robot = each episode's start at the centre (default); "
                        "centred = the footprint's box centred, as RPLAN and the paper place plans")
    p.add_argument("--canvas", type=int, default=None,
                   help="episode canvas side in px (default: FrameConfig's)")
    p.add_argument("--jitter", type=int, default=0,
                   help="robot frame: move each placement by a seeded uniform offset of up to this many px "
                        "per axis (the placement-invariance check; default 0)")
    p.add_argument("--layouts-per-shard", type=int, default=50)
    p.add_argument("--freq-frames", type=int, default=10,
                   help="class frequencies use the unexplored pixels of this many first frames of train "
                        "layouts")
    add_sim_arguments(p, SIM_FIELDS, metavar=False)
    p.add_argument("--overwrite", action="store_true",
                   help="delete an existing dataset in --out and start again")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _parse_splits(text: str) -> tuple[float, float, float]:
    try:
        train, val, test = (float(x) for x in text.split(","))  # a count other than three: ValueError
    except ValueError as exc:
        raise UserError(f"--splits: expected three comma-separated numbers, got {text!r}") from exc
    return train, val, test


def _rplan_files(args: argparse.Namespace) -> tuple[list[str], list[str]]:
    from semsight_bench.floorplans.rplan import list_rplan_files, load_rplan  # lazy: cv2/scipy ~1 s

    if args.rplan_dir is None:
        raise UserError("generate: --source rplan needs --rplan-dir DIR")
    files = list_rplan_files(args.rplan_dir, args.split_file)
    good, bad = [], []
    for f in files:
        try:
            load_rplan(f)
            good.append(str(Path(f).resolve()))
        except UserError as exc:
            if not args.skip_bad:
                raise UserError(f"{exc} (use --skip-bad to skip invalid files)") from exc
            print(f"semsight-bench: skipping {exc}", file=sys.stderr)
            bad.append(str(Path(f).resolve()))
    if not good:
        raise UserError(f"{args.rplan_dir}: no valid RPLAN files")
    return good, bad


def _r2v_files(args: argparse.Namespace, max_extent: int) -> tuple[list[str], list[str], list[str]]:
    """(accepted files, refused files, reasons) of --r2v-dir, footprints up to ``max_extent`` px; a refusal
    is fatal without --skip-bad."""
    from semsight_bench.floorplans.r2v import iter_r2v, list_r2v_files  # lazy: cv2/scipy ~1 s

    if args.r2v_dir is None:
        raise UserError("generate: --source r2v needs --r2v-dir DIR")
    if args.split_file is not None:
        raise UserError("generate: --split-file is only used with --source rplan")
    good, bad, reasons = [], [], []
    for f, result in iter_r2v(args.r2v_dir, list_r2v_files(args.r2v_dir), max_extent=max_extent):
        if isinstance(result, str):
            if not args.skip_bad:
                raise UserError(f"{result} (use --skip-bad to skip invalid files)")
            print(f"semsight-bench: skipping {result}", file=sys.stderr)
            bad.append(str(Path(f).resolve()))
            reasons.append(result)
        else:
            good.append(str(Path(f).resolve()))
    if not good:
        raise UserError(f"{args.r2v_dir}: no valid R2V files")
    if bad:
        print(f"semsight-bench: {len(good)} R2V files accepted, {len(bad)} skipped", file=sys.stderr)
    return good, bad, reasons


def run(args: argparse.Namespace) -> int:
    from semsight_bench.dataset.generate import GenerateConfig, generate_dataset  # lazy: numba (~1 s)
    from semsight_bench.floorplans.frame import FrameConfig  # lazy: cv2/scipy ~1 s

    sim = sim_config_from_args(args)
    frame = FrameConfig.from_dict({"kind": args.frame, "jitter": args.jitter,
                                   **({"canvas": args.canvas} if args.canvas else {})})
    kwargs = dict(source=args.source, seed=args.seed, splits=_parse_splits(args.splits),
                  layouts_per_shard=args.layouts_per_shard, freq_frames=args.freq_frames, sim=sim.to_dict(),
                  frame=frame.to_dict())
    if args.source == "procedural":
        from semsight_bench.floorplans.procedural import ProceduralConfig  # lazy: cv2/scipy ~1 s

        kwargs.update(layouts=2000 if args.layouts is None else args.layouts,
                      procedural=dataclasses.asdict(ProceduralConfig()))
    elif args.source == "r2v":
        good, bad, reasons = _r2v_files(args, frame.max_extent)
        kwargs.update(layouts=len(good) if args.layouts is None else args.layouts,
                      r2v_dir=str(Path(args.r2v_dir).resolve()), r2v_files=tuple(good),
                      skipped_files=tuple(bad), skip_reasons=tuple(reasons))
    else:
        good, bad = _rplan_files(args)
        kwargs.update(layouts=len(good) if args.layouts is None else args.layouts,
                      rplan_files=tuple(good), skipped_files=tuple(bad))
    config = GenerateConfig(**kwargs)
    report = generate_dataset(config, args.out, workers=args.workers, overwrite=args.overwrite,
                              progress=not args.no_progress)
    size = sum(p.stat().st_size for p in Path(args.out).glob("*.npz"))
    peak_mb = max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                  resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024
    print(f"{report.out}: {config.layouts} layouts in {report.shards_total} shards "
          f"({report.shards_written} written, {report.shards_reused} verified and reused) in "
          f"{report.seconds:.1f} s; {size / 1e6:.1f} MB on disk; peak RSS {peak_mb:.0f} MB per process")
    return 0
