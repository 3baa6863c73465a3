"""2-D ray-casting range sensor on the label grid (DESIGN.md section 4).

Coordinates: a position is (row, col) in pixels with cell centres at integers, so cell (i, j)
covers [i-0.5, i+0.5) x [j-0.5, j+0.5). A heading is ``atan2(d_row, d_col)`` in radians.
Each ray is traversed exactly cell by cell (Amanatides-Woo grid traversal) from the robot
position; it marks every cell whose entry distance is within ``range_px`` and stops at the first
blocking (wall) cell, which is itself marked seen. A ray through an exact lattice corner marks
both side cells and stops if either blocks, so rays never slip between diagonal wall cells.
Doors, rooms and outside do not block. The kernel is compiled with numba and has one signature.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from numba import njit

from semsight_bench import semantics as sem

_TIE_EPS = 1e-9


@lru_cache(maxsize=32)
def ray_offsets(fov_deg: float, resolution_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Cached (cos, sin) tables of the ray angle offsets from the heading, spacing <= resolution.

    A full circle gets ``ceil(360/res)`` evenly spaced rays; a narrower FOV gets ``ceil(fov/res)+1``
    rays from -fov/2 to +fov/2 inclusive.
    """
    if fov_deg >= 360.0:
        n = int(math.ceil(360.0 / resolution_deg - 1e-9))
        ang = np.arange(n, dtype=np.float64) * (2.0 * math.pi / n)
    else:
        n = int(math.ceil(fov_deg / resolution_deg - 1e-9)) + 1
        ang = np.linspace(-math.radians(fov_deg) / 2.0, math.radians(fov_deg) / 2.0, n)
    cos, sin = np.cos(ang), np.sin(ang)
    cos.flags.writeable = False
    sin.flags.writeable = False
    return cos, sin


@njit(cache=True, nogil=True)
def _cast(blocking, explored, r, c, cos_o, sin_o, cos_h, sin_h, max_range, ray_on, out):  # pragma: no cover - compiled
    """Cast all rays; mark cells in ``explored`` (uint8 view), write new flat indices to ``out``.

    Returns (number of new cells, rmin, rmax, cmin, cmax) of the new cells (bbox empty if none).
    """
    h, w = blocking.shape
    oy = r + 0.5
    ox = c + 0.5
    cy = int(math.floor(oy))
    cx = int(math.floor(ox))
    n = 0
    rmin, rmax, cmin, cmax = h, -1, w, -1
    if cy < 0 or cy >= h or cx < 0 or cx >= w:
        return n, rmin, rmax, cmin, cmax
    if explored[cy, cx] == 0:
        explored[cy, cx] = 1
        out[n] = cy * w + cx
        n += 1
        rmin, rmax, cmin, cmax = cy, cy, cx, cx
    if blocking[cy, cx] != 0:
        return n, rmin, rmax, cmin, cmax
    for k in range(cos_o.shape[0]):
        if ray_on[k] == 0:
            continue
        dx = cos_o[k] * cos_h - sin_o[k] * sin_h  # cos(heading + offset): along columns
        dy = sin_o[k] * cos_h + cos_o[k] * sin_h  # sin(heading + offset): along rows
        ix = cx
        iy = cy
        if dx > 1e-12:
            sx = 1
            tdx = 1.0 / dx
            tmx = (cx + 1.0 - ox) * tdx
        elif dx < -1e-12:
            sx = -1
            tdx = -1.0 / dx
            tmx = (ox - cx) * tdx
        else:
            sx = 0
            tdx = math.inf
            tmx = math.inf
        if dy > 1e-12:
            sy = 1
            tdy = 1.0 / dy
            tmy = (cy + 1.0 - oy) * tdy
        elif dy < -1e-12:
            sy = -1
            tdy = -1.0 / dy
            tmy = (oy - cy) * tdy
        else:
            sy = 0
            tdy = math.inf
            tmy = math.inf
        while True:
            if tmx < tmy - _TIE_EPS:
                t = tmx
                ix += sx
                tmx += tdx
                if t > max_range or ix < 0 or ix >= w:
                    break
            elif tmy < tmx - _TIE_EPS:
                t = tmy
                iy += sy
                tmy += tdy
                if t > max_range or iy < 0 or iy >= h:
                    break
            else:  # through a lattice corner: both side cells are touched
                t = tmx
                if t > max_range:
                    break
                blocked = False
                for sr, sc in ((iy, ix + sx), (iy + sy, ix)):
                    if 0 <= sr < h and 0 <= sc < w:
                        if explored[sr, sc] == 0:
                            explored[sr, sc] = 1
                            out[n] = sr * w + sc
                            n += 1
                            rmin = min(rmin, sr)
                            rmax = max(rmax, sr)
                            cmin = min(cmin, sc)
                            cmax = max(cmax, sc)
                        if blocking[sr, sc] != 0:
                            blocked = True
                ix += sx
                iy += sy
                tmx += tdx
                tmy += tdy
                if blocked or ix < 0 or ix >= w or iy < 0 or iy >= h:
                    break
            if explored[iy, ix] == 0:
                explored[iy, ix] = 1
                out[n] = iy * w + ix
                n += 1
                rmin = min(rmin, iy)
                rmax = max(rmax, iy)
                cmin = min(cmin, ix)
                cmax = max(cmax, ix)
            if blocking[iy, ix] != 0:
                break
    return n, rmin, rmax, cmin, cmax


class SenseResult(NamedTuple):
    """Newly seen cells of one sensor update: flat indices (row * W + col) and their bounding box."""

    new_cells: np.ndarray  # (N,) int32 flat indices, in the order rays reached them
    bbox: tuple[int, int, int, int] | None  # (r0, c0, r1, c1) end-exclusive, None when nothing new

    @property
    def count(self) -> int:
        return int(self.new_cells.shape[0])

    def rows_cols(self, width: int) -> np.ndarray:
        """(N,2) int32 (row, col) of the new cells."""
        return np.stack(np.divmod(self.new_cells, width), axis=1).astype(np.int32)


class RaySensor:
    """A range sensor with a fixed ray table: ``sense`` updates an explored mask in place.

    ``drop`` is the probability that a ray returns nothing on one update (noise, off by default);
    dropped rays are drawn from the ``rng`` passed to ``sense``.
    """

    def __init__(self, range_px: float, fov_deg: float = 360.0, resolution_deg: float = 1.0, drop: float = 0.0):
        if not range_px > 0:
            raise ValueError(f"sensor range_px must be > 0, got {range_px}")
        if not 0 < fov_deg <= 360:
            raise ValueError(f"sensor fov_deg must be in (0, 360], got {fov_deg}")
        if not 0 < resolution_deg <= fov_deg:
            raise ValueError(f"sensor resolution_deg must be in (0, fov_deg], got {resolution_deg}")
        if not 0 <= drop < 1:
            raise ValueError(f"sensor drop must be in [0, 1), got {drop}")
        self.range_px = float(range_px)
        self.fov_deg = float(fov_deg)
        self.resolution_deg = float(resolution_deg)
        self.drop = float(drop)
        self.cos_o, self.sin_o = ray_offsets(self.fov_deg, self.resolution_deg)
        self._all_on = np.ones(self.num_rays, np.uint8)
        self._buf = np.empty(0, np.int32)

    @property
    def num_rays(self) -> int:
        return int(self.cos_o.shape[0])

    def sense(
        self,
        blocking: np.ndarray,
        explored: np.ndarray,
        position: tuple[float, float] | np.ndarray,
        heading: float = 0.0,
        rng: np.random.Generator | None = None,
    ) -> SenseResult:
        """Cast from ``position`` facing ``heading``; mark seen cells True in ``explored`` (bool, in place).

        ``blocking`` is a C-contiguous uint8 (H,W) mask of ray-stopping cells (see `blocking_u8`).
        """
        if blocking.dtype != np.uint8 or not blocking.flags.c_contiguous:
            raise ValueError("sensor: blocking must be a C-contiguous uint8 array (use blocking_u8)")
        if explored.dtype != np.bool_ or explored.shape != blocking.shape or not explored.flags.c_contiguous:
            raise ValueError("sensor: explored must be a C-contiguous bool array shaped like blocking")
        if self._buf.shape[0] < explored.size:
            self._buf = np.empty(explored.size, np.int32)
        ray_on = self._all_on
        if self.drop > 0:
            if rng is None:
                raise ValueError("sensor: drop > 0 needs an rng")
            ray_on = (rng.random(self.num_rays) >= self.drop).astype(np.uint8)
        full = self.fov_deg >= 360.0
        cos_h, sin_h = (1.0, 0.0) if full else (math.cos(heading), math.sin(heading))
        n, r0, r1, c0, c1 = _cast(blocking, explored.view(np.uint8), float(position[0]), float(position[1]),
                                  self.cos_o, self.sin_o, cos_h, sin_h, self.range_px, ray_on, self._buf)
        return SenseResult(self._buf[:n].copy(), (r0, c0, r1 + 1, c1 + 1) if n else None)


def blocking_u8(labels: np.ndarray) -> np.ndarray:
    """C-contiguous uint8 mask of the ray-blocking cells (walls) of a label map."""
    return np.ascontiguousarray(sem.blocking_mask(labels), dtype=np.uint8)
