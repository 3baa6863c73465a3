"""Exploration simulator: ray-cast sensor, geodesic planning, frontiers, the `Explorer` and `run_exploration`.

Quick use::

    from semsight_bench.sim import SimConfig, run_exploration
    episode = run_exploration(plan, SimConfig(), seed=0)   # Episode: path, frame_steps, explored, steps_taken

The reusable pieces live in their modules: `sensor` (`RaySensor`, `blocking_u8`), `planning` (geodesic
distances and paths), `frontier`, `explorer` (`Explorer`, `PlanningContext`, `Route`), `replay`.
"""

from semsight_bench.sim.config import SimConfig
from semsight_bench.sim.episode import Episode
from semsight_bench.sim.explorer import Explorer, run_exploration
from semsight_bench.sim.sensor import RaySensor, blocking_u8

__all__ = ["Episode", "Explorer", "RaySensor", "SimConfig", "blocking_u8", "run_exploration"]
