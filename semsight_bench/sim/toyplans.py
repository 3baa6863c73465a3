"""Small hand-made floorplans (rectangles with walls and doors) for tests, benchmarks and demos.

They need nothing but the `Floorplan` type, so the simulator can be checked independently of the
procedural generator.
"""

from __future__ import annotations

import numpy as np

from semsight_bench import semantics as sem
from semsight_bench.floorplans.types import Floorplan


def _plan(labels: np.ndarray, rooms: list[tuple[int, int, int, int]], name: str) -> Floorplan:
    inst = np.zeros(labels.shape, np.int32)
    for k, (r0, c0, r1, c1) in enumerate(rooms, start=1):
        box = inst[r0:r1, c0:c1]
        box[np.isin(labels[r0:r1, c0:c1], sem.ROOM_CLASSES)] = k
    return Floorplan(labels=labels, instances=inst, source="toy", id=name)


def two_rooms(size: int = 64, door: int = 8) -> Floorplan:
    """Two rooms side by side split by a 2 px wall with one door of ``door`` px in the middle."""
    lab = np.full((size, size), sem.WALL, np.uint8)
    mid = size // 2
    lab[2:size - 2, 2:mid - 1] = sem.LIVING_ROOM
    lab[2:size - 2, mid + 1:size - 2] = sem.BEDROOM
    d0 = mid - door // 2
    lab[d0:d0 + door, mid - 1:mid + 1] = sem.DOORWAY
    return _plan(lab, [(0, 0, size, mid - 1), (0, mid + 1, size, size)], f"toy-two-rooms-{size}")


def apartment(size: int = 256) -> Floorplan:
    """An RPLAN-like apartment: outside, 3 px exterior wall, 2 px interior walls, 14 px doors, 6 rooms."""
    s = size / 256.0
    lab = np.full((size, size), sem.OUTSIDE, np.uint8)

    def box(r0, c0, r1, c1, value):
        lab[int(r0 * s):int(r1 * s), int(c0 * s):int(c1 * s)] = value

    box(40, 30, 206, 226, sem.WALL)  # footprint incl. exterior wall
    box(43, 33, 203, 223, sem.LIVING_ROOM)
    # interior walls: a horizontal band of rooms on top, one on the bottom, corridor-ish living room
    box(100, 33, 102, 223, sem.WALL)
    box(43, 95, 100, 97, sem.WALL)
    box(43, 160, 100, 162, sem.WALL)
    box(150, 33, 152, 130, sem.WALL)
    box(150, 128, 203, 130, sem.WALL)
    box(43, 33, 100, 95, sem.BEDROOM)
    box(43, 97, 100, 160, sem.KITCHEN)
    box(43, 162, 100, 223, sem.BEDROOM)
    box(152, 33, 203, 80, sem.BATHROOM)
    box(150, 80, 152, 82, sem.WALL)
    box(152, 80, 203, 82, sem.WALL)
    box(152, 82, 203, 128, sem.BEDROOM)
    # doors (14 px) through interior walls, front door through the exterior wall
    box(100, 55, 102, 69, sem.DOORWAY)
    box(100, 120, 102, 134, sem.DOORWAY)
    box(100, 185, 102, 199, sem.DOORWAY)
    box(150, 50, 152, 64, sem.DOORWAY)
    box(150, 98, 152, 112, sem.DOORWAY)
    box(203, 170, 206, 184, sem.ENTRANCE_DOOR)
    rooms = [(102, 33, 203, 223), (43, 33, 100, 95), (43, 97, 100, 160), (43, 162, 100, 223),
             (152, 33, 203, 80), (152, 82, 203, 128)]  # later boxes overwrite the living room's
    rooms = [(int(a * s), int(b * s), int(c * s), int(d * s)) for a, b, c, d in rooms]
    return _plan(lab, rooms, f"toy-apartment-{size}")
