"""`semsight-bench floorplan` (render one plan, save its arrays) and `floorplan-stats` (statistics table)."""

from __future__ import annotations

import argparse
import io
import json
import sys
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from semsight_bench.errors import UserError

if TYPE_CHECKING:
    from semsight_bench.floorplans.types import Floorplan

_SOURCES = ("procedural", "rplan", "r2v")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("floorplan", help="render one floorplan (procedural, RPLAN or R2V) as a colour "
                                                "PNG with legend",
                              description="Render one floorplan as a colour PNG with a legend; optionally "
                                          "save its arrays (labels: channel codes uint8, instances) as .npz.")
    p.add_argument("--source", choices=_SOURCES, default="procedural",
                   help="plan source (default: procedural)")
    p.add_argument("--seed", type=int, default=0, help="procedural seed (default: 0)")
    p.add_argument("--path", type=Path,
                   help="RPLAN PNG file (--source rplan) or R2V .txt file (--source r2v)")
    p.add_argument("--r2v-dir", type=Path, help="R2V dataset root, for the layout id (--source r2v; default: "
                                                "the file's folder)")
    p.add_argument("--out", type=Path, required=True, help="output image (.png)")
    p.add_argument("--npz", type=Path, help="also save arrays `labels` and `instances` to this .npz")
    p.add_argument("--scale", type=int, default=2, help="nearest-neighbour upscale of the image (default: 2)")
    p.set_defaults(func=run)

    s = subparsers.add_parser("floorplan-stats", help="statistics table of a set of floorplans",
                              description="Print statistics of procedural plans (seeds SEED..SEED+COUNT-1) "
                                          "or of RPLAN PNGs (a file or a directory, optionally filtered by a "
                                          "split file) or of the R2V plans of a folder (refused files are "
                                          "skipped and counted).")
    s.add_argument("--source", choices=_SOURCES, default="procedural",
                   help="plan source (default: procedural)")
    s.add_argument("--count", type=int, default=500, help="number of procedural plans (default: 500)")
    s.add_argument("--seed", type=int, default=0, help="first procedural seed (default: 0)")
    s.add_argument("--path", type=Path, help="RPLAN PNG file or directory (--source rplan; or an R2V "
                                             "file/folder)")
    s.add_argument("--r2v-dir", type=Path, help="folder of R2V .txt plans, searched recursively (with "
                                                "--source r2v)")
    s.add_argument("--split", type=Path, help="split file listing plan names, one per line (with a directory "
                                              "--path)")
    # the names are checked against PRESETS when the command runs: importing the generator here would slow
    # down every command's start
    s.add_argument("--preset", help="procedural preset, a name in floorplans.procedural.PRESETS "
                                    "(default: lifull; also corridor)")
    s.add_argument("--compare", nargs="+", metavar="SPEC",
                   help="print a side-by-side table instead: each SPEC is procedural-PRESET (e.g. "
                        "procedural-lifull), r2v (needs --r2v-dir), rplan (needs --path) or a .json file "
                        "written by --json")
    s.add_argument("--json", type=Path, help="also write the statistics as JSON to this file (with "
                                             "--compare: all of them)")
    s.set_defaults(func=run_stats)


def check_suffix(path: Path, suffix: str, option: str) -> None:
    if path.suffix.lower() != suffix:
        raise UserError(f"{option} {path}: expected a {suffix} file name")


def load_plan_from_args(args: argparse.Namespace):
    """The one Floorplan named by --source/--seed/--path (shared by `floorplan` and `explore`)."""
    if args.source == "procedural":
        from semsight_bench.floorplans.procedural import generate_floorplan  # lazy: cv2/scipy ~1 s

        if args.path is not None:
            raise UserError("--path: only used with --source rplan or r2v")
        return generate_floorplan(args.seed)
    kind = ".txt plan file" if args.source == "r2v" else "PNG file"
    if args.path is None:
        raise UserError(f"--path: required with --source {args.source} (an {args.source.upper()} {kind})")
    if args.path.is_dir():
        raise UserError(f"--path {args.path}: expected one {kind}, got a directory")
    if args.source == "r2v":
        from semsight_bench.floorplans.r2v import load_r2v  # lazy: cv2/scipy ~1 s

        return load_r2v(args.path, root=getattr(args, "r2v_dir", None))
    from semsight_bench.floorplans.rplan import load_rplan  # lazy: cv2/scipy ~1 s

    return load_rplan(args.path)


def render_plan(plan, scale: int = 2):
    """RGB image of a plan: upscaled colour map with a title bar and the class legend on the right."""
    from semsight_bench import render  # lazy: NumPy/OpenCV (~0.3 s)
    from semsight_bench import semantics as sem  # lazy: NumPy (~0.15 s)

    img = render.titled(render.upscale(sem.colorize(plan.labels), scale), f"{plan.id} ({plan.source})")
    return render.hstack([img, render.legend(img.shape[0])])


def run(args: argparse.Namespace) -> int:
    import cv2  # lazy: OpenCV (~0.2 s)
    import numpy as np  # lazy: NumPy (~0.15 s)

    from semsight_bench.dataset.format import atomic_write_bytes  # lazy: NumPy (~0.2 s)

    check_suffix(args.out, ".png", "--out")
    if args.npz is not None:
        check_suffix(args.npz, ".npz", "--npz")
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


def _r2v_plans(args: argparse.Namespace):
    """Accepted R2V plans of --r2v-dir (or --path); each refused file is counted and summarised on stderr."""
    from semsight_bench.floorplans.r2v import iter_r2v, r2v_paths  # lazy: cv2/scipy ~1 s

    if args.split is not None:
        raise UserError("--split: only used with --source rplan")
    where = args.r2v_dir if args.r2v_dir is not None else args.path
    if where is None:
        raise UserError("--r2v-dir: required with --source r2v (a folder of R2V .txt plans)")
    files, root = r2v_paths(where)
    refused: Counter[str] = Counter()
    for _, result in iter_r2v(root, files):
        if isinstance(result, str):
            refused[result.split(": ", 1)[-1].split(" (")[0]] += 1
            continue
        yield result
    if refused:
        print(f"semsight-bench: {sum(refused.values())} of {len(files)} R2V files refused: "
              + "; ".join(f"{n} x {r}" for r, n in refused.most_common(5)), file=sys.stderr)


def _procedural_plans(args: argparse.Namespace, preset: str | None) -> Iterator[Floorplan]:
    """Plans of ``preset`` (None: the default) for seeds --seed .. --seed + --count - 1."""
    from semsight_bench.floorplans import procedural  # lazy: cv2/scipy ~1 s

    preset = procedural.DEFAULT_PRESET if preset is None else preset
    if preset not in procedural.PRESETS:
        raise UserError(f"--preset {preset}: expected one of {', '.join(procedural.PRESETS)}")
    if args.count < 1:
        raise UserError(f"--count: must be >= 1, got {args.count}")
    cfg = procedural.ProceduralConfig(preset=preset)
    return (procedural.generate_floorplan(s, cfg) for s in range(args.seed, args.seed + args.count))


def _compare(args: argparse.Namespace) -> int:
    """`floorplan-stats --compare SPEC...`: one column per source, the statistics of docs/floorplans.md's
    comparison table."""
    from semsight_bench.dataset.format import atomic_write_bytes, read_json_file  # lazy: NumPy (~0.2 s)
    from semsight_bench.floorplans.procedural import PRESETS  # lazy: cv2/scipy ~1 s
    from semsight_bench.floorplans.rplan import iter_rplan, rplan_paths  # lazy: cv2/scipy ~1 s
    from semsight_bench.floorplans.stats import floorplan_stats, format_comparison  # lazy: cv2/scipy ~1 s

    procedural_specs = [f"procedural-{p}" for p in PRESETS]
    named = {}
    for spec in args.compare:
        if spec in procedural_specs:
            named[spec] = floorplan_stats(_procedural_plans(args, spec.removeprefix("procedural-")))
        elif spec == "r2v":
            named[spec] = floorplan_stats(_r2v_plans(argparse.Namespace(**{**vars(args), "split": None})))
        elif spec == "rplan":
            if args.path is None:
                raise UserError("--path: required for --compare rplan (an RPLAN PNG file or directory)")
            rplan_paths(args.path, args.split)
            named[spec] = floorplan_stats(iter_rplan(args.path, args.split))
        elif spec.lower().endswith(".json"):
            named[Path(spec).stem] = read_json_file(Path(spec), "file not found", UserError)
        else:
            raise UserError(f"--compare {spec}: expected {', '.join(procedural_specs)}, r2v, rplan or a "
                            ".json file")
    print(format_comparison(named))
    if args.json is not None:
        check_suffix(args.json, ".json", "--json")
        atomic_write_bytes(args.json, (json.dumps(named, indent=2) + "\n").encode())
        print(f"wrote {args.json}")
    return 0


def run_stats(args: argparse.Namespace) -> int:
    from semsight_bench.dataset.format import atomic_write_bytes  # lazy: NumPy (~0.2 s)
    from semsight_bench.floorplans.stats import floorplan_stats, format_stats_table  # lazy: cv2/scipy ~1 s

    if getattr(args, "compare", None):
        return _compare(args)
    if args.source == "procedural":
        if args.path is not None or args.split is not None or args.r2v_dir is not None:
            raise UserError("--path/--split/--r2v-dir: only used with --source rplan or r2v")
        plans = _procedural_plans(args, getattr(args, "preset", None))
    elif args.source == "r2v":
        plans = _r2v_plans(args)
    else:
        from semsight_bench.floorplans.rplan import iter_rplan, rplan_paths  # lazy: cv2/scipy ~1 s

        if args.path is None:
            raise UserError("--path: required with --source rplan (an RPLAN PNG file or directory)")
        rplan_paths(args.path, args.split)  # validate the selection before loading anything
        plans = iter_rplan(args.path, args.split)
    if args.json is not None:
        check_suffix(args.json, ".json", "--json")
    stats = floorplan_stats(plans)
    print(format_stats_table(stats))
    if args.json is not None:
        atomic_write_bytes(args.json, (json.dumps(stats, indent=2) + "\n").encode())
        print(f"wrote {args.json}")
    return 0
