"""Re-create the explored mask E_t at any step of a recorded episode from its stored path.

An episode stores E_t only at its recorded frames (steps 10, 20, ...), but its whole path. Sensing is
deterministic given the pose, so E_t at any step t is the union of what the sensor sees from
``path[0..t]``: this module replays it. That gives training states from steps the recorded frames do
not cover (navigation asks for predictions from step 0) without moving the recorded frames.
Exact (byte-identical to the simulator's E_t) for a 360-degree sensor without ray drop, the default;
with a narrower field of view the replay faces the direction of each move (and along +col before the
first move, where the simulator drew a random heading); with ``sensor_drop`` > 0 it is refused.
"""

from __future__ import annotations

import math

import numpy as np

from semsight_bench.errors import UserError
from semsight_bench.sim.config import SimConfig
from semsight_bench.sim.sensor import RaySensor, blocking_u8


class ExploredReplay:
    """Replays the sensor along stored paths; one instance per process (it holds the sensor's ray table)."""

    def __init__(self, sim: SimConfig) -> None:
        if sim.sensor_drop > 0:
            raise UserError("early training states: cannot replay a sensor with sensor_drop > 0 (its ray "
                            "drops are random); use a dataset generated with sensor_drop 0")
        self.sim = sim
        self.sensor = RaySensor(sim.range_px, sim.fov_deg, sim.resolution_deg, 0.0)

    def explored_at(self, labels: np.ndarray, path: np.ndarray, step: int) -> np.ndarray:
        """(H,W) bool E_step of the episode on ``labels`` that followed ``path`` ((S+1,2) float32)."""
        if not 0 <= step < path.shape[0]:
            raise ValueError(f"replay: step {step} outside the path's 0..{path.shape[0] - 1}")
        blocking = blocking_u8(labels)
        explored = np.zeros(labels.shape, bool)
        heading = 0.0
        prev = path[0]
        for t in range(step + 1):
            pos = path[t]
            dr, dc = float(pos[0]) - float(prev[0]), float(pos[1]) - float(prev[1])
            if dr != 0.0 or dc != 0.0:
                heading = math.atan2(dr, dc)
            self.sensor.sense_unchecked(blocking, explored, (float(pos[0]), float(pos[1])), heading)
            prev = pos
        return explored
