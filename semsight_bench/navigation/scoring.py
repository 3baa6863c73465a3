"""The semsight rules' scores from a predicted target map P_q: frontier-rank and mass-per-cost.

Rule (PEANUT-style, stated once here and in the docs):

    s(c)     = max over frontier cells f of cluster c of  mean{ P_q(u) : u in U, |u - f|_inf <= r }
    score(c) = (s(c) + eps) * exp(-d_geo(c) / lambda)

with U the unknown cells farther than ``margin_px`` (Euclidean) from every explored cell
(``margin_px`` = 0: all unknown cells).

``r`` = ``window_px`` (the window is a (2r+1)^2 square), ``d_geo(c)`` the geodesic distance over
known traversable space from the robot to the nearest cell of c, ``lambda`` = ``lambda_px``, and
``eps`` a small floor so that a cluster in front of an all-zero prediction still has a
distance-ordered score (with P_q = 0 everywhere the rule reduces to nearest-frontier). Only
unknown cells count: a prediction is worth something only where nothing has been seen. The
window mean is two box filters (P_q * U and U), so the cost is independent of ``r``. The margin
exists because a convolutional predictor's P_q bleeds a few pixels from the explored area (where
its target head is unsupervised) into the unknown cells right behind every frontier; skipping
them keeps that artefact, common to all clusters, out of the ranking.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy import ndimage

EPS = 1e-3


def counted_unknown(unknown: np.ndarray, margin_px: float = 0.0) -> np.ndarray:
    """Unknown cells farther than ``margin_px`` from every known cell (all unknown cells for 0)."""
    if margin_px <= 0:
        return unknown
    dist = cv2.distanceTransform(unknown.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return dist > float(margin_px)


def window_mean_unknown(prob: np.ndarray, unknown: np.ndarray, window_px: int) -> np.ndarray:
    """(H,W) float32: mean of ``prob`` over the unknown cells of the (2r+1)^2 window at each cell, or 0."""
    u = unknown.astype(np.float32)
    num = window_mass_unknown(prob, u, window_px)
    den = window_mass_unknown(np.ones_like(u), u, window_px)
    out = np.zeros_like(num)
    np.divide(num, den, out=out, where=den > 0.5)
    return out


def cluster_scores(cluster_labels: np.ndarray, num_clusters: int, window_mean: np.ndarray, dist: np.ndarray,
                   lambda_px: float, eps: float = EPS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per cluster 1..num_clusters: (score, s(c), d_geo(c)); unreachable clusters score -inf.

    ``cluster_labels`` is an int (H,W) map with 0 = not a frontier, 1..num_clusters the clusters;
    ``dist`` the geodesic distance from the robot (inf where unreachable).
    """
    if num_clusters == 0:
        empty = np.zeros(0)
        return empty, empty, empty
    index = np.arange(1, num_clusters + 1)
    s = np.asarray(ndimage.maximum(window_mean, cluster_labels, index), dtype=np.float64)
    d = np.asarray(ndimage.minimum(dist, cluster_labels, index), dtype=np.float64)
    with np.errstate(over="ignore", invalid="ignore"):
        score = (s + eps) * np.exp(-d / float(lambda_px))
    score[~np.isfinite(d)] = -np.inf
    return score, s, d


def window_mass_unknown(prob: np.ndarray, unknown: np.ndarray, window_px: int) -> np.ndarray:
    """(H,W) float32: sum of ``prob`` over the unknown cells of the (2r+1)^2 window at each cell."""
    k = (2 * int(window_px) + 1,) * 2
    return cv2.boxFilter(prob.astype(np.float32) * unknown, -1, k, normalize=False,
                         borderType=cv2.BORDER_CONSTANT)


def mass_per_cost(mass: np.ndarray, dist: np.ndarray, candidates: np.ndarray,
                  cost_offset_px: float) -> np.ndarray:
    """(H,W) float64 score ``mass / (dist + cost_offset_px)`` on ``candidates`` with finite ``dist`` and
    mass > 0; -inf elsewhere.

    The expected target mass a goal reveals per unit of (optimistic) path cost: a near small chance
    and a far large one are compared on one scale; the offset keeps cells next to the robot from
    winning on a vanishing denominator.
    """
    ok = candidates & np.isfinite(dist) & (mass > 1e-6)
    out = np.full(dist.shape, -np.inf)
    out[ok] = mass[ok] / (dist[ok] + float(cost_offset_px) + 1e-9)
    return out
