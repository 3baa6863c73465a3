"""Fused CPU pass for the pixel metrics of a batch (numba, ``cache=True``).

One sequential sweep over the pixels computes the argmax of the global logits, the strict and
relaxed confusion matrices and the calibration sums of the target map. On CPU this is several
times faster than the equivalent chain of torch ops (which also suffer from OpenMP contention on
busy machines) and it is deterministic. Semantics are those of ``functional``.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np


@nb.njit(cache=True)
def fused_pixel_pass(
    logits: np.ndarray,  # (B, C, H, W) float
    labels: np.ndarray,  # (B, H, W) int, 0..C-1
    valid: np.ndarray,  # (B, H, W) bool: evaluated pixels (unexplored & mask)
    near: np.ndarray,  # (B, H, W) bool: within tolerance of a ground-truth class boundary
    target_logits: np.ndarray,  # (B, H, W) float
    query: np.ndarray,  # (B,) int
    bins: int,
):
    """Returns (pred uint8 (B,H,W), cm, cm_relaxed int64 (C,C), bin_count int64, bin_prob,
    bin_target float64 (bins,), brier_sum float64)."""
    b_n, c_n, h, w = logits.shape
    pred = np.empty((b_n, h, w), dtype=np.uint8)
    cm = np.zeros((c_n, c_n), dtype=np.int64)
    cm_rel = np.zeros((c_n, c_n), dtype=np.int64)
    count = np.zeros(bins, dtype=np.int64)
    sum_p = np.zeros(bins, dtype=np.float64)
    sum_y = np.zeros(bins, dtype=np.float64)
    brier = 0.0
    for b in range(b_n):
        q = query[b]
        for r in range(h):
            for c in range(w):
                best = logits[b, 0, r, c]
                k = 0
                for ch in range(1, c_n):
                    v = logits[b, ch, r, c]
                    if v > best:
                        best = v
                        k = ch
                pred[b, r, c] = k
                if not valid[b, r, c]:
                    continue
                g = labels[b, r, c]
                cm[g, k] += 1
                if not near[b, r, c]:
                    cm_rel[g, k] += 1
                # sigmoid in float32 (as torch.sigmoid on float32 logits), binned in float64
                x = np.float32(target_logits[b, r, c])
                p = np.float64(np.float32(1.0) / (np.float32(1.0) + np.exp(-x)))
                y = 1.0 if g == q else 0.0
                idx = int(math.floor(p * bins))
                if idx > bins - 1:
                    idx = bins - 1
                if idx < 0:
                    idx = 0
                count[idx] += 1
                sum_p[idx] += p
                sum_y[idx] += y
                brier += (p - y) * (p - y)
    return pred, cm, cm_rel, count, sum_p, sum_y, brier
