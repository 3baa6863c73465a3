"""Navigation: episodes, policies, metrics, JSON records, lockstep runner (hand-made and procedural plans)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from torch import nn

from semsight_bench import semantics as sem
from semsight_bench.errors import UserError
from semsight_bench.floorplans.types import Floorplan
from semsight_bench.navigation import world
from semsight_bench.navigation.agent import NavAgent
from semsight_bench.navigation.config import FrontierRankRule, MassPerCostRule, NavigationConfig
from semsight_bench.navigation.episodes import (
    EpisodeList,
    NavEpisode,
    eligible_targets,
    load_episodes,
    make_episodes,
)
from semsight_bench.navigation.metrics import EpisodeResult, spl_value, summary_table
from semsight_bench.navigation.policies import make_policy, parse_policies
from semsight_bench.navigation.records import NavResults, read_results, write_results
from semsight_bench.navigation.runner import BatchedPredictor, TruthPredictor, run_policies, run_policy
from semsight_bench.navigation.scoring import cluster_scores, window_mean_unknown
from semsight_bench.sim import SimConfig
from semsight_bench.sim.planning import path_length

SIM = SimConfig(range_px=16)


def run_navigation(plans, eps, policies, sim, model=None, batch_size=32, lockstep=64, keep=None):
    """The in-memory runner with a model (or an agent-level predictor such as TruthPredictor)."""
    pred = (model if model is None or isinstance(model, TruthPredictor)
            else BatchedPredictor(model, batch_size))
    return run_policies(plans, eps, policies, sim, pred, lockstep, keep)


def _plan(door: bool = True, opening: bool = False, size: int = 64) -> Floorplan:
    """Living room (left) and bedroom (right) split by a wall with one 10-px door (or none).

    ``opening`` adds a kitchen below the living room joined by a wide opening, visible from the living room.
    """
    lab = np.full((size, size), sem.OUTSIDE, np.uint8)
    lab[2 : size - 2, 2 : size - 2] = sem.WALL
    lab[5 : size - 5, 5:30] = sem.LIVING_ROOM
    lab[5 : size - 5, 33 : size - 5] = sem.BEDROOM
    if door:
        lab[size - 18 : size - 8, 30:33] = sem.DOORWAY
    if opening:
        lab[40 : size - 5, 5:30] = sem.KITCHEN
    inst = np.zeros(lab.shape, np.int32)
    for i, c in enumerate((sem.LIVING_ROOM, sem.BEDROOM, sem.KITCHEN), start=1):
        inst[lab == c] = i
    return Floorplan(lab, inst, "test", f"hand-{int(door)}{int(opening)}")


class ConstantTargetNet(nn.Module):
    """A stand-in predictor: target logits from a fixed per-pixel map (plus the query, to check batching)."""

    def __init__(self, prob: np.ndarray) -> None:
        super().__init__()
        self.register_buffer("logit",
                             torch.logit(torch.from_numpy(prob.astype(np.float32)).clamp(1e-4, 1 - 1e-4)))
        self.in_channels = 14
        self.calls = 0
        self.batch_sizes: list[int] = []

    def forward(self, x: torch.Tensor, query: torch.Tensor):
        assert x.shape[1] == 14
        self.calls += 1
        self.batch_sizes.append(int(x.shape[0]))
        b, _, h, w = x.shape
        tgt = self.logit[None, None].expand(b, 1, h, w) + 0.0 * query[:, None, None, None].float()
        return torch.zeros(b, sem.NUM_CLASSES, h, w), tgt


def _episode(plan: Floorplan, start: tuple[int, int], target: int) -> EpisodeList:
    maps = world.PlanMaps.build(plan.labels, SIM)
    ep = NavEpisode(0, 0, plan.id, start, target, maps.distance_to_class(target, start))
    return EpisodeList([ep], 0, SIM.to_dict(), 200, [plan.id])


# --------------------------------------------------------------------------- hand-made plans
def test_target_behind_single_door_is_found_by_every_policy():
    plan = _plan(door=True)
    start = (10, 12)  # top of the living room, far from the door at the bottom
    assert not world.initial_view(plan.labels, start, SIM)[plan.labels == sem.BEDROOM].any()
    eps = _episode(plan, start, sem.BEDROOM)
    assert math.isfinite(eps.episodes[0].shortest_path_px)
    model = ConstantTargetNet(np.full(plan.shape, 0.5))
    policies = [make_policy(n) for n in ("frontier", "semsight", "oracle")]
    records, traces, _ = run_navigation([plan], eps, policies, SIM, model=model, keep={0})
    for r in records:
        assert r.success, r
        assert r.end_reason == "success"
        assert r.steps <= r.steps_to_reach < 200
    # every trajectory goes through the door to stand on a bedroom cell
    for name, t in traces.items():
        cells = np.floor(t[0].path.astype(np.float64) + 0.5).astype(int)
        p = t[0].path.astype(np.float64)
        dense = np.concatenate([p[:-1] + f * (p[1:] - p[:-1]) for f in np.linspace(0, 1, 9)])
        dcells = np.floor(dense + 0.5).astype(int)
        assert (plan.labels[dcells[:, 0], dcells[:, 1]] == sem.DOORWAY).any(), name
        assert (plan.labels[dcells[:, 0], dcells[:, 1]] != sem.WALL).all(), name
        assert plan.labels[tuple(cells[-1])] == sem.BEDROOM
        assert plan.traversable[cells[:, 0], cells[:, 1]].all()
        assert (np.hypot(*np.diff(t[0].path, axis=0).T) <= SIM.step_px + 1e-4).all()


def test_unreachable_target_ends_as_failure_without_hanging():
    plan = _plan(door=False)
    eps = _episode(plan, (10, 12), sem.BEDROOM)
    assert eps.episodes[0].shortest_path_px == math.inf
    model = ConstantTargetNet(np.full(plan.shape, 0.5))
    for name in ("frontier", "semsight", "oracle"):
        maps = world.PlanMaps.build(plan.labels, SIM)
        agent = NavAgent(plan, maps, eps.episodes[0], make_policy(name), SIM, max_steps=10_000)
        n = 0
        while not agent.done:
            if agent.prepare():
                agent.set_prediction(np.full(plan.shape, 0.5, np.float32))
            agent.advance()
            n += 1
            assert n < 500, f"{name} keeps running on an unreachable target"
        r = agent.result()
        assert not r.success and r.steps_to_reach == 10_000 and r.spl == 0.0 and r.shortest_path_px is None
        assert r.steps == 10_000 and not r.discovered
        assert r.end_reason == "no_goal"
    del model


def test_unreachable_targets_are_never_drawn():
    with pytest.raises(UserError, match="valid episodes"):
        make_episodes([_plan(door=False)], 3, 0, SIM)  # from every start the only other room is walled off


def test_visible_target_is_excluded_from_the_episode_list():
    plan = _plan(door=True, opening=True)
    start = (30, 15)  # living room, kitchen in plain view through the opening
    seen = world.initial_view(plan.labels, start, SIM)
    assert seen[plan.labels == sem.KITCHEN].any()
    assert sem.KITCHEN not in eligible_targets(plan.labels, seen)
    eps = make_episodes([plan], 40, 3, SIM)
    for e in eps.episodes:
        view = world.initial_view(plan.labels, e.start, SIM)
        assert not view[plan.labels == e.target].any(), e
        assert (plan.labels == e.target).any()
        assert plan.traversable[e.start]
    assert len({e.target for e in eps.episodes}) >= 2


def test_episode_lists_are_deterministic():
    plan = _plan(opening=True)
    a = make_episodes([plan], 10, 5, SIM).to_json()
    b = make_episodes([plan], 10, 5, SIM).to_json()
    c = make_episodes([plan], 10, 6, SIM).to_json()
    assert a == b and a != c


# ------------------------------------------------------------------------ procedural episodes
@pytest.fixture(scope="module")
def procedural_run():
    from semsight_bench.floorplans.procedural import generate_floorplan

    sim = SimConfig()
    plans = [generate_floorplan(s) for s in (11, 12, 13)]
    eps = make_episodes(plans, 6, 0, sim, max_steps=300)
    policies = [make_policy(n) for n in ("frontier", "semsight", "oracle")]
    model = ConstantTargetNet(np.random.default_rng(0).random((256, 256)))
    records, _, stats = run_navigation(plans, eps, policies, sim, model=model, batch_size=4, lockstep=6)
    return plans, eps, records, stats, model


def test_oracle_is_exact_and_never_beaten(procedural_run):
    _, eps, records, _, _ = procedural_run
    by = {(r.policy, r.episode): r for r in records}
    for e in eps.episodes:
        oracle = by[("oracle", e.index)]
        assert oracle.success
        assert oracle.spl == pytest.approx(1.0, abs=1e-9)
        assert oracle.path_length_px <= e.shortest_path_px + 1e-6
        # discretisation: the robot stands on q up to one step before the path's end
        assert oracle.steps_to_reach == pytest.approx(e.shortest_path_px / 4.0, abs=1.0 + 1e-6)
        for name in ("frontier", "semsight"):
            assert by[(name, e.index)].steps_to_reach >= oracle.steps_to_reach - 1, (name, e)


def test_semsight_predictions_are_batched(procedural_run):
    _, eps, records, stats, model = procedural_run
    assert stats.predicted_maps == sum(r.predictions for r in records if r.policy == "semsight") > 0
    assert max(model.batch_sizes) > 1  # several episodes shared a forward pass
    assert max(model.batch_sizes) <= 4  # chunked by batch_size


def test_lockstep_does_not_change_results(procedural_run):
    plans, eps, records, _, model = procedural_run
    sim = SimConfig()
    one_by_one, _ = run_policy(plans, eps, make_policy("semsight"), sim, BatchedPredictor(model, 1),
                               lockstep=1)
    batched = [r for r in records if r.policy == "semsight"]
    assert one_by_one == batched


def test_perfect_prediction_beats_frontier_on_average():
    """With P_q = the true target map the scoring rule must pay off (a check of the rule, not of a model)."""
    from semsight_bench.floorplans.procedural import generate_floorplan

    sim = SimConfig()
    plans = [generate_floorplan(s) for s in range(20, 28)]
    eps = make_episodes(plans, 16, 1, sim)
    records, _, _ = run_navigation(plans, eps, [make_policy("frontier"), make_policy("semsight")], sim,
                                   model=TruthPredictor())
    steps = {p: np.mean([r.steps for r in records if r.policy == p]) for p in ("frontier", "semsight")}
    assert steps["semsight"] < steps["frontier"]


# ---------------------------------------------------------------------------------- pieces
def test_scoring_prefers_probable_and_near_clusters():
    h, w = 40, 40
    unknown = np.zeros((h, w), bool)
    unknown[:, 30:] = True
    unknown[:, :5] = True
    labels = np.zeros((h, w), np.int32)
    labels[10:20, 29] = 1  # cluster 1 at the right, next to unknown
    labels[10:20, 5] = 2  # cluster 2 at the left
    prob = np.zeros((h, w), np.float32)
    prob[:, 30:] = 0.8
    wm = window_mean_unknown(prob, unknown, 4)
    dist = np.full((h, w), 10.0)
    score, s, d = cluster_scores(labels, 2, wm, dist, lambda_px=64)
    assert s[0] == pytest.approx(0.8) and s[1] == pytest.approx(0.0)
    assert score[0] > score[1]
    dist[labels == 1] = np.inf  # unreachable cluster never wins
    score, _, _ = cluster_scores(labels, 2, wm, dist, lambda_px=64)
    assert score[0] == -np.inf and np.argmax(score) == 1
    # with no prediction the rule reduces to the nearest cluster
    dist = np.where(labels == 1, 5.0, 20.0)
    score, _, _ = cluster_scores(labels, 2, np.zeros((h, w), np.float32), dist, lambda_px=64)
    assert np.argmax(score) == 0


def test_spl_and_path_length():
    assert spl_value(True, 10.0, 20.0) == 0.5
    assert spl_value(True, 10.0, 8.0) == 1.0
    assert spl_value(False, 10.0, 10.0) == 0.0
    assert spl_value(True, None, 10.0) == 0.0
    assert path_length(np.array([[0, 0], [3, 4], [3, 5]])) == pytest.approx(6.0)


def _record(ep, policy, steps, success=True, target=0):
    return EpisodeResult(ep, policy, target, steps, steps, success, 1.0 if success else 0.0, float(steps * 4),
                         float(steps * 4), 0.5, 0.2, 0.5, success, 0, "success" if success else "max_steps")


def test_summary_per_class_and_paired():
    recs = [
        _record(0, "frontier", 10), _record(1, "frontier", 20, target=1), _record(2, "frontier", 300, False),
        _record(0, "semsight", 8), _record(1, "semsight", 15, target=1), _record(2, "semsight", 300, False),
    ]
    s = summary_table(recs)
    assert s["policies"]["frontier"]["overall"]["steps"]["mean"] == pytest.approx(110.0)
    assert s["policies"]["semsight"]["overall"]["success"]["mean"] == pytest.approx(2 / 3)
    assert set(s["policies"]["frontier"]["per_class"]) == {"bedroom", "living_room"}
    assert s["paired_vs_frontier"]["semsight"]["steps_difference"]["mean"] == pytest.approx(-7 / 3)


def test_summary_intervals_resample_layouts_together():
    """20 layouts x 3 episodes, steps decided by the layout (10 or 30): the layout bootstrap treats 20
    units, so its interval is wider than the episode bootstrap's (60 units); paired differences too."""
    layout_of = {ep: ep // 3 for ep in range(60)}
    recs = [_record(ep, "frontier", 10 if (ep // 3) % 2 else 30) for ep in range(60)]
    recs += [_record(ep, "semsight", (10 if (ep // 3) % 2 else 30) - (ep // 3) % 2 * 4) for ep in range(60)]
    by_layout = summary_table(recs, layout_of=layout_of)
    by_episode = summary_table(recs)
    lay = by_layout["policies"]["frontier"]["overall"]["steps"]
    epi = by_episode["policies"]["frontier"]["overall"]["steps"]
    assert lay["mean"] == epi["mean"] == pytest.approx(20.0) and lay["n"] == 60
    assert lay["method"] == "layout-bootstrap" and epi["method"] == "episode-bootstrap"
    # a resample's mean is 10 + K, K ~ Binomial(20, 1/2) layouts at 30 steps: quantiles 6 and 14 (within one)
    assert lay["low"] == pytest.approx(16.0, abs=1.1) and lay["high"] == pytest.approx(24.0, abs=1.1)
    assert (lay["high"] - lay["low"]) > 1.3 * (epi["high"] - epi["low"])
    diff = by_layout["paired_vs_frontier"]["semsight"]["steps_difference"]
    assert diff["mean"] == pytest.approx(-2.0) and diff["method"] == "paired-layout-bootstrap"
    assert -4.0 <= diff["low"] < -2.0 < diff["high"] <= 0.0
    assert by_layout["interval"]["layouts"] == 20 and by_layout["interval"]["draws"] == 1000
    assert summary_table(recs, layout_of=layout_of) == by_layout  # seeded: the same bounds every time
    with pytest.raises(UserError, match="no layout index"):
        summary_table(recs, layout_of={0: 0})


def test_json_round_trip(tmp_path):
    plan = _plan(opening=True)
    eps = make_episodes([plan], 5, 2, SIM, source={"note": "test"})
    p = tmp_path / "eps.json"
    p.write_text(json.dumps(eps.to_json()))
    back = load_episodes(p)
    assert back.to_json() == eps.to_json()
    back.check_plans([plan])
    records, _, _ = run_navigation([plan], eps, [make_policy("frontier")], SIM)
    res = NavResults(eps, records, {"k": 1})
    out = write_results(tmp_path / "nav.json", res)
    again = read_results(out)
    assert again.records == records and again.to_json() == res.to_json()
    assert res.summary["interval"]["method"] == "layout-bootstrap"  # from the episode list's layout_index
    assert load_episodes(out).to_json() == eps.to_json()  # a result file carries its episode list


def test_bad_episode_files_fail_clearly(tmp_path):
    plan = _plan(opening=True)
    raw = make_episodes([plan], 2, 0, SIM).to_json()
    bad = json.loads(json.dumps(raw))
    bad["episodes"][1]["target"] = 7
    (tmp_path / "a.json").write_text(json.dumps(bad))
    with pytest.raises(UserError, match=r"episodes\[1\].*target"):
        load_episodes(tmp_path / "a.json")
    bad = json.loads(json.dumps(raw))
    bad["sim"]["step_px"] = -1
    (tmp_path / "b.json").write_text(json.dumps(bad))
    with pytest.raises(UserError, match="step_px"):
        load_episodes(tmp_path / "b.json")
    (tmp_path / "c.json").write_text("{not json")
    with pytest.raises(UserError, match="not valid JSON"):
        load_episodes(tmp_path / "c.json")
    with pytest.raises(UserError, match="not found"):
        load_episodes(tmp_path / "missing.json")
    other = _plan(door=False)
    with pytest.raises(UserError, match="expects"):
        EpisodeList.from_json(raw).check_plans([other])


def test_parse_policies():
    assert parse_policies("frontier, oracle,frontier") == ["frontier", "oracle"]
    with pytest.raises(UserError, match="unknown policy 'greedy'"):
        parse_policies("frontier,greedy")
    with pytest.raises(UserError, match="--lambda-px"):
        NavigationConfig(rule=FrontierRankRule(lambda_px=0)).validate()
    with pytest.raises(UserError, match="--semsight-rule"):
        NavigationConfig(rule="greedy").validate()
    with pytest.raises(UserError, match="--pq-source"):
        NavigationConfig(pq_source="oracle").validate()
    with pytest.raises(UserError, match="navigation: unknown key"):
        NavigationConfig.from_dict({"lamda_px": 3})
    with pytest.raises(UserError, match="--blocked-threshold"):
        NavigationConfig(rule=MassPerCostRule(blocked_threshold=1.0)).validate()
    with pytest.raises(UserError, match="--blocked-cost"):
        NavigationConfig(rule=MassPerCostRule(blocked_cost=-1.0)).validate()
    assert make_policy("semsight").config()["rule"] == "mass-per-cost"
    assert make_policy("semsight", NavigationConfig(rule="frontier-rank")).config()["rule"] == "frontier-rank"


def test_margin_skips_unknown_cells_next_to_explored_space():
    from semsight_bench.navigation.scoring import counted_unknown

    unknown = np.zeros((20, 20), bool)
    unknown[:, 10:] = True
    assert counted_unknown(unknown, 0) is unknown
    deep = counted_unknown(unknown, 3)
    assert not deep[:, :13].any() and deep[:, 13:].all()  # cols 10-12 lie within 3 px of the known cols


def test_mass_per_cost_prices_unknown_cells_by_predicted_walls():
    """Unknown cells cost unknown_cost + blocked_cost x (P_blocked beyond the threshold); known clear
    cells 1."""
    rule = MassPerCostRule(wall_cost=0.0, room_cost=1.0, blocked_cost=10.0, blocked_threshold=0.5)
    policy = make_policy("semsight", NavigationConfig(rule=rule))
    explored = np.zeros((4, 4), bool)
    explored[:, 0] = True
    traversable = np.ones((4, 4), bool)
    labels = np.full((4, 4), sem.LIVING_ROOM, np.uint8)
    blocked = np.zeros((4, 4), np.float32)
    blocked[:, 2] = 0.75
    blocked[:, 3] = 0.4  # below the threshold: no extra cost
    cost = policy.cost_map(explored, traversable, labels, explored.copy(), sem.BEDROOM, blocked)
    np.testing.assert_allclose(cost[:, 0], 1.0)
    np.testing.assert_allclose(cost[:, 1], 2.0)  # unknown, predicted clear
    np.testing.assert_allclose(cost[:, 2], 2.0 + 10.0 * 0.5)  # (0.75 - 0.5) / (1 - 0.5) = 0.5
    np.testing.assert_allclose(cost[:, 3], 2.0)
    without = policy.cost_map(explored, traversable, labels, explored.copy(), sem.BEDROOM, None)
    np.testing.assert_allclose(without[:, 2], 2.0)


def _reference_weighted_dijkstra(cost: np.ndarray, src: int) -> np.ndarray:
    """Plain heapq Dijkstra over the same edges as the policy's kernel: mean cell cost times edge length,
    8-connected, no corner cutting."""
    import heapq

    h, w = cost.shape
    dist = np.full(h * w, np.inf)
    dist[src] = 0.0
    heap = [(0.0, src)]
    while heap:
        d, u = heapq.heappop(heap)
        if d > dist[u]:
            continue
        r, c = divmod(u, w)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if (dr, dc) == (0, 0) or not (0 <= rr < h and 0 <= cc < w) or not np.isfinite(cost[rr, cc]):
                    continue
                if dr and dc and not (np.isfinite(cost[r, cc]) and np.isfinite(cost[rr, c])):
                    continue
                nd = d + (math.sqrt(2.0) if dr and dc else 1.0) * 0.5 * (cost[r, c] + cost[rr, cc])
                if nd < dist[rr * w + cc]:
                    dist[rr * w + cc] = nd
                    heapq.heappush(heap, (nd, rr * w + cc))
    return dist


@pytest.mark.parametrize("seed", range(4))
def test_weighted_geodesic_stops_early_with_the_full_search_answer(seed):
    """The mass-per-cost search settles cells exactly as a full Dijkstra does and stops only once no
    unsettled cell can score higher: the distances it returns are the full search's, and the best cell
    of `mass_per_cost` is the same."""
    from semsight_bench.navigation.policies import _weighted_geodesic
    from semsight_bench.navigation.scoring import mass_per_cost

    rng = np.random.default_rng(seed)
    h, w = 40, 36
    cost = rng.choice([1.0, 2.0, 5.0], size=(h, w))
    cost[rng.random((h, w)) < 0.15] = np.inf
    src = int(np.flatnonzero(np.isfinite(cost.ravel()))[0])
    cost.flat[src] = 1.0
    unknown = rng.random((h, w)) < 0.7
    mass = (rng.random((h, w)) * (rng.random((h, w)) < 0.3) * 20).astype(np.float32)
    eligible = unknown & (mass > 1e-6)
    full = _weighted_geodesic(cost, src, mass.astype(np.float64), np.zeros((h, w), bool), 16.0)
    np.testing.assert_allclose(full, _reference_weighted_dijkstra(cost, src), rtol=1e-12)
    early = _weighted_geodesic(cost, src, mass.astype(np.float64), eligible, 16.0)
    settled = np.isfinite(early)
    assert settled.sum() < np.isfinite(full).sum()  # it did stop early
    np.testing.assert_array_equal(early[settled], full[settled])
    best_full = np.argmax(mass_per_cost(mass, full.reshape(h, w), unknown, 16.0))
    best_early = np.argmax(mass_per_cost(mass, early.reshape(h, w), unknown, 16.0))
    assert best_early == best_full
