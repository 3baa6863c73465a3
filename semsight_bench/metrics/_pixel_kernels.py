"""Fused CPU pass for the pixel metrics of a batch, both regions at once (numba, ``cache=True``).

One sequential sweep over the rows computes the argmax of the global logits and, for the
``inside`` and ``canvas`` regions, the strict and relaxed confusion matrices, the calibration sums
and the P_q ranking histograms, plus the P_q sum over explored pixels. The confusion matrices are
kept per sample (the caller sums them and groups them by layout for the bootstrap). On CPU this is
several times faster than the equivalent chain of torch ops (which also suffer from OpenMP contention
on busy machines) and it is deterministic. Results are *added* to the output arrays (the metric's states).
Semantics are those of ``functional``; region 0 is ``inside``, region 1 ``canvas``.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np


@nb.njit(cache=True)
def fused_region_pass(
    logits: np.ndarray,  # (B, C, H, W) float
    labels: np.ndarray,  # (B, H, W) int, 0..C-1
    valid: np.ndarray,  # (B, H, W) bool: canvas pixels (unexplored & mask)
    near: np.ndarray,  # (B, H, W) bool: within tolerance of a ground-truth class boundary
    explored: np.ndarray,  # (B, H, W) bool: explored pixels counted by explored_pq_mean (explored & mask)
    target_logits: np.ndarray,  # (B, H, W) float32
    query: np.ndarray,  # (B,) int, room classes
    outside: int,
    pq_range: float,
    pred: np.ndarray,  # out (B, H, W) uint8
    cm: np.ndarray,  # acc (B, 2, C, C) int64: per sample, so the caller can group samples by layout
    cm_rel: np.ndarray,  # acc (B, 2, C, C) int64
    cal_count: np.ndarray,  # acc (2, bins) int64
    cal_p: np.ndarray,  # acc (2, bins) float64
    cal_y: np.ndarray,  # acc (2, bins) float64
    brier: np.ndarray,  # acc (2,) float64
    hist: np.ndarray,  # acc (2, Q, 2, pq_bins) int64
    explored_sum: np.ndarray,  # acc (1,) float64
    explored_count: np.ndarray,  # acc (1,) int64
) -> None:
    b_n, c_n, h, w = logits.shape
    bins = cal_count.shape[1]
    pq_bins = hist.shape[3]
    pq_scale = pq_bins / (2.0 * pq_range)
    best = np.empty(w, logits.dtype)
    channels_last = logits.strides[1] == logits.itemsize
    for b in range(b_n):
        q = query[b]
        for r in range(h):
            # the argmax (the first largest channel wins, as torch.argmax): pixel by pixel where a pixel's
            # channels are adjacent in memory, else channel by channel over the row (sequential reads)
            if channels_last:
                for c in range(w):
                    top, k = logits[b, 0, r, c], 0
                    for ch in range(1, c_n):
                        v = logits[b, ch, r, c]
                        if v > top:
                            top, k = v, ch
                    pred[b, r, c] = k
            else:
                for c in range(w):
                    best[c] = logits[b, 0, r, c]
                    pred[b, r, c] = 0
                for ch in range(1, c_n):
                    for c in range(w):
                        v = logits[b, ch, r, c]
                        if v > best[c]:
                            best[c] = v
                            pred[b, r, c] = ch
            for c in range(w):
                k = pred[b, r, c]
                # sigmoid in float32 (as torch.sigmoid on float32 logits), binned in float64
                x = np.float32(target_logits[b, r, c])
                p = np.float64(np.float32(1.0) / (np.float32(1.0) + np.exp(-x)))
                if explored[b, r, c]:
                    explored_sum[0] += p
                    explored_count[0] += 1
                if not valid[b, r, c]:
                    continue
                g = labels[b, r, c]
                idx = int(math.floor(p * bins))
                idx = min(max(idx, 0), bins - 1)
                xd = np.float64(x)
                if not xd >= -pq_range:  # also NaN
                    xd = -pq_range
                if xd > pq_range:
                    xd = pq_range
                hb = min(int(math.floor((xd + pq_range) * pq_scale)), pq_bins - 1)
                y = 1 if g == q else 0
                first = 0 if g != outside else 1  # outside pixels belong to the canvas region only
                for reg in range(first, 2):
                    cm[b, reg, g, k] += 1
                    if not near[b, r, c]:
                        cm_rel[b, reg, g, k] += 1
                    cal_count[reg, idx] += 1
                    cal_p[reg, idx] += p
                    cal_y[reg, idx] += y
                    brier[reg] += (p - y) * (p - y)
                    hist[reg, q, y, hb] += 1
