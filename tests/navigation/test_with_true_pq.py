"""Navigation with the true P_q (``--pq-source truth``): the best rule near the oracle, self-consistent
metrics, the CLI without a checkpoint, the library API."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from semsight_bench.cli import main
from semsight_bench.errors import UserError
from semsight_bench.navigation import MassPerCostRule, NavigationConfig, run_navigation
from semsight_bench.navigation.metrics import METRIC_KEYS, spl_value
from semsight_bench.navigation.records import read_results

RECORD_KEYS = {"steps", "steps_to_reach", "success", "spl", "path_length_px", "shortest_path_px",
               "exploration_ratio", "exploration_ratio_canvas", "exploration_ratio_end", "policy", "episode",
               "target"}


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """30 procedural layouts (seed 7, the default preset: the plans the navigation bars below were measured
    on), 24 of them in the test split, default simulator except a short recording."""
    from semsight_bench.dataset.generate import GenerateConfig, generate_dataset
    from semsight_bench.sim import SimConfig

    out = tmp_path_factory.mktemp("truepq")
    cfg = GenerateConfig(layouts=30, seed=7, layouts_per_shard=10, splits=(0.1, 0.1, 0.8),
                         sim=SimConfig(max_steps=20, frame_every=2, num_frames=10).to_dict(),
                         # placement-invariant: 256 px is faster
                         procedural={}, frame={"kind": "centred", "canvas": 256})
    generate_dataset(cfg, out, progress=False)
    return out


@pytest.fixture(scope="module")
def truth_runs(dataset, tmp_path_factory):
    """50 episodes (seed 3): every policy with the default rule, and the frontier-rank rule, P_q = truth."""
    out = tmp_path_factory.mktemp("truepqres")
    cfg = NavigationConfig(episodes=50, seed=3, pq_source="truth")
    best = run_navigation(dataset, "test", cfg, out=out / "best.json")
    rank = run_navigation(dataset, "test", cfg.with_(rule="frontier-rank", policies=("semsight",)),
                          episodes_file=out / "best.json")
    return best, rank, out / "best.json"


def _mean(records, policy, key):
    return float(np.mean([getattr(r, key) for r in records if r.policy == policy]))


def _truth_steps(truth_runs) -> dict[str, float]:
    best, _, _ = truth_runs
    return {p: _mean(best.records, p, "steps") for p in ("frontier", "semsight", "oracle")}


def test_truth_best_rule_is_within_15_percent_of_oracle(truth_runs):
    """With a perfect P_q the default rule is within 15% of the oracle (measured 17.8 against 16.4, +8.5%;
    21.5 without P_blocked)."""
    steps = _truth_steps(truth_runs)
    assert steps["semsight"] <= 1.15 * steps["oracle"], steps


def test_truth_blocked_map_is_what_brings_the_rule_near_the_oracle(dataset, truth_runs):
    """Without the predicted wall / outside map the same rule on the same episodes is slower (measured 21.5
    against 17.8 steps)."""
    _, _, path = truth_runs
    cfg = NavigationConfig(episodes=50, seed=3, pq_source="truth", policies=("semsight",),
                           rule=MassPerCostRule(blocked_cost=0.0))
    plain = run_navigation(dataset, "test", cfg, episodes_file=path)
    assert _truth_steps(truth_runs)["semsight"] < 0.95 * _mean(plain.records, "semsight", "steps")


def test_truth_best_rule_beats_frontier_and_the_ranking_rule(truth_runs):
    """The rule against frontier (measured 17.8 against 51.3 steps) and the ranking rule (33.7) on the same
    episodes."""
    _, rank, _ = truth_runs
    steps = _truth_steps(truth_runs)
    assert steps["semsight"] <= 1.3 * steps["oracle"], steps
    assert steps["semsight"] <= 0.45 * steps["frontier"], steps
    # the default rule is the better of the two semsight rules on the same episodes
    assert steps["semsight"] <= 0.8 * _mean(rank.records, "semsight", "steps"), steps


def test_metrics_are_self_consistent(truth_runs):
    best, _, path = truth_runs
    raw = json.loads(path.read_text())
    assert raw["version"] == 2
    for rec in raw["records"]:
        assert RECORD_KEYS <= set(rec)
    max_steps = best.episodes.max_steps
    for r in best.records:
        assert 0 <= r.steps <= r.steps_to_reach <= max_steps  # discovery <= reach
        assert r.success == (r.steps_to_reach < max_steps or r.end_reason == "success")
        assert not r.success or r.discovered
        assert r.spl == pytest.approx(spl_value(r.success, r.shortest_path_px, r.path_length_px), abs=1e-12)
        if r.success:
            assert r.spl == pytest.approx(r.shortest_path_px / max(r.path_length_px, r.shortest_path_px))
        for k in ("exploration_ratio", "exploration_ratio_canvas", "exploration_ratio_end"):
            assert 0.0 <= getattr(r, k) <= 1.0
        if r.policy == "oracle":
            assert r.success and r.spl == pytest.approx(1.0, abs=1e-6)
    summary = best.summary
    assert summary == raw["summary"]
    for policy, entry in summary["policies"].items():
        for key in METRIC_KEYS:
            assert (entry["overall"][key]["mean"]
                    == pytest.approx(_mean(best.records, policy, key))), (policy, key)
    paired = summary["paired_vs_frontier"]["semsight"]
    for key in METRIC_KEYS:
        diff = _mean(best.records, "semsight", key) - _mean(best.records, "frontier", key)
        assert paired[f"{key}_difference"]["mean"] == pytest.approx(diff, abs=1e-9)
    assert set(summary["policies"]["semsight"]["per_class"]) <= {"bedroom", "living_room", "kitchen",
                                                                "bathroom", "balcony", "storage"}


def test_cli_truth_needs_no_checkpoint(dataset, tmp_path, capsys):
    out = tmp_path / "t.json"
    assert main(["navigate", "--data", str(dataset), "--episodes", "3", "--policies", "frontier,semsight",
                 "--pq-source", "truth", "--semsight-rule", "frontier-rank", "--out", str(out), "--max-steps",
                 "80"]) == 0
    res = read_results(out)
    nav = res.config["navigation"]
    assert nav["pq_source"] == "truth" and nav["rule"]["name"] == "frontier-rank"
    assert all(r.predictions > 0 for r in res.records if r.policy == "semsight")
    assert "Steps" in capsys.readouterr().out
    assert main(["navigate", "--data", str(dataset), "--episodes", "2", "--policies", "semsight", "--out",
                 str(tmp_path / "x.json"), "--mass-window-px", "-1", "--pq-source", "truth"]) == 2
    assert "--mass-window-px" in capsys.readouterr().err


def test_library_refuses_semsight_without_predictor(dataset):
    with pytest.raises(UserError, match="needs a predictor"):
        run_navigation(dataset, "test", NavigationConfig(episodes=1, policies=("semsight",)))


def test_frontier_matches_the_data_policy_movement(dataset):
    """Until it sees the target, navigation's frontier agent moves exactly like the simulator's `Explorer`."""
    from semsight_bench.navigation.data import load_split_plans
    from semsight_bench.navigation.episodes import make_episodes
    from semsight_bench.navigation.policies import make_policy
    from semsight_bench.navigation.runner import run_policy
    from semsight_bench.sim import Explorer, SimConfig

    plans, sim, _ = load_split_plans(dataset, "test", 4)
    eps = make_episodes(plans, 3, 0, sim, max_steps=40)
    _, traces = run_policy(plans, eps, make_policy("frontier"), sim, keep={0, 1, 2})
    for e in eps.episodes:
        ex = Explorer(SimConfig.from_dict({**sim.to_dict(), "max_steps": 40, "frame_every": 1,
                                           "num_frames": 1}))
        ex.reset(plans[e.layout_index], 0, start=e.start, heading=0.0)
        n = traces[e.index].record.steps  # discovery: target mode takes over from the next step
        for _ in range(n):
            ex.step()
        np.testing.assert_array_equal(ex.state.path[: n + 1], traces[e.index].path[: n + 1])
    assert math.isfinite(eps.episodes[0].shortest_path_px)
