"""`SimConfig`: every parameter of one simulated exploration episode (docs/simulator.md)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

from semsight_bench.errors import UserError
from semsight_bench.params import build


@dataclass(frozen=True)
class SimConfig:
    """Parameters of the robot, its sensor, the frontier explorer and the recorded frames.

    Distances are in pixels (grid cells), angles in degrees. ``frame_every`` and ``num_frames``
    select the recorded frames: steps ``frame_every, 2*frame_every, ..., num_frames*frame_every``.
    """

    step_px: float = 4.0
    #: chosen so that frontier exploration needs about the paper's 57.8 steps to see the target
    #: (benchmarks/sweep_sensor.py, docs/simulator.md)
    range_px: float = 36.0
    fov_deg: float = 360.0
    resolution_deg: float = 1.0
    max_steps: int = 200
    frame_every: int = 10
    num_frames: int = 20
    robot_radius: int = 1
    sensor_drop: float = 0.0
    #: frontier clusters (8-connected) smaller than this many cells are ignored (sensor speckle)
    min_frontier_size: int = 8
    #: replan at least every this many steps even if the goal is still a frontier
    replan_every: int = 10

    def validate(self) -> SimConfig:
        """Check every field; raise `UserError` naming the first bad field. Returns self."""
        checks: list[tuple[str, bool, str]] = [
            ("step_px", self.step_px > 0, "must be > 0"),
            ("range_px", 0 < self.range_px <= 4096, "must be in (0, 4096]"),
            ("fov_deg", 0 < self.fov_deg <= 360, "must be in (0, 360]"),
            ("resolution_deg", 0 < self.resolution_deg <= min(self.fov_deg, 90.0),
             "must be in (0, min(fov_deg, 90)]"),
            ("max_steps", 1 <= self.max_steps <= 32767, "must be in [1, 32767]"),
            ("frame_every", self.frame_every >= 1, "must be >= 1"),
            ("num_frames", self.num_frames >= 1, "must be >= 1"),
            ("robot_radius", 0 <= self.robot_radius <= 16, "must be in [0, 16]"),
            ("sensor_drop", 0.0 <= self.sensor_drop < 1.0, "must be in [0, 1)"),
            ("min_frontier_size", self.min_frontier_size >= 1, "must be >= 1"),
            ("replan_every", self.replan_every >= 1, "must be >= 1"),
        ]
        for f in fields(self):
            value = getattr(self, f.name)
            want_int = f.type in ("int", int)
            ok_type = isinstance(value, int) if want_int else isinstance(value, (int, float))
            if isinstance(value, bool) or not ok_type or (not want_int and not math.isfinite(value)):
                raise UserError(f"sim config field {f.name}: expected "
                                f"{'an integer' if want_int else 'a number'}, got {value!r}")
        for name, ok, why in checks:
            if not ok:
                raise UserError(f"sim config field {name}: {why}, got {getattr(self, name)!r}")
        if self.frame_every * self.num_frames > self.max_steps:
            raise UserError(
                "sim config field num_frames: frame_every * num_frames = "
                f"{self.frame_every * self.num_frames} exceeds max_steps = {self.max_steps}"
            )
        return self

    @property
    def frame_steps(self) -> tuple[int, ...]:
        """The step index of each recorded frame."""
        return tuple(self.frame_every * (k + 1) for k in range(self.num_frames))

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict of every field (floats as floats, ints as ints)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SimConfig:
        """Build and validate a config (integers of float fields become floats); an unknown key or a wrong
        type raises `UserError` naming the key."""
        floats = {f.name for f in fields(cls) if f.type in ("float", float)}
        if isinstance(data, dict):
            data = {k: float(v) if k in floats and type(v) is int else v for k, v in data.items()}
        return build(cls, data, "sim config").validate()
