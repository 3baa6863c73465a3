"""Sensor sweep (docs/simulator.md): task difficulty vs sensor range and step length, on validation plans.

For every (range_px, step_px) it runs `frontier` and `oracle` through
`semsight_bench.navigation.run_navigation` on the same seeded episodes over one split of a generated
dataset (default: its validation split, where the range is chosen; the test split is never needed),
with only the sensor and motion replaced (``run_navigation(..., sim=...)``: the plans, their frame and
the episode rule stay the dataset's), and prints frontier Steps (to discovery), its exploration ratios
at discovery (inside the building, whole canvas), its steps to reach, the oracle's steps, and timing.
The paper's frontier row: Steps 57.8, Exploration Ratio 17.9%.

    python benchmarks/sweep_sensor.py DATA [--split val] [--ranges 24,32,48,64] [--steps 2,4]
                                           [--episodes 60] [--layouts N]
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from harness import header, markdown, time_call

PAPER_STEPS, PAPER_RATIO = 57.8, 0.179


def _floats(text: str) -> list[float]:
    return [float(x) for x in text.split(",") if x.strip()]


def ci(d: dict, pct: bool = False) -> str:
    """A summary's mean with the half width of its confidence interval (in % with ``pct``)."""
    s = 100.0 if pct else 1.0
    half = "" if d["low"] is None else f" ±{(d['high'] - d['low']) * s / 2:.1f}"
    return f"{d['mean'] * s:.1f}{half}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path, help="a `semsight-bench generate` output directory")
    ap.add_argument("--split", default="val", choices=("train", "val", "test"))
    ap.add_argument("--ranges", default="24,32,48,64", help="range_px values")
    ap.add_argument("--steps", default="2,4", help="step_px values")
    ap.add_argument("--layouts", type=int, default=None, help="only the first N layouts of the split")
    ap.add_argument("--episodes", type=int, default=60)
    ap.add_argument("--max-steps", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    from semsight_bench.dataset.format import load_manifest
    from semsight_bench.navigation import NavigationConfig, run_navigation
    from semsight_bench.sim import SimConfig

    base = SimConfig.from_dict(dict(load_manifest(args.data).config.get("sim") or {}))
    print(header(f"sensor sweep: {args.data} split {args.split}, {args.episodes} episodes, budget "
                 f"{args.max_steps}"), flush=True)
    nav = NavigationConfig(episodes=args.episodes, max_steps=args.max_steps, seed=args.seed,
                           policies=("frontier", "oracle"), layouts=args.layouts)
    rows = []
    for step in _floats(args.steps):
        for rng in _floats(args.ranges):
            sim = dataclasses.replace(base, range_px=rng, step_px=step).validate()
            res = time_call(lambda sim=sim: run_navigation(args.data, args.split, nav, sim=sim),
                            repeats=1, warmup=0)
            pol = res.result.summary["policies"]
            f, o = pol["frontier"]["overall"], pol["oracle"]["overall"]
            rows.append([f"{rng:g}", f"{step:g}", ci(f["steps"]), ci(f["exploration_ratio"], True),
                         ci(f["exploration_ratio_canvas"], True), ci(f["steps_to_reach"]), ci(o["steps"]),
                         ci(o["steps_to_reach"]), f"{res.median:.1f}"])
            print(f"range {rng:g} step {step:g}: frontier Steps {f['steps']['mean']:.1f}, "
                  f"ER inside {100 * f['exploration_ratio']['mean']:.1f}%, nav {res.median:.1f}s", flush=True)
    print(f"\n{args.split} split, {res.result.episodes.source.get('layouts')} layouts; the dataset's own "
          f"sensor: range {base.range_px:g} px, step {base.step_px:g} px")
    print(markdown(("range_px", "step_px", "frontier Steps", "ER inside %", "ER canvas %", "frontier reach",
                    "oracle Steps", "oracle reach", "nav s"), rows, [True] * 9))
    print(f"paper (frontier, w/o SemSight): Steps {PAPER_STEPS}, Exploration Ratio {100 * PAPER_RATIO:.1f}%")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
