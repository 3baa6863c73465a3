"""Frontier detection and clustering (Yamauchi): known traversable cells next to unknown space."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


def frontier_mask(explored: np.ndarray, traversable: np.ndarray) -> np.ndarray:
    """Bool (H,W): explored & traversable cells with at least one 4-neighbour unexplored.

    Cells beyond the grid are not unknown (the map edge is not a frontier). Vectorised shifts.
    """
    unknown = ~explored
    near = np.zeros_like(unknown)
    near[1:] |= unknown[:-1]
    near[:-1] |= unknown[1:]
    near[:, 1:] |= unknown[:, :-1]
    near[:, :-1] |= unknown[:, 1:]
    return near & explored & traversable


def is_frontier(explored: np.ndarray, traversable: np.ndarray, cell: tuple[int, int]) -> bool:
    """Whether one cell is a frontier cell (O(1) check used between replans)."""
    r, c = int(cell[0]), int(cell[1])
    h, w = explored.shape
    if not (explored[r, c] and traversable[r, c]):
        return False
    return bool((r > 0 and not explored[r - 1, c]) or (r + 1 < h and not explored[r + 1, c])
                or (c > 0 and not explored[r, c - 1]) or (c + 1 < w and not explored[r, c + 1]))


@dataclass(frozen=True)
class FrontierClusters:
    """8-connected frontier clusters: ``labels`` (H,W int32, 0 = none), per-cluster stats (index 0 unused)."""

    labels: np.ndarray
    sizes: np.ndarray  # (K+1,) int cell count per cluster
    valid: np.ndarray  # (K+1,) bool: size >= min_size (index 0 False)

    def valid_mask(self) -> np.ndarray:
        """Bool (H,W) of the cells of valid clusters."""
        return self.valid[self.labels]


def cluster_frontiers(frontier: np.ndarray, min_size: int = 1) -> FrontierClusters:
    """Cluster a frontier mask into 8-connected components (cv2) and flag those of >= ``min_size`` cells."""
    _, labels, stats, _ = cv2.connectedComponentsWithStats(frontier.astype(np.uint8), connectivity=8,
                                                           ltype=cv2.CV_32S)
    sizes = stats[:, cv2.CC_STAT_AREA].astype(np.int64)
    valid = sizes >= min_size
    valid[0] = False
    return FrontierClusters(labels, sizes, valid)


def valid_frontier_mask(explored: np.ndarray, traversable: np.ndarray, min_size: int) -> np.ndarray:
    """Frontier cells belonging to clusters of at least ``min_size`` cells (the explorer's goal set)."""
    f = frontier_mask(explored, traversable)
    if min_size <= 1 or not f.any():
        return f
    return cluster_frontiers(f, min_size).valid_mask()
