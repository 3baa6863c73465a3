"""The frame: where a plan lies on the episode canvas, chosen so the canvas says nothing about the building.

Every source draws its plans at physical scale on a board of its own; the frame trims each plan to its
footprint and places it (docs/generate.md, "The frame"). ``robot`` (the default) puts the episode's start
cell at the canvas centre, the origin a robot's own map has, so a model learns nothing from the canvas
that the robot does not know; the canvas is at least twice the largest footprint extent, so every start
fits. ``centred`` centres the footprint's box, as RPLAN and the SemSight paper do (kept for comparison; a
model can read the building's position from it). Navigation episodes are placed the same way.
``jitter`` (robot frame only, default 0) moves each data episode's placement by a seeded uniform offset
of up to that many px per axis, clipped to the canvas: the same episodes, translated, for the
placement-invariance check (navigation refuses such a dataset).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from semsight_bench import semantics as sem
from semsight_bench.errors import UserError
from semsight_bench.floorplans.types import Floorplan
from semsight_bench.params import build

FRAMES = ("robot", "centred")


@dataclass(frozen=True)
class FrameConfig:
    """The episode canvas: ``kind`` (robot | centred), its side ``canvas`` in px (square) and the robot
    frame's placement ``jitter`` in px (0: the start exactly at the centre)."""

    kind: str = "robot"
    canvas: int = 512
    jitter: int = 0

    def validate(self) -> FrameConfig:
        if self.kind not in FRAMES:
            raise UserError(f"frame.kind: must be one of {', '.join(FRAMES)}, got {self.kind!r}")
        if not isinstance(self.canvas, int) or not 64 <= self.canvas <= 2048 or self.canvas % 8:
            raise UserError(f"frame.canvas: must be a multiple of 8 in [64, 2048], got {self.canvas!r}")
        if isinstance(self.jitter, bool) or not isinstance(self.jitter, int) or \
                not 0 <= self.jitter <= self.canvas // 4:
            raise UserError(f"frame.jitter: must be an integer in [0, canvas / 4 = {self.canvas // 4}], "
                            f"got {self.jitter!r}")
        if self.jitter and self.kind != "robot":
            raise UserError(f"frame.jitter: only the robot frame is jittered, got kind {self.kind!r}")
        return self

    @property
    def max_extent(self) -> int:
        """The largest footprint extent (px) the frame takes: half the canvas in the robot frame (every start
        cell fits), the canvas when centred."""
        return self.canvas // 2 if self.kind == "robot" else self.canvas

    @property
    def centre(self) -> tuple[int, int]:
        return self.canvas // 2, self.canvas // 2

    def to_dict(self) -> dict[str, Any]:
        """The config dict (``jitter`` only when set, so an unjittered dataset's manifest is unchanged)."""
        return {"kind": self.kind, "canvas": self.canvas, **({"jitter": self.jitter} if self.jitter else {})}

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> FrameConfig:
        """Build from a config dict; an unknown key is a UserError naming it."""
        return build(cls, data or {}, "frame").validate()


def footprint_box(labels: np.ndarray) -> tuple[int, int, int, int] | None:
    """(r0, c0, r1, c1), end-exclusive, of every cell that is not outside; None when there is none."""
    inside = labels != sem.OUTSIDE
    rows, cols = np.flatnonzero(inside.any(axis=1)), np.flatnonzero(inside.any(axis=0))
    if rows.size == 0:
        return None
    return int(rows[0]), int(cols[0]), int(rows[-1]) + 1, int(cols[-1]) + 1


def footprint_size(labels: np.ndarray) -> tuple[int, int]:
    """(height, width) of the footprint's bounding box; (0, 0) when no cell is inside."""
    box = footprint_box(labels)
    return (0, 0) if box is None else (box[2] - box[0], box[3] - box[1])


def trim(plan: Floorplan) -> Floorplan:
    """The plan cut to its footprint's bounding box (outside beyond it carries no information)."""
    box = footprint_box(plan.labels)
    if box is None:
        raise UserError("frame: the plan has no cell inside the building")
    r0, c0, r1, c1 = box
    return Floorplan(np.ascontiguousarray(plan.labels[r0:r1, c0:c1]),
                     np.ascontiguousarray(plan.instances[r0:r1, c0:c1]), plan.source, plan.id,
                     dict(plan.meta))


def check_fits(plan: Floorplan, frame: FrameConfig) -> None:
    """UserError when the trimmed ``plan`` does not fit the frame: wider than half the canvas in the robot
    frame (then some start would put the building off the canvas), wider than the canvas when centred."""
    extent = max(plan.shape)
    if extent > frame.max_extent:
        raise UserError(f"{plan.source} plan {plan.id}: footprint extent {extent} px exceeds the frame's "
                        f"max_extent {frame.max_extent} (frame.canvas {frame.canvas}, kind {frame.kind})")


def paste(plan: Floorplan, canvas: int, offset: tuple[int, int]) -> Floorplan:
    """``plan`` on an outside-filled ``canvas`` x ``canvas`` grid with its (0, 0) at ``offset``.

    Cells of the plan that would fall off the canvas must be outside; a building cell off the canvas is a
    ValueError (the caller chose an offset that does not fit).
    """
    h, w = plan.shape
    dr, dc = int(offset[0]), int(offset[1])
    r0, c0 = max(0, -dr), max(0, -dc)
    r1, c1 = min(h, canvas - dr), min(w, canvas - dc)
    labels = np.full((canvas, canvas), sem.OUTSIDE, np.uint8)
    instances = np.zeros((canvas, canvas), plan.instances.dtype)
    if r1 > r0 and c1 > c0:
        labels[r0 + dr : r1 + dr, c0 + dc : c1 + dc] = plan.labels[r0:r1, c0:c1]
        instances[r0 + dr : r1 + dr, c0 + dc : c1 + dc] = plan.instances[r0:r1, c0:c1]
    kept = int((labels != sem.OUTSIDE).sum())
    if kept != int((plan.labels != sem.OUTSIDE).sum()):
        raise ValueError(f"plan {plan.id}: offset {offset} puts building cells off the {canvas} px canvas")
    return Floorplan(labels, instances, plan.source, plan.id, dict(plan.meta))


def robot_offset(start: tuple[int, int], frame: FrameConfig) -> tuple[int, int]:
    """Offset that moves cell ``start`` of a plan to the canvas centre."""
    cr, cc = frame.centre
    return cr - int(start[0]), cc - int(start[1])


def jittered_offset(offset: tuple[int, int], shape: tuple[int, int], frame: FrameConfig,
                    rng: np.random.Generator) -> tuple[int, int]:
    """``offset`` moved by a uniform integer in [-frame.jitter, frame.jitter] per axis (row, then column),
    clipped so that a footprint of ``shape`` placed at it stays on the canvas."""
    out = []
    for start, extent in zip(offset, shape, strict=True):
        moved = start + int(rng.integers(-frame.jitter, frame.jitter + 1))
        out.append(min(max(moved, 0), frame.canvas - int(extent)))
    return out[0], out[1]


def episode_offset(start: tuple[int, int], frame: FrameConfig) -> tuple[int, int]:
    """Translation that re-places a stored layout for a navigation episode starting at ``start``.

    In the robot frame every episode has its own placement (its start at the centre); in the centred frame
    the stored placement is kept (offset 0).
    """
    return robot_offset(start, frame) if frame.kind == "robot" else (0, 0)


def shift(plan: Floorplan, offset: tuple[int, int]) -> Floorplan:
    """``plan`` translated by ``offset`` on its own canvas (building cells must stay on it)."""
    if offset == (0, 0):
        return plan
    if plan.shape[0] != plan.shape[1]:
        raise ValueError(f"plan {plan.id}: shifting needs a square canvas, got {plan.shape}")
    return paste(plan, plan.shape[0], offset)


def on_canvas(plan: Floorplan, frame: FrameConfig) -> Floorplan:
    """``plan`` trimmed and centred on the frame's canvas: a stored layout that navigation episodes
    re-place."""
    trimmed = trim(plan)
    check_fits(trimmed, frame)
    h, w = trimmed.shape
    return paste(trimmed, frame.canvas, ((frame.canvas - h) // 2, (frame.canvas - w) // 2))


def frame_of(config: dict[str, Any] | None, where: str = "manifest.json") -> FrameConfig:
    """The frame a dataset's generation config names: the one rule every reader of a dataset follows
    (streaming, navigation, the callback, the report). A dataset without one was written before frames
    existed; its placement is unknown, so it is refused rather than guessed."""
    if not isinstance(config, dict) or "frame" not in config:
        raise UserError(f"{where}: config.frame is missing (a dataset written before frames existed); "
                        "generate it again with `semsight-bench generate`")
    return FrameConfig.from_dict(config["frame"])
