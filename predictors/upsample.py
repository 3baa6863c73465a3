"""Bilinear resizing of logits as two small matrix products.

The networks predict at 1/8 or 1/16 of the canvas and the logits are resized to it. ``F.interpolate``
does that at the same cost as any elementwise pass, but its backward on the CPU scatters every output
gradient into four inputs one pixel at a time: in the quick recipe (10 channels, 16 -> 256 px) it was the
single most expensive op of a training step. Bilinear interpolation is separable and linear, so it equals
``A_h @ x @ A_w.T`` with (out x in) interpolation matrices; forward and backward are then dense matrix
products. The matrices follow PyTorch's ``align_corners=False`` rule, so the values equal
``F.interpolate(x, size, mode="bilinear", align_corners=False)`` up to float rounding
(``tests/test_upsample.py``); ``benchmarks/bench_upsample.py`` measures the two.
"""

from __future__ import annotations

from functools import lru_cache

import torch
from torch import Tensor


def interpolation_matrix(size_out: int, size_in: int, dtype: torch.dtype = torch.float32,
                         device: torch.device | str | None = None) -> Tensor:
    """(size_out, size_in) weights of 1-D linear interpolation, half-pixel centres (align_corners=False).

    Output cell i samples the input at ``(i + 0.5) * size_in / size_out - 0.5``, clamped at 0 as PyTorch
    does; its two neighbours get weights 1 - f and f (the upper one is clamped at the last cell).
    """
    if size_out < 1 or size_in < 1:
        raise ValueError(f"interpolation sizes must be >= 1, got {size_out} from {size_in}")
    src = ((torch.arange(size_out, dtype=torch.float64) + 0.5) * (size_in / size_out) - 0.5).clamp_min(0.0)
    lo = src.floor().long().clamp_max(size_in - 1)
    hi = (lo + 1).clamp_max(size_in - 1)
    frac = src - lo.to(torch.float64)
    rows = torch.arange(size_out)
    a = torch.zeros(size_out, size_in, dtype=torch.float64)
    a.index_put_((rows, lo), 1.0 - frac, accumulate=True)
    a.index_put_((rows, hi), frac, accumulate=True)
    return a.to(dtype=dtype, device=device)


@lru_cache(maxsize=64)
def _cached_matrix(size_out: int, size_in: int, dtype: torch.dtype, device: torch.device) -> Tensor:
    """`interpolation_matrix` built once per (sizes, dtype, device): a forward pass reuses it instead of
    rebuilding it on the host and copying it to the device each time. Callers must not modify it. Built
    outside inference mode: a matrix first made during validation must still serve training's backward."""
    with torch.inference_mode(False):
        return interpolation_matrix(size_out, size_in, dtype, device)


def resize_bilinear(x: Tensor, size: tuple[int, int]) -> Tensor:
    """(B,C,h,w) -> (B,C,H,W), contiguous (``x`` itself when it already has that size); the same values as
    ``F.interpolate(..., mode="bilinear", align_corners=False)`` without antialiasing, differentiable
    through two matrix products.

    Under autocast the products run in its lower precision, as the convolutions around them do.
    """
    h_out, w_out = int(size[0]), int(size[1])
    h_in, w_in = x.shape[-2:]
    if (h_in, w_in) == (h_out, w_out):
        return x
    dtype = x.dtype if x.dtype in (torch.float16, torch.bfloat16, torch.float64) else torch.float32
    a_w = _cached_matrix(w_out, w_in, dtype, x.device)
    a_h = _cached_matrix(h_out, h_in, dtype, x.device)
    rows = torch.matmul(x.contiguous(), a_w.t())  # (B,C,h,W): the small side first
    return torch.matmul(a_h, rows)  # (B,C,H,W)
