"""Exploration simulator: ray-cast sensor, geodesic planning, frontiers, the `Explorer` and `run_exploration`.

Quick use::

    from semsight_bench.sim import SimConfig, run_exploration
    episode = run_exploration(plan, SimConfig(), seed=0)   # Episode: path, frame_steps, explored, steps_taken
"""

from semsight_bench.sim.config import SimConfig
from semsight_bench.sim.episode import Episode
from semsight_bench.sim.explorer import Explorer, GoalChooser, PlanningContext, run_exploration
from semsight_bench.sim.frontier import (
    FrontierClusters,
    cluster_frontiers,
    frontier_mask,
    is_frontier,
    valid_frontier_mask,
)
from semsight_bench.sim.planning import (
    eroded_traversable,
    extract_path,
    geodesic_distance,
    nearest_frontier,
    path_length,
    shortest_path,
)
from semsight_bench.sim.sensor import RaySensor, SenseResult, blocking_u8
from semsight_bench.sim.state import ExplorationState, cell_of

__all__ = ["Episode", "ExplorationState", "Explorer", "FrontierClusters", "GoalChooser", "PlanningContext",
           "RaySensor", "SenseResult", "SimConfig", "blocking_u8", "cell_of", "cluster_frontiers",
           "eroded_traversable", "extract_path", "frontier_mask", "geodesic_distance", "is_frontier",
           "nearest_frontier", "path_length", "run_exploration", "shortest_path", "valid_frontier_mask"]
