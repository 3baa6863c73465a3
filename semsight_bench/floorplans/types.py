"""The `Floorplan` type shared by the generator, the RPLAN loader, the simulator and navigation."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import cv2
import numpy as np

from semsight_bench import semantics as sem


@dataclass(frozen=True)
class Room:
    """One room instance: its instance id, channel class, pixel area and bbox (r0, c0, r1, c1),
    end-exclusive."""

    instance: int
    cls: int
    area: int
    bbox: tuple[int, int, int, int]


@dataclass(frozen=True)
class Door:
    """One door: a connected component of doorway (or entrance-door) cells."""

    cls: int  # sem.DOORWAY or sem.ENTRANCE_DOOR
    area: int
    bbox: tuple[int, int, int, int]
    centroid: tuple[float, float]


@dataclass(eq=False)
class Floorplan:
    """A complete floorplan on a grid.

    ``labels`` holds channel codes 0-9 (semantics.CLASS_NAMES), ``instances`` room instance ids
    (0 = not a room). Derived views (traversable mask, rooms, doors) are computed once on demand.
    """

    labels: np.ndarray
    instances: np.ndarray
    source: str
    id: str
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.labels.ndim != 2:
            raise ValueError(f"floorplan {self.id}: labels must be 2-D, got shape {self.labels.shape}")
        if self.instances.shape != self.labels.shape:
            raise ValueError(
                f"floorplan {self.id}: instances shape {self.instances.shape} != labels shape "
                f"{self.labels.shape}"
            )
        if self.labels.dtype != np.uint8:
            raise ValueError(f"floorplan {self.id}: labels must be uint8, got {self.labels.dtype}")
        if self.labels.size and int(self.labels.max()) >= sem.NUM_CLASSES:
            raise ValueError(f"floorplan {self.id}: label code {int(self.labels.max())} outside 0-9")

    @property
    def shape(self) -> tuple[int, int]:
        return self.labels.shape  # type: ignore[return-value]

    @cached_property
    def traversable(self) -> np.ndarray:
        """Boolean (H,W) mask of cells a robot may stand on."""
        return sem.traversable_mask(self.labels)

    @cached_property
    def rooms(self) -> list[Room]:
        """Room instances (ids > 0) with their majority class, area and bounding box."""
        rooms: list[Room] = []
        ids = np.unique(self.instances)
        for inst in ids[ids > 0]:
            rr, cc = np.nonzero(self.instances == inst)
            classes = self.labels[rr, cc]
            cls = int(np.bincount(classes, minlength=sem.NUM_CLASSES).argmax())
            rooms.append(Room(int(inst), cls, int(rr.size), (int(rr.min()), int(cc.min()), int(rr.max()) + 1,
                                                             int(cc.max()) + 1)))
        return rooms

    @cached_property
    def doors(self) -> list[Door]:
        """Interior doors and front door(s) as 8-connected components of their class."""
        doors: list[Door] = []
        for cls in (sem.DOORWAY, sem.ENTRANCE_DOOR):
            mask = (self.labels == cls).astype(np.uint8)
            n, _, stats, cents = cv2.connectedComponentsWithStats(mask, connectivity=8)
            for k in range(1, n):
                x, y, w, h, area = stats[k]
                doors.append(Door(cls, int(area), (int(y), int(x), int(y + h), int(x + w)),
                                  (float(cents[k][1]), float(cents[k][0]))))
        return doors
