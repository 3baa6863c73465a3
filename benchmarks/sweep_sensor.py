"""Sensor sweep (docs/simulator.md): task difficulty vs sensor range and step length.

For every (range_px, step_px) it generates a small procedural dataset with that `SimConfig`
(`semsight_bench.dataset.generate`; everything else default), runs `frontier` and `oracle` through
`semsight_bench.navigation.run_navigation` on the same seeded episodes, and prints frontier Steps
(to discovery), its exploration ratios at discovery (inside the building, whole canvas), its steps
to reach, the oracle's steps, and timing (one timed run each). The paper's frontier row: Steps 57.8,
Exploration Ratio 17.9%.

    python benchmarks/sweep_sensor.py [--ranges 24,32,48,64] [--steps 2,4] [--layouts 40] [--episodes 60]
                                      [--preset lifull]
"""

from __future__ import annotations

import argparse
import tempfile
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
    ap.add_argument("--ranges", default="24,32,48,64", help="range_px values")
    ap.add_argument("--steps", default="2,4", help="step_px values")
    ap.add_argument("--layouts", type=int, default=40)
    ap.add_argument("--episodes", type=int, default=60)
    ap.add_argument("--max-steps", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--preset", "--generator", dest="preset", default=None,
                    help="procedural preset (ProceduralConfig.preset; default: the default preset)")
    args = ap.parse_args(argv)

    from semsight_bench.dataset.generate import GenerateConfig, generate_dataset
    from semsight_bench.navigation import NavigationConfig, run_navigation
    from semsight_bench.sim import SimConfig

    print(header(f"sensor sweep: {args.layouts} layouts/config, {args.episodes} episodes, budget "
                 f"{args.max_steps}"), flush=True)
    nav = NavigationConfig(episodes=args.episodes, max_steps=args.max_steps, seed=args.seed,
                           policies=("frontier", "oracle"))
    procedural = None if args.preset is None else {"preset": args.preset}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for step in _floats(args.steps):
            for rng in _floats(args.ranges):
                out = Path(tmp) / f"r{rng:g}_s{step:g}"
                sim = SimConfig(range_px=rng, step_px=step).to_dict()
                cfg = GenerateConfig(layouts=args.layouts, seed=args.seed, splits=(0.05, 0.05, 0.9),
                                     layouts_per_shard=args.layouts, sim=sim, procedural=procedural)
                gen = time_call(lambda cfg=cfg, out=out: generate_dataset(cfg, out, workers=args.workers,
                                                                          progress=False),
                                repeats=1, warmup=0)
                res = time_call(lambda out=out: run_navigation(out, "test", nav), repeats=1, warmup=0)
                pol = res.result.summary["policies"]
                f, o = pol["frontier"]["overall"], pol["oracle"]["overall"]
                rows.append([f"{rng:g}", f"{step:g}", ci(f["steps"]), ci(f["exploration_ratio"], True),
                             ci(f["exploration_ratio_canvas"], True), ci(f["steps_to_reach"]), ci(o["steps"]),
                             ci(o["steps_to_reach"]), f"{gen.median:.1f}", f"{res.median:.1f}"])
                print(f"range {rng:g} step {step:g}: frontier Steps {f['steps']['mean']:.1f}, "
                      f"ER inside {100 * f['exploration_ratio']['mean']:.1f}%, gen {gen.median:.1f}s "
                      f"nav {res.median:.1f}s", flush=True)
    print(f"\ntest split {res.result.episodes.source.get('layouts')} layouts per config")
    print(markdown(("range_px", "step_px", "frontier Steps", "ER inside %", "ER canvas %", "frontier reach",
                    "oracle Steps", "oracle reach", "gen s", "nav s"), rows, [True] * 10))
    print(f"paper (frontier, w/o SemSight): Steps {PAPER_STEPS}, Exploration Ratio {100 * PAPER_RATIO:.1f}%")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
