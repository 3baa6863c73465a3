"""Floorplans: the `Floorplan` type, the procedural generator and the RPLAN loader."""

from semsight_bench.floorplans.types import Door, Floorplan, Room

__all__ = ["Door", "Floorplan", "Room"]
