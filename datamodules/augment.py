"""Training augmentation (paper Section V-A): rotation, horizontal flip, random crop with padding.

One affine map (rotation about the canvas centre, optional horizontal flip, crop offset) is
applied with nearest-neighbour sampling to the packed byte plane of a sample (labels, explored,
robot disk and trajectory bits: `semsight_bench.encoding.pack_state`), and the 14 input
channels, the target mask and the loss masks are derived from the warped plane afterwards.
Because nearest-neighbour warping only copies source pixels, this equals warping the encoded
tensor channel by channel: input, targets and masks stay aligned by construction.

Fill value for pixels that come from outside the canvas (rotated corners, crop padding): the
packed byte of "outside, unexplored, no robot, no trajectory", i.e. labels -> outside (9),
explored -> 0, robot/trajectory -> 0, hence all input channels 0 and target 0. The padded area is unexplored
"outside", which is the truth beyond any RPLAN-style canvas (the building never touches the border), so the
unexplored-pixel loss there teaches the model to predict outside beyond the footprint instead of being an
arbitrary ignore region.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from semsight_bench import semantics as sem
from semsight_bench.errors import UserError

#: Fill of a packed plane outside the canvas: outside, all bits clear.
PACKED_FILL = float(sem.OUTSIDE)


@dataclass(frozen=True)
class AugmentConfig:
    """Augmentation settings; ``rotation_deg`` is the half-range (angles uniform in [-r, r])."""

    rotation_deg: float = 180.0
    hflip_prob: float = 0.5
    crop_size: int = 256
    crop_padding: int = 0

    def validate(self) -> None:
        if not 0.0 <= self.rotation_deg <= 180.0:
            raise UserError(f"rotation_deg: {self.rotation_deg} outside [0, 180]")
        if not 0.0 <= self.hflip_prob <= 1.0:
            raise UserError(f"hflip_prob: {self.hflip_prob} outside [0, 1]")
        if self.crop_size < 8:
            raise UserError(f"crop_size: {self.crop_size} must be >= 8")
        if self.crop_padding < 0:
            raise UserError(f"crop_padding: {self.crop_padding} must be >= 0")


@dataclass(frozen=True)
class AugmentParams:
    """One draw: rotation angle (degrees, counter-clockwise), flip, crop offset (row, col) in the canvas."""

    angle: float
    flip: bool
    offset: tuple[int, int]


def draw_params(rng: np.random.Generator, cfg: AugmentConfig, shape: tuple[int, int]) -> AugmentParams:
    """Random parameters from one draw of 4 uniforms: angle in [-r, r], flip with ``hflip_prob``,
    crop offset uniform over the canvas padded by ``crop_padding`` on each side.

    When the crop is larger than the (padded) canvas the canvas is centred and padded instead
    (MMSegmentation's RandomCrop + Pad behaviour).
    """
    u = rng.random(4)
    angle = float((2.0 * u[0] - 1.0) * cfg.rotation_deg)
    flip = bool(u[1] < cfg.hflip_prob)
    offset = []
    for size, v in zip(shape, u[2:], strict=True):
        lo, hi = -cfg.crop_padding, size + cfg.crop_padding - cfg.crop_size
        offset.append(lo + min(int(v * (hi - lo + 1)), hi - lo) if hi >= lo else (size - cfg.crop_size) // 2)
    return AugmentParams(angle, flip, (offset[0], offset[1]))


def affine_matrix(shape: tuple[int, int], params: AugmentParams) -> np.ndarray:
    """2x3 forward map (x=col, y=row) from canvas pixels to output pixels, for cv2.warpAffine.

    Rotation by ``angle`` (counter-clockwise, as cv2.getRotationMatrix2D) about the canvas centre
    ((W-1)/2, (H-1)/2), then the horizontal flip x -> W-1-x, then the crop shift by -offset.
    Quarter turns use exact 0/1 cosines so they map the grid onto itself.
    """
    h, w = shape
    cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
    quarter = params.angle / 90.0
    if abs(quarter - round(quarter)) < 1e-9:
        cos, sin = ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))[int(round(quarter)) % 4]
    else:
        a = np.deg2rad(params.angle)
        cos, sin = float(np.cos(a)), float(np.sin(a))
    # cv2.getRotationMatrix2D(centre, angle, 1): [[c, s, (1-c)cx - s cy], [-s, c, s cx + (1-c) cy]]
    m = np.array([[cos, sin, (1 - cos) * cx - sin * cy], [-sin, cos, sin * cx + (1 - cos) * cy]])
    if params.flip:
        m[0] = -m[0]
        m[0, 2] += w - 1.0
    m[0, 2] -= params.offset[1]
    m[1, 2] -= params.offset[0]
    return m


def warp_plane(plane: np.ndarray, params: AugmentParams, crop_size: int, fill: float = 0.0,
               dst: np.ndarray | None = None) -> np.ndarray:
    """Warp one (H,W) plane (uint8 or float32) to (crop,crop) with nearest sampling and ``fill`` outside.

    ``dst`` (a contiguous (crop,crop) array of the plane's dtype, e.g. a batch slot) receives the
    result in place.
    """
    shape = plane.shape[:2]
    if params.angle == 0.0 and not params.flip and params.offset == (0, 0) and shape == (crop_size,) * 2:
        if dst is None:
            return plane.copy()
        dst[...] = plane
        return dst
    out = cv2.warpAffine(plane, affine_matrix(shape, params), (crop_size, crop_size), dst=dst,
                         flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=fill)
    if dst is not None and not np.shares_memory(out, dst):
        dst[...] = out
        return dst
    return out
