"""Floorplans: the `Floorplan` type, the procedural generator, the RPLAN and R2V loaders, plan statistics."""

from semsight_bench.floorplans.procedural import MIN_ROOM_AREA, PRESETS, ProceduralConfig, generate_floorplan
from semsight_bench.floorplans.r2v import iter_r2v, list_r2v_files, load_r2v, parse_r2v
from semsight_bench.floorplans.rplan import (
    floorplan_to_rplan,
    iter_rplan,
    list_rplan_files,
    load_rplan,
    rplan_paths,
    write_rplan_png,
)
from semsight_bench.floorplans.stats import floorplan_stats, format_stats_table
from semsight_bench.floorplans.types import Door, Floorplan, Room

__all__ = [
    "Door",
    "Floorplan",
    "MIN_ROOM_AREA",
    "PRESETS",
    "ProceduralConfig",
    "Room",
    "floorplan_stats",
    "floorplan_to_rplan",
    "format_stats_table",
    "generate_floorplan",
    "iter_r2v",
    "iter_rplan",
    "list_r2v_files",
    "list_rplan_files",
    "load_r2v",
    "load_rplan",
    "parse_r2v",
    "rplan_paths",
    "write_rplan_png",
]
