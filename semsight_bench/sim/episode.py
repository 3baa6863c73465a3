"""`Episode`: the recorded result of one exploration run (the arrays a dataset shard stores)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Episode:
    """One exploration episode of S = max_steps steps and F recorded frames.

    ``path`` float32 (S+1, 2): (row, col) after steps 0..S (path[0] is the start; the last pose is
    repeated after an early stop). ``frame_steps`` int16 (F,). ``explored`` bool (F, H, W): E_t after
    sensing at step frame_steps[k] (a finished episode repeats its final mask). ``steps_taken``:
    steps actually moved (< S after an early stop).
    """

    path: np.ndarray
    frame_steps: np.ndarray
    explored: np.ndarray
    steps_taken: int
    layout_id: str = ""
    seed: int = 0

    @property
    def num_frames(self) -> int:
        return int(self.frame_steps.shape[0])
