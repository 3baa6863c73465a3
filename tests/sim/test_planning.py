"""Geodesic distance (exact 8-connected Dijkstra), path extraction, clearance, fused frontier search."""

import heapq
import math

import numpy as np
import pytest

from semsight_bench.sim import frontier as fr
from semsight_bench.sim import planning as pl

S2 = math.sqrt(2)


def _reference(mask, src):
    """Plain heap Dijkstra with the same move rules (no corner cutting)."""
    h, w = mask.shape
    d = np.full((h, w), np.inf)
    d[src] = 0.0
    pq = [(0.0, src)]
    while pq:
        du, (r, c) = heapq.heappop(pq)
        if du > d[r, c]:
            continue
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                vr, vc = r + dr, c + dc
                if (dr, dc) == (0, 0) or not (0 <= vr < h and 0 <= vc < w) or not mask[vr, vc]:
                    continue
                if dr and dc and not (mask[r, vc] and mask[vr, c]):
                    continue
                nd = du + (S2 if dr and dc else 1.0)
                if nd < d[vr, vc]:
                    d[vr, vc] = nd
                    heapq.heappush(pq, (nd, (vr, vc)))
    return d


def test_distance_values_small_grid():
    m = np.ones((3, 4), bool)
    m[0, 2] = m[1, 2] = False
    d, hit = pl.geodesic_distance(m, [(1, 1)])
    assert hit is None
    # diagonals next to the blocked column would cut its corner, so the way round is axis moves
    exp = np.array([[S2, 1, np.inf, 5], [1, 0, np.inf, 4], [S2, 1, 2, 3]])
    np.testing.assert_allclose(d, exp)


def test_no_corner_cutting():
    m = np.array([[1, 0], [0, 1]], bool)
    d, _ = pl.geodesic_distance(m, [(0, 0)])
    assert np.isinf(d[1, 1])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_matches_reference_dijkstra(seed):
    rng = np.random.default_rng(seed)
    m = rng.random((30, 40)) > 0.25
    m[5, 5] = True
    d, _ = pl.geodesic_distance(m, [(5, 5)])
    ref = _reference(m, (5, 5))
    assert np.array_equal(np.isfinite(d), np.isfinite(ref))
    np.testing.assert_allclose(d[np.isfinite(d)], ref[np.isfinite(ref)], atol=1e-9)


def test_source_mask_and_targets_early_stop():
    m = np.ones((20, 20), bool)
    src = np.zeros_like(m)
    src[0, :] = True
    tg = np.zeros_like(m)
    tg[10, 3] = tg[15, 15] = True
    d, hit = pl.geodesic_distance(m, src, targets=tg)
    assert hit == (10, 3) and d[10, 3] == 10.0
    assert np.isinf(d[19, 0])  # beyond the stop distance: not settled, reported inf
    fin = np.isfinite(d)
    np.testing.assert_allclose(d[fin], np.broadcast_to(np.arange(20)[:, None], (20, 20))[fin])


def test_path_is_valid_and_shortest():
    rng = np.random.default_rng(7)
    m = rng.random((40, 40)) > 0.2
    m[0, 0] = m[39, 39] = True
    d, _ = pl.geodesic_distance(m, [(0, 0)])
    goal = tuple(np.argwhere(np.isfinite(d))[-1])
    path = pl.extract_path(m, d, goal)
    assert tuple(path[0]) == (0, 0) and tuple(path[-1]) == goal
    steps = np.diff(path, axis=0)
    assert (np.abs(steps).max(axis=1) == 1).all()  # 8-adjacent moves
    assert m[path[:, 0], path[:, 1]].all()
    diag = (steps != 0).all(axis=1)
    a, b = path[:-1][diag], path[1:][diag]
    assert m[a[:, 0], b[:, 1]].all() and m[b[:, 0], a[:, 1]].all()  # no corner cutting
    assert pl.path_length(path) == pytest.approx(d[goal])
    sp = pl.shortest_path(m, (0, 0), goal)
    assert pl.path_length(sp) == pytest.approx(d[goal])


def test_unreachable_goal():
    m = np.ones((5, 5), bool)
    m[:, 2] = False
    assert pl.shortest_path(m, (0, 0), (0, 4)) is None
    d, _ = pl.geodesic_distance(m, [(0, 0)])
    with pytest.raises(ValueError, match="not reachable"):
        pl.extract_path(m, d, (0, 4))


def test_erosion():
    trav = np.ones((9, 9), bool)
    trav[4, 4] = False
    # radius 1 is the Euclidean disk: the cell and its 4 neighbours
    er = pl.eroded_traversable(trav, 1)
    assert not er[0].any() and not er[4, 3:6].any() and er[3, 3] and er[1, 1]


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_nearest_frontier_matches_mask_search(seed):
    rng = np.random.default_rng(seed)
    trav = rng.random((48, 48)) > 0.15
    explored = np.zeros_like(trav)
    explored[10:38, 8:40] = rng.random((28, 32)) > 0.03  # speckle holes make tiny clusters
    mask = explored & trav
    src = tuple(np.argwhere(mask)[len(np.argwhere(mask)) // 2])
    for min_size in (1, 4, 12):
        goals = fr.valid_frontier_mask(explored, trav, min_size) & mask
        goals[src] = False
        d_ref, hit_ref = pl.geodesic_distance(mask, [src], targets=goals)
        d, hit = pl.nearest_frontier(mask, [src], explored, trav, min_size)
        if hit_ref is None:
            assert hit is None
        else:
            assert hit is not None and goals[hit] and d[hit] == pytest.approx(d_ref[hit_ref])
