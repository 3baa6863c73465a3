"""The robot's knowledge state during exploration: pose, trajectory, explored mask, goal."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class ExplorationState:
    """Mutable state after step ``step``: E_t (``explored``), pose, trajectory H_t, current goal."""

    labels: np.ndarray  # (H,W) uint8 ground-truth channel codes (what a seen cell reveals)
    traversable: np.ndarray  # (H,W) bool ground-truth traversable mask
    explored: np.ndarray  # (H,W) bool E_t
    position: np.ndarray  # (2,) float64 (row, col)
    heading: float = 0.0  # radians, atan2(d_row, d_col) of the last move
    step: int = 0
    trajectory: list[tuple[float, float]] = field(default_factory=list)  # positions after steps 0..t
    goal: tuple[int, int] | None = None
    done: bool = False

    @property
    def cell(self) -> tuple[int, int]:
        """Grid cell (row, col) containing ``position`` (cell centres at integers)."""
        return int(np.floor(self.position[0] + 0.5)), int(np.floor(self.position[1] + 0.5))

    @property
    def path(self) -> np.ndarray:
        """(t+1, 2) float32 trajectory so far."""
        return np.asarray(self.trajectory, dtype=np.float32).reshape(-1, 2)
