"""Thin adapter from navigation to the simulator's reusable pieces (sensor, geodesic planning, frontiers).

Nothing here simulates on its own: sensing is `semsight_bench.sim.sensor.RaySensor`, distances and
paths are `semsight_bench.sim.planning`, frontier clusters `semsight_bench.sim.frontier`. What this
module adds is what navigation needs around them: per-plan cached masks (true clearance mask,
start cells, per-class target distances), the one-shot "what is seen from the start" view and the
frontier-rank rule's numbered clusters.

Clearance: the robot's body (``robot_radius``) physically cannot enter cells closer than that to a
wall, so every policy plans on ``explored & clear`` where ``clear`` is the true map's traversable
mask eroded by the radius - the same mask on which the oracle's shortest path and l_i are computed,
which makes the oracle a true lower bound.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from semsight_bench import semantics as sem
from semsight_bench.sim import frontier, planning
from semsight_bench.sim.sensor import RaySensor, blocking_u8


@lru_cache(maxsize=16)
def sensor_for(sim) -> RaySensor:
    """One shared sensor (its ray table and buffer) per (frozen, hashable) `SimConfig`."""
    return RaySensor(sim.range_px, sim.fov_deg, sim.resolution_deg, sim.sensor_drop)


@dataclass
class PlanMaps:
    """Masks of one floorplan that every episode on it shares (computed once)."""

    labels: np.ndarray
    traversable: np.ndarray  # bool (H,W)
    clear: np.ndarray  # bool (H,W) traversable with the robot's clearance (true map)
    inside: np.ndarray  # bool (H,W) inside the building (labels != outside)
    _target_dist: dict[int, np.ndarray] = field(default_factory=dict)

    @classmethod
    def build(cls, labels: np.ndarray, sim_config) -> PlanMaps:
        trav = sem.traversable_mask(labels)
        clear = planning.eroded_traversable(trav, int(sim_config.robot_radius))
        if not clear.any():  # tiny hand-made plans: fall back to the plain traversable mask
            clear = trav.copy()
        return cls(labels, trav, clear, labels != sem.OUTSIDE)

    @property
    def start_cells(self) -> np.ndarray:
        """(N,2) candidate start cells: the clearance mask's cells, row-major."""
        return np.argwhere(self.clear)

    def target_mask(self, q: int) -> np.ndarray:
        """Cells of class q the robot can stand on."""
        return (self.labels == q) & self.clear

    def distance_to_class(self, q: int, cell: tuple[int, int]) -> float:
        """l_i: shortest path length (px) from ``cell`` to the nearest class-q cell (inf if unreachable).

        The geodesic distance field to class q on the true clearance mask is computed once per class.
        """
        if q not in self._target_dist:
            self._target_dist[q], _ = planning.geodesic_distance(self.clear, self.target_mask(q))
        return float(self._target_dist[q][cell])


def initial_view(labels: np.ndarray, start: tuple[int, int], sim_config,
                 rng: np.random.Generator | None = None) -> np.ndarray:
    """Explored mask after the sensing at the start (what a policy knows before its first step)."""
    explored = np.zeros(labels.shape, np.bool_)
    if rng is None and sim_config.sensor_drop > 0:
        rng = np.random.default_rng(0)
    sensor_for(sim_config).sense(blocking_u8(labels), explored, (float(start[0]), float(start[1])), rng=rng)
    return explored


def frontier_clusters(explored: np.ndarray, traversable: np.ndarray, min_size: int) -> tuple[np.ndarray, int]:
    """(labels (H,W) int32 with 0 = none and 1..K the valid clusters (sim rule), K)."""
    clusters = frontier.cluster_frontiers(frontier.frontier_mask(explored, traversable), min_size)
    remap = np.zeros(clusters.valid.shape[0], np.int32)
    valid = np.flatnonzero(clusters.valid)
    remap[valid] = np.arange(1, valid.size + 1, dtype=np.int32)
    return remap[clusters.labels], int(valid.size)
