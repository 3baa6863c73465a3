"""Floorplans: the `Floorplan` type, the procedural generator and the RPLAN loader."""

from semsight_bench.floorplans.procedural import MIN_ROOM_AREA, ProceduralConfig, generate_floorplan
from semsight_bench.floorplans.types import Door, Floorplan, Room

__all__ = ["Door", "Floorplan", "MIN_ROOM_AREA", "ProceduralConfig", "Room", "generate_floorplan"]
