"""Navigation speed: episodes/s per policy (300-step budget) and semsight's prediction vs simulation split.

Runs the same seeded episode list on procedural plans under every policy and prints a table:
episodes/s, ms/step, and for semsight the share of wall time in prediction (encoding + forward)
vs simulation, batched lockstep against the naive reference (episodes one by one, batch of 1),
plus semsight steered by the true target mask (``pq_source = truth``) under both rules; the ratio column
is the batched run's speed-up over the naive one.
The predictor is a tiny smp UNet (resnet18, depth 3, random weights: speed does not depend on
training), the quick recipe's PSPNet (--quick, random weights) or any predictor given by --ckpt/--model.
For a model that pools its input first (``input_downsample``) a further row gives it the full input
(encoded at full size, then pooled by the net: the earlier path) against the states encoded already
pooled (the default; the same maps, bit for bit). Bar: frontier >= 20 episodes/s.

    python benchmarks/bench_nav.py [--episodes 60] [--layouts 20] [--max-steps 300] [--device cpu] [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses

from harness import Table, header, quick_recipe, set_threads, time_call


def _tiny_model():
    from predictors import UNet

    return UNet(encoder_name="resnet18", encoder_depth=3, decoder_channels=[32, 16, 8]).eval()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=60)
    ap.add_argument("--layouts", type=int, default=20)
    ap.add_argument("--max-steps", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--batch-size", type=int, default=32)
    ap.add_argument("--lockstep", type=int, default=64)
    ap.add_argument("--naive-episodes", type=int, default=None,
                    help="episodes for the one-by-one reference (default all)")
    ap.add_argument("--ckpt", default=None)
    ap.add_argument("--model", default=None)
    ap.add_argument("--quick", action="store_true", help="the quick recipe's PSPNet, random weights")
    ap.add_argument("--device", default="cpu", choices=("cpu", "cuda", "auto"))
    ap.add_argument("--threads", type=int, default=None, help="torch threads (default torch's)")
    args = ap.parse_args(argv)

    from semsight_bench.floorplans.procedural import generate_floorplan
    from semsight_bench.lightning.checkpoint import load_predictor, select_device
    from semsight_bench.navigation.config import NavigationConfig
    from semsight_bench.navigation.episodes import make_episodes
    from semsight_bench.navigation.policies import make_policy
    from semsight_bench.navigation.runner import BatchedPredictor, RunStats, TruthPredictor, run_policy
    from semsight_bench.sim import SimConfig

    set_threads(args.threads)
    sim = SimConfig()
    plans = [generate_floorplan(10_000 + i) for i in range(args.layouts)]
    episodes = make_episodes(plans, args.episodes, args.seed, sim, args.max_steps)
    if args.ckpt or args.model:
        model = load_predictor(args.ckpt, args.model, None, args.device)
    elif args.quick:
        from predictors import PSPNet

        model = PSPNet(**quick_recipe()).eval().to(select_device(args.device))
    else:
        model = _tiny_model().to(select_device(args.device))
    name = type(model).__name__
    device = next(iter(model.parameters()), None)
    print(header(f"navigation, {len(episodes)} episodes on {len(plans)} procedural plans, budget "
                 f"{args.max_steps} steps; model {name} on {device.device if device is not None else 'cpu'}"),
          flush=True)

    # warm-up: numba kernels and the first forward pass are not what we measure
    warm = dataclasses.replace(episodes, episodes=episodes.episodes[:2], max_steps=20)
    for p in ("frontier", "oracle"):
        run_policy(plans, warm, make_policy(p), sim)
    run_policy(plans, warm, make_policy("semsight"), sim, BatchedPredictor(model, 2), lockstep=2)
    rank = NavigationConfig(rule="frontier-rank")
    run_policy(plans, warm, make_policy("semsight", rank), sim, TruthPredictor())

    table = Table("run", ("ms/step", "Steps seen", "predict %", "maps", "CPU s"))
    naive_name = "semsight naive (one by one, batch 1)"
    per_map: dict[str, float] = {}

    def measure(label: str, policy: str, predictor=None, lockstep: int = 1, eps=episodes,
                rule: str = "mass-per-cost", baseline: str | None = None) -> None:
        stats = RunStats()
        pol = make_policy(policy, NavigationConfig(rule=rule))
        timing = time_call(lambda: run_policy(plans, eps, pol, sim, predictor, lockstep, stats=stats)[0],
                           repeats=1, warmup=0)
        recs, wall = timing.result, timing.median
        steps = sum(r.steps_to_reach for r in recs)  # steps simulated (the episode runs until reached)
        per_map[label] = 1000.0 * stats.predict_s / max(1, stats.predicted_maps)
        share = 100.0 * stats.predict_s / wall if stats.predicted_maps else 0.0
        cells = (f"{1000.0 * wall / max(1, steps):.3f}", f"{sum(r.steps for r in recs) / len(recs):.1f}",
                 f"{share:.1f}", stats.predicted_maps, f"{timing.cpu_median:.1f}")
        table.add_timing(label, timing, rate="episodes/s", units=len(recs), baseline=baseline, cells=cells)

    measure("frontier", "frontier")
    measure("oracle", "oracle")
    measure("semsight mass-per-cost, P_q truth", "semsight", TruthPredictor(), args.lockstep)
    measure("semsight frontier-rank, P_q truth", "semsight", TruthPredictor(), args.lockstep, rule=rank.rule)
    batched = f"semsight ({name}, lockstep {args.lockstep}, batch {args.batch_size})"
    measure(batched, "semsight", BatchedPredictor(model, args.batch_size), args.lockstep, baseline=naive_name)
    full_name = f"{batched}, the full input"
    if BatchedPredictor(model).input_pooling() > 1:
        class FullInput(BatchedPredictor):
            def input_pooling(self) -> int:
                return 1

        measure(full_name, "semsight", FullInput(model, args.batch_size), args.lockstep)
    naive_eps = dataclasses.replace(episodes, episodes=episodes.episodes[:args.naive_episodes or None])
    measure(naive_name, "semsight", BatchedPredictor(model, 1), 1, naive_eps)
    table.print()
    print(f"prediction {per_map[batched]:.1f} ms per map batched vs {per_map[naive_name]:.1f} ms one by one")
    if full_name in per_map:
        print(f"prediction from the pooled encoding {per_map[batched]:.1f} ms per map vs the full input "
              f"{per_map[full_name]:.1f} ms ({per_map[full_name] / per_map[batched]:.2f}x)")
    f_rate = table.row("frontier").value
    print(f"BAR frontier >= 20 episodes/s: {f_rate:.1f} -> {'PASS' if f_rate >= 20 else 'FAIL'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
