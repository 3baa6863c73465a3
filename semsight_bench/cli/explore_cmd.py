"""`semsight-bench explore`: simulate one exploration episode and render it as a strip of frames."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from semsight_bench.cli.floorplan_cmd import check_suffix, load_plan_from_args
from semsight_bench.errors import UserError

_INT_FIELDS = ("max_steps", "frame_every", "num_frames", "robot_radius", "min_frontier_size", "replan_every")
_SIM_FIELDS = ("step_px", "range_px", "fov_deg", "resolution_deg", "max_steps", "frame_every", "num_frames",
               "robot_radius", "sensor_drop", "min_frontier_size", "replan_every")


def add_sim_arguments(p: argparse.ArgumentParser, names: Sequence[str] = _SIM_FIELDS,
                      metavar: bool = True) -> None:
    """Add one ``--<field>`` option per `SimConfig` field of ``names`` (default: the SimConfig default)."""
    for name in names:
        p.add_argument("--" + name.replace("_", "-"), dest=f"sim_{name}", default=None,
                       type=int if name in _INT_FIELDS else float,
                       metavar=("N" if name in _INT_FIELDS else "X") if metavar else None,
                       help=f"simulator {name} (default: SimConfig's)")


def sim_config_from_args(args: argparse.Namespace):
    """`SimConfig` from the ``--<field>`` options; a bad value raises UserError naming the field."""
    from semsight_bench.sim import SimConfig  # lazy: numba (~1 s)

    overrides = {n: getattr(args, f"sim_{n}") for n in _SIM_FIELDS
                 if getattr(args, f"sim_{n}", None) is not None}
    return SimConfig(**overrides).validate()


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "explore", help="simulate frontier exploration on one floorplan and render the frames as a PNG strip",
        description="Simulate one frontier-driven exploration episode and write a PNG: K frames of the "
                    "explored map over time (observed semantics in colour, unknown grey, trajectory and "
                    "robot drawn), the full plan, and the class legend.")
    p.add_argument("--source", choices=("procedural", "rplan", "r2v"), default="procedural",
                   help="plan source (default: procedural)")
    p.add_argument("--seed", type=int, default=0,
                   help="procedural plan seed, and the start seed unless --start-seed (default: 0)")
    p.add_argument("--start-seed", type=int, default=None, help="seed of the random start (default: --seed)")
    p.add_argument("--path", type=Path,
                   help="RPLAN PNG file (--source rplan) or R2V .txt file (--source r2v)")
    p.add_argument("--r2v-dir", type=Path, help="R2V dataset root, for the layout id (--source r2v; default: "
                                                "the file's folder)")
    p.add_argument("--out", type=Path, required=True, help="output image (.png)")
    p.add_argument("--frames", type=int, default=5, metavar="K",
                   help="number of recorded frames to show, evenly spread (default: 5)")
    p.add_argument("--scale", type=int, default=2,
                   help="nearest-neighbour upscale of each frame (default: 2)")
    p.add_argument("--columns", type=int, default=0, help="frames per row (default: all in one row)")
    add_sim_arguments(p)
    p.set_defaults(func=run)


def render_episode(plan, episode, frames: int = 5, scale: int = 2, columns: int = 0):
    """A grid of ``frames`` evenly spread recorded frames, the full plan and the legend."""
    import cv2  # lazy: OpenCV (~0.2 s)
    import numpy as np  # lazy: NumPy (~0.15 s)

    from semsight_bench import render  # lazy: NumPy/OpenCV (~0.3 s)
    from semsight_bench import semantics as sem  # lazy: NumPy (~0.15 s)

    def frame(explored, step: int):
        """One state: observed labels in colour, unknown grey, trajectory (blue) and robot (red)."""
        img = render.upscale(sem.colorize(plan.labels, unknown=~explored), scale)
        pts = (np.asarray(episode.path[: step + 1], np.float64) * scale + (scale - 1) / 2.0)[:, ::-1]
        if len(pts) > 1:
            cv2.polylines(img, [np.round(pts).astype(np.int32).reshape(-1, 1, 2)], False, (20, 60, 220), 1,
                          cv2.LINE_AA)
        x, y = np.round(pts[-1]).astype(int)
        cv2.circle(img, (int(x), int(y)), max(2, 2 * scale), (220, 20, 20), -1, cv2.LINE_AA)
        return img

    trav = plan.traversable
    idx = np.unique(
        np.linspace(0, episode.num_frames - 1, max(1, min(frames, episode.num_frames))).round().astype(int))
    tiles = []
    for k in idx:
        step = int(episode.frame_steps[k])
        e = episode.explored[k]
        pct = 100.0 * float((e & trav).sum()) / max(1, int(trav.sum()))
        tiles.append(render.titled(frame(e, step), f"step {step}: {pct:.0f}% explored"))
    tiles.append(render.titled(frame(np.ones_like(trav), int(episode.frame_steps[-1])),
                               f"{plan.id}, {episode.steps_taken} steps"))
    cols = columns if columns > 0 else len(tiles)
    grid = render.vstack([render.hstack(tiles[i:i + cols]) for i in range(0, len(tiles), cols)])
    extra = [(render.UNKNOWN_LABEL, (120, 120, 120)), ("trajectory", (20, 60, 220)), ("robot", (220, 20, 20))]
    key = render.legend(min(grid.shape[0], 300), tuple(range(sem.NUM_CLASSES)), 180, extra)
    return render.hstack([grid, key])


def run(args: argparse.Namespace) -> int:
    from semsight_bench import render  # lazy: NumPy/OpenCV (~0.3 s)
    from semsight_bench.sim import run_exploration  # lazy: numba (~1 s)

    check_suffix(args.out, ".png", "--out")
    if args.frames < 1:
        raise UserError(f"--frames: must be >= 1, got {args.frames}")
    if not 1 <= args.scale <= 8:
        raise UserError(f"--scale: must be 1-8, got {args.scale}")
    cfg = sim_config_from_args(args)
    plan = load_plan_from_args(args)
    seed = args.seed if args.start_seed is None else args.start_seed
    episode = run_exploration(plan, cfg, seed)
    render.write_png(args.out, render_episode(plan, episode, args.frames, args.scale, args.columns))
    trav = plan.traversable
    pct = 100.0 * float((episode.explored[-1] & trav).sum()) / max(1, int(trav.sum()))
    print(f"wrote {args.out} ({plan.id}: {episode.steps_taken} steps, {pct:.1f}% of traversable area "
          f"explored at step {int(episode.frame_steps[-1])})")
    return 0
