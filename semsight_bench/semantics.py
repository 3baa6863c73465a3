"""The 10 semantic channels of semsight-bench, their RPLAN source codes, and a palette.

Every array of "channel codes" in the project (floorplan labels, predictions, targets) uses the
indices defined here, in this order.
"""

from __future__ import annotations

from typing import Final

import numpy as np

CLASS_NAMES: Final[tuple[str, ...]] = ("bedroom", "living_room", "kitchen", "bathroom", "balcony", "storage",
                                      "doorway", "wall", "entrance_door", "outside")
NUM_CLASSES: Final[int] = len(CLASS_NAMES)

BEDROOM, LIVING_ROOM, KITCHEN, BATHROOM, BALCONY, STORAGE, DOORWAY, WALL, ENTRANCE_DOOR, OUTSIDE = \
    range(NUM_CLASSES)

#: Room classes that can be a navigation / prediction query q.
ROOM_CLASSES: Final[tuple[int, ...]] = (BEDROOM, LIVING_ROOM, KITCHEN, BATHROOM, BALCONY, STORAGE)
NUM_ROOM_CLASSES: Final[int] = len(ROOM_CLASSES)
#: Classes a robot may stand on.
TRAVERSABLE_CLASSES: Final[tuple[int, ...]] = (*ROOM_CLASSES, DOORWAY, ENTRANCE_DOOR)
#: Classes that stop sensor rays.
BLOCKING_CLASSES: Final[tuple[int, ...]] = (WALL,)

#: RPLAN category code (0-17) -> channel index.
RPLAN_TO_CHANNEL: Final[np.ndarray] = np.array([
    LIVING_ROOM,  # 0 living
    BEDROOM,  # 1 master
    KITCHEN,  # 2 kitchen
    BATHROOM,  # 3 bathroom
    LIVING_ROOM,  # 4 dining
    BEDROOM,  # 5 child
    BEDROOM,  # 6 study
    BEDROOM,  # 7 second
    BEDROOM,  # 8 guest
    BALCONY,  # 9 balcony
    LIVING_ROOM,  # 10 entrance
    STORAGE,  # 11 storage
    STORAGE,  # 12 wall-in
    OUTSIDE,  # 13 external area
    WALL,  # 14 exterior wall
    ENTRANCE_DOOR,  # 15 front door
    WALL,  # 16 interior wall
    DOORWAY,  # 17 interior door
], dtype=np.uint8)
NUM_RPLAN_CODES: Final[int] = len(RPLAN_TO_CHANNEL)

#: RGB colour per channel, used by every rendering in the project.
PALETTE: Final[np.ndarray] = np.array([
    (230, 159, 0),  # bedroom - orange
    (86, 180, 233),  # living room - sky blue
    (0, 158, 115),  # kitchen - green
    (204, 121, 167),  # bathroom - pink
    (240, 228, 66),  # balcony - yellow
    (150, 110, 60),  # storage - brown
    (200, 200, 200),  # doorway - light grey
    (40, 40, 40),  # wall - near black
    (213, 94, 0),  # entrance door - vermillion
    (255, 255, 255),  # outside - white
], dtype=np.uint8)

_TRAVERSABLE_LUT = np.zeros(256, dtype=bool)
_TRAVERSABLE_LUT[list(TRAVERSABLE_CLASSES)] = True


def traversable_mask(labels: np.ndarray) -> np.ndarray:
    """Boolean mask of cells a robot may occupy (classes 0-6 and 8)."""
    return _TRAVERSABLE_LUT[labels]


def rplan_to_channels(codes: np.ndarray) -> np.ndarray:
    """Map RPLAN category codes (0-17) to channel indices; raises ValueError on other codes."""
    codes = np.asarray(codes)
    if codes.size and (codes.min() < 0 or codes.max() >= NUM_RPLAN_CODES):
        bad = np.unique(codes[(codes < 0) | (codes >= NUM_RPLAN_CODES)])
        raise ValueError(f"RPLAN category codes outside 0-17: {bad[:8].tolist()}")
    return RPLAN_TO_CHANNEL[codes.astype(np.intp)]


def colorize(labels: np.ndarray, unknown: np.ndarray | None = None,
             unknown_rgb=(120, 120, 120)) -> np.ndarray:
    """RGB image (H,W,3 uint8) of a channel-code map; cells where ``unknown`` is True get ``unknown_rgb``."""
    if labels.size and labels.max() >= NUM_CLASSES:
        raise ValueError(f"channel codes must be 0-{NUM_CLASSES - 1}, got {int(labels.max())}")
    rgb = PALETTE[labels]
    if unknown is not None:
        rgb = rgb.copy()
        rgb[unknown] = unknown_rgb
    return rgb


def one_hot(labels: np.ndarray, num_classes: int = NUM_CLASSES) -> np.ndarray:
    """(C,H,W) float32 one-hot encoding of a (H,W) channel-code map."""
    return (labels[None, ...] == np.arange(num_classes, dtype=labels.dtype)[:, None, None]).astype(np.float32)

