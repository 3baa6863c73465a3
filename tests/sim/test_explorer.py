"""Explorer and run_exploration: episode contract, physical correctness, determinism, coverage."""

import math

import numpy as np
import pytest

from semsight_bench import semantics as sem
from semsight_bench.errors import UserError
from semsight_bench.sim import Explorer, SimConfig, run_exploration, toyplans
from semsight_bench.sim.frontier import valid_frontier_mask

TOL = 0.1  # a line of sight may graze a wall cell within this many px of its border (discretisation)


def _cells(points):
    return np.floor(np.asarray(points, np.float64) + 0.5).astype(np.int64)


def _visible_from(wall: np.ndarray, origin: np.ndarray, cell: tuple[int, int]) -> bool:
    """Independent line-of-sight test: a straight segment from ``origin`` to some point of ``cell``
    (5x5 sample points) that crosses no wall cell's interior (shrunk by TOL) other than ``cell``."""
    off = np.linspace(-0.45, 0.45, 5)
    q = np.stack(np.meshgrid(off, off, indexing="ij"), -1).reshape(-1, 2) + np.asarray(cell, np.float64)
    length = float(np.hypot(*(q.mean(0) - origin)))
    t = np.linspace(0.0, 1.0, max(2, int(length / 0.05) + 2))
    pts = origin[None, None, :] + t[None, :, None] * (q - origin)[:, None, :]  # (25, K, 2)
    c = np.floor(pts + 0.5)
    frac = pts + 0.5 - c
    inner = ((frac > TOL) & (frac < 1 - TOL)).all(-1)
    ci = c.astype(np.int64)
    h, w = wall.shape
    ok = (ci[..., 0] >= 0) & (ci[..., 0] < h) & (ci[..., 1] >= 0) & (ci[..., 1] < w)
    hits = np.zeros(ci.shape[:2], bool)
    hits[ok] = wall[ci[..., 0][ok], ci[..., 1][ok]]
    hits &= inner & ~((ci[..., 0] == cell[0]) & (ci[..., 1] == cell[1]))
    return bool((~hits.any(axis=1)).any())


def _check_line_of_sight(plan, ep, cfg, n_cells=120, seed=0):
    wall = plan.labels == sem.WALL
    rng = np.random.default_rng(seed)
    for k in (0, ep.num_frames - 1):
        # the sensor sits at cell centres
        origins = np.unique(_cells(ep.path[: int(ep.frame_steps[k]) + 1]), axis=0).astype(np.float64)
        seen = np.argwhere(ep.explored[k])
        for cell in seen[rng.choice(len(seen), size=min(n_cells, len(seen)), replace=False)]:
            d = np.hypot(*(origins - cell).T)
            near = origins[np.argsort(d)][np.sort(d) <= cfg.range_px + 1.5]
            assert any(_visible_from(wall, o, tuple(cell))
                       for o in near), f"cell {tuple(cell)} seen through a wall"


def _check_episode(plan, ep, cfg):
    s, f = cfg.max_steps, cfg.num_frames
    assert ep.path.dtype == np.float32 and ep.path.shape == (s + 1, 2)
    assert ep.frame_steps.dtype == np.int16 and ep.frame_steps.tolist() == list(cfg.frame_steps)
    assert ep.explored.dtype == np.bool_ and ep.explored.shape == (f, *plan.shape)
    cells = _cells(ep.path)
    assert plan.traversable[cells[:, 0], cells[:, 1]].all()  # every path point traversable
    step = np.hypot(*np.diff(ep.path.astype(np.float64), axis=0).T)
    assert step.max() <= cfg.step_px  # consecutive points at most step_px apart
    assert (ep.explored[1:] >= ep.explored[:-1]).all()  # explored never shrinks
    if ep.steps_taken < s:
        assert (ep.path[ep.steps_taken:] == ep.path[ep.steps_taken]).all()


@pytest.fixture(scope="module")
def apartment():
    return toyplans.apartment()


def test_episode_contract_and_physics_on_toy_apartment(apartment):
    cfg = SimConfig()
    for seed in (0, 1):
        ep = run_exploration(apartment, cfg, seed)
        _check_episode(apartment, ep, cfg)
        _check_line_of_sight(apartment, ep, cfg, n_cells=40, seed=seed)
        trav = apartment.traversable
        assert (ep.explored[-1] & trav).sum() / trav.sum() >= 0.9


def test_step_by_step_monotone_and_moves(apartment):
    ex = Explorer(SimConfig(max_steps=40, frame_every=10, num_frames=4))
    st = ex.reset(apartment, seed=5)
    prev = st.explored.copy()
    while ex.step():
        assert (st.explored >= prev).all()
        prev = st.explored.copy()
    assert st.step == 40 and st.done and not ex.step()
    assert np.array_equal(ex.episode().path, st.path)


def test_determinism(apartment):
    cfg = SimConfig(max_steps=60, num_frames=6)
    a, b = run_exploration(apartment, cfg, 11), run_exploration(apartment, cfg, 11)
    assert np.array_equal(a.path, b.path) and np.array_equal(a.explored, b.explored)
    assert a.steps_taken == b.steps_taken
    c = run_exploration(apartment, cfg, 12)
    assert not np.array_equal(a.path[0], c.path[0])


def test_early_stop_repeats_final_state():
    plan = toyplans.two_rooms(48)
    cfg = SimConfig(range_px=30.0)
    ep = run_exploration(plan, cfg, 0)
    assert ep.steps_taken < cfg.max_steps
    _check_episode(plan, ep, cfg)
    last = int(np.searchsorted(ep.frame_steps, ep.steps_taken))
    assert all(np.array_equal(ep.explored[k], ep.explored[-1]) for k in range(last, ep.num_frames))
    # only pockets below min_frontier_size stay unseen
    assert ep.explored[-1][plan.traversable].mean() >= 0.99


def test_goal_chooser_override(apartment):
    calls = []

    def farthest(ctx):
        calls.append(ctx.state.step)
        st = ctx.state
        frontier = valid_frontier_mask(st.explored, st.traversable, ctx.min_frontier_size) & ctx.plan_mask
        frontier[st.cell] = False
        d = np.where(frontier, ctx.distance(), -np.inf)
        i = int(np.argmax(d))
        return None if not np.isfinite(d.flat[i]) else divmod(i, d.shape[1])

    cfg = SimConfig(max_steps=30, num_frames=3)
    ex = Explorer(cfg, goal_chooser=farthest)
    ex.reset(apartment, seed=2)
    ep = ex.run()
    assert calls and ex.state.goal is not None
    _check_episode(apartment, ep, cfg)
    assert not np.array_equal(ep.path, run_exploration(apartment, cfg, 2).path)


def test_start_and_heading_can_be_given(apartment):
    ex = Explorer(SimConfig(max_steps=10, num_frames=1))
    st = ex.reset(apartment, start=(150, 150), heading=0.0)
    assert tuple(st.position) == (150.0, 150.0) and st.explored[150, 150]
    with pytest.raises(ValueError, match="not traversable"):
        ex.reset(apartment, start=(0, 0))


def test_config_validation_and_dict_roundtrip():
    cfg = SimConfig()
    assert SimConfig.from_dict(cfg.to_dict()) == cfg
    assert SimConfig.from_dict({"step_px": 3}).step_px == 3.0
    with pytest.raises(UserError, match="range_px"):
        SimConfig(range_px=-1).validate()
    with pytest.raises(UserError, match="max_steps"):
        SimConfig(max_steps=0).validate()
    with pytest.raises(UserError, match="num_frames"):
        SimConfig(frame_every=50, num_frames=5).validate()
    with pytest.raises(UserError, match="robot_radius"):
        SimConfig(robot_radius=1.5).validate()
    with pytest.raises(UserError, match="unknown key .stepsize."):
        SimConfig.from_dict({"stepsize": 3})
    with pytest.raises(UserError, match="sensor_drop"):
        SimConfig.from_dict({"sensor_drop": 1.0})


def _procedural():
    procedural = pytest.importorskip("semsight_bench.floorplans.procedural")
    return procedural.generate_floorplan


def _reachable(plan, start):
    from semsight_bench.sim import planning

    d, _ = planning.geodesic_distance(plan.traversable, [start])
    return np.isfinite(d)


def test_procedural_coverage_and_physics():
    generate = _procedural()
    cfg = SimConfig()
    fracs, first = [], []
    for seed in range(6):
        plan = generate(seed)
        ep = run_exploration(plan, cfg, seed)
        _check_episode(plan, ep, cfg)
        if seed < 2:
            _check_line_of_sight(plan, ep, cfg, n_cells=50, seed=seed)
        reach = _reachable(plan, tuple(_cells(ep.path[:1])[0]))
        fracs.append((ep.explored[-1] & reach).sum() / reach.sum())
        first.append((ep.explored[0] & reach).sum() / reach.sum())
    assert np.mean(fracs) >= 0.9, fracs
    assert min(first) >= 0.05, first  # the first frame (step 10) already covers a non-trivial area


@pytest.mark.slow
def test_procedural_coverage_many_plans():
    generate = _procedural()
    cfg = SimConfig()
    fracs = []
    for seed in range(100, 160):
        plan = generate(seed)
        ep = run_exploration(plan, cfg, seed)
        _check_episode(plan, ep, cfg)
        reach = _reachable(plan, tuple(_cells(ep.path[:1])[0]))
        fracs.append((ep.explored[-1] & reach).sum() / reach.sum())
        assert math.isfinite(fracs[-1])
    assert np.mean(fracs) >= 0.9 and np.min(fracs) >= 0.6


@pytest.mark.parametrize("overrides", [
    {"robot_radius": 0},
    {"robot_radius": 3},
    {"fov_deg": 90.0, "resolution_deg": 0.5},
    {"sensor_drop": 0.3},
    {"step_px": 1.5, "range_px": 20.0},
    {"min_frontier_size": 1, "replan_every": 1},
])
def test_other_configs_keep_the_physics(apartment, overrides):
    cfg = SimConfig(max_steps=60, num_frames=6, **overrides)
    ep = run_exploration(apartment, cfg, 4)
    _check_episode(apartment, ep, cfg)
    assert ep.steps_taken > 0 and ep.explored[-1].sum() > ep.explored[0].sum() > 50
    _check_line_of_sight(apartment, ep, cfg, n_cells=15)
    again = run_exploration(apartment, cfg, 4)
    assert np.array_equal(ep.explored, again.explored) and np.array_equal(ep.path, again.path)
