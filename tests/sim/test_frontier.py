"""Frontier cells, clusters and the O(1) frontier test."""

import numpy as np

from semsight_bench.sim import frontier as fr


def test_frontier_mask_hand_case():
    trav = np.ones((6, 6), bool)
    trav[:, 5] = False
    explored = np.zeros((6, 6), bool)
    explored[:, :3] = True
    explored[:, 5] = True
    f = fr.frontier_mask(explored, trav)
    exp = np.zeros_like(f)
    exp[:, 2] = True  # next to the unknown column 3; column 5 is known but not traversable
    assert np.array_equal(f, exp)
    explored[:] = True
    assert not fr.frontier_mask(explored, trav).any()  # the map edge is not unknown


def test_diagonal_unknown_is_not_a_frontier():
    explored = np.ones((3, 3), bool)
    explored[0, 0] = False
    f = fr.frontier_mask(explored, np.ones((3, 3), bool))
    assert f[0, 1] and f[1, 0] and not f[1, 1]


def test_clusters_and_min_size():
    f = np.zeros((10, 10), bool)
    f[1, 1:6] = True  # 5 cells
    f[2, 6] = True  # 8-connected to the run above
    f[8, 8] = True  # a single cell
    cl = fr.cluster_frontiers(f, min_size=3)
    assert cl.valid.sum() == 1 and sorted(cl.sizes[1:].tolist()) == [1, 6]
    assert np.array_equal(cl.valid_mask(), f & ~np.pad(np.ones((1, 1), bool), ((8, 1), (8, 1))))


def test_is_frontier_agrees_with_mask():
    rng = np.random.default_rng(0)
    explored = rng.random((20, 20)) > 0.3
    trav = rng.random((20, 20)) > 0.2
    f = fr.frontier_mask(explored, trav)
    for r in range(20):
        for c in range(20):
            assert fr.is_frontier(explored, trav, (r, c)) == f[r, c]


def test_valid_frontier_mask():
    explored = np.ones((12, 12), bool)
    explored[5, 5] = False  # a hole: 4 frontier cells
    explored[:, 11] = False  # a long edge: 12 frontier cells in column 10
    trav = np.ones((12, 12), bool)
    v = fr.valid_frontier_mask(explored, trav, 6)
    assert v[:, 10].all() and not v[4, 5] and v.sum() == 12
