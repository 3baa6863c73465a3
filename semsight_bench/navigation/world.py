"""Thin adapter from navigation to the simulator's reusable pieces (sensor, geodesic planning, frontiers).

Nothing here simulates on its own: sensing is `semsight_bench.sim.sensor.RaySensor`, distances and
paths are `semsight_bench.sim.planning`, frontier clusters `semsight_bench.sim.frontier`. What this
module adds is what navigation needs around them: per-plan cached masks (true clearance mask,
start cells, per-class target distances) and the one-shot "what is seen from the start" view.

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
def sensor_for(range_px: float, fov_deg: float, resolution_deg: float, drop: float) -> RaySensor:
    """One shared sensor (its ray table) per configuration."""
    return RaySensor(range_px, fov_deg, resolution_deg, drop)


def make_sensor(sim_config) -> RaySensor:
    return sensor_for(float(sim_config.range_px), float(sim_config.fov_deg), float(sim_config.resolution_deg),
                      float(sim_config.sensor_drop))


@dataclass
class PlanMaps:
    """Masks of one floorplan that every episode on it shares (computed once)."""

    labels: np.ndarray
    blocking: np.ndarray  # uint8 (H,W) ray-stopping cells
    traversable: np.ndarray  # bool (H,W)
    clear: np.ndarray  # bool (H,W) traversable with the robot's clearance (true map)
    robot_radius: int
    inside: np.ndarray  # bool (H,W) inside the building (labels != outside)
    _target_dist: dict[int, np.ndarray] = field(default_factory=dict)

    @classmethod
    def build(cls, labels: np.ndarray, sim_config) -> PlanMaps:
        trav = sem.traversable_mask(labels)
        clear = planning.eroded_traversable(trav, int(sim_config.robot_radius))
        if not clear.any():  # tiny hand-made plans: fall back to the plain traversable mask
            clear = trav.copy()
        return cls(labels, blocking_u8(labels), trav, clear, int(sim_config.robot_radius),
                   labels != sem.OUTSIDE)

    @property
    def start_cells(self) -> np.ndarray:
        """(N,2) candidate start cells: the clearance mask's cells, row-major."""
        return np.argwhere(self.clear)

    def target_mask(self, q: int) -> np.ndarray:
        """Cells of class q the robot can stand on."""
        return (self.labels == q) & self.clear

    def target_distance(self, q: int) -> np.ndarray:
        """(H,W) geodesic distance on the true clearance mask to the nearest cell of class q (cached)."""
        if q not in self._target_dist:
            self._target_dist[q], _ = planning.geodesic_distance(self.clear, self.target_mask(q))
        return self._target_dist[q]

    def distance_to_class(self, q: int, cell: tuple[int, int]) -> float:
        """l_i: shortest path length (px) from ``cell`` to the nearest class-q cell (inf if unreachable)."""
        return float(self.target_distance(q)[cell])


def initial_view(labels: np.ndarray, start: tuple[int, int], sim_config,
                 rng: np.random.Generator | None = None) -> np.ndarray:
    """Explored mask after the sensing at the start (what a policy knows before its first step)."""
    explored = np.zeros(labels.shape, np.bool_)
    if rng is None and sim_config.sensor_drop > 0:
        rng = np.random.default_rng(0)
    make_sensor(sim_config).sense(blocking_u8(labels), explored, (float(start[0]), float(start[1])), rng=rng)
    return explored


def _crop(bbox: tuple[int, int, int, int] | None, shape: tuple[int, int]) -> tuple[slice, slice]:
    """Slices of ``bbox`` (r0, c0, r1, c1) grown by one cell (so frontier tests at its rim see unknown)."""
    if bbox is None:
        return slice(0, shape[0]), slice(0, shape[1])
    r0, c0, r1, c1 = bbox
    return slice(max(0, r0 - 1), min(shape[0], r1 + 1)), slice(max(0, c0 - 1), min(shape[1], c1 + 1))


def frontier_mask(explored: np.ndarray, traversable: np.ndarray, min_size: int,
                  bbox: tuple[int, int, int, int] | None = None) -> np.ndarray:
    """Goal set of the frontier policy: frontier cells of clusters with >= ``min_size`` cells (sim rule).

    ``bbox`` (the explored cells' bounding box) only limits the work: frontier cells are explored.
    """
    rs, cs = _crop(bbox, explored.shape)
    out = np.zeros(explored.shape, np.bool_)
    out[rs, cs] = frontier.valid_frontier_mask(explored[rs, cs], traversable[rs, cs], min_size)
    return out


def frontier_clusters(explored: np.ndarray, traversable: np.ndarray, min_size: int,
                      bbox: tuple[int, int, int, int] | None = None) -> tuple[np.ndarray, int]:
    """(labels (H,W) int32 with 0 = none and 1..K the valid clusters, K); ``bbox`` as in `frontier_mask`."""
    rs, cs = _crop(bbox, explored.shape)
    clusters = frontier.cluster_frontiers(frontier.frontier_mask(explored[rs, cs], traversable[rs, cs]),
                                          min_size)
    remap = np.zeros(clusters.valid.shape[0], np.int32)
    valid = np.flatnonzero(clusters.valid)
    remap[valid] = np.arange(1, valid.size + 1, dtype=np.int32)
    labels = np.zeros(explored.shape, np.int32)
    labels[rs, cs] = remap[clusters.labels]
    return labels, int(valid.size)
