"""Cluster bootstrap over layouts: 95% intervals that respect that a layout's samples are not independent.

The frames of one layout (and the navigation episodes drawn on one layout) share a floorplan, so treating
them as independent draws understates the uncertainty. Here a resample draws the *layouts* with
replacement (as many as there are) and keeps every sample of a drawn layout together:

* pixel metrics: each layout carries its confusion matrix summed over its evaluated frames; a resample
  sums the confusions of the drawn layouts (a layout drawn twice counts twice) and recomputes the metric
  from that sum, exactly as the point value is computed from the sum over all layouts;
* navigation means: each layout carries the sum and count of its episodes' values; a resample's mean is
  the sum over drawn layouts divided by their episode count.

Intervals are percentile intervals (2.5th and 97.5th percentile of the resampled values, NaN draws
ignored) of ``draws`` resamples from ``numpy.random.default_rng(seed)``, with clusters in sorted order,
so the same inputs give the same bounds. Fewer than two clusters give no interval (NaN / None).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from semsight_bench.errors import UserError
from semsight_bench.semantics import CLASS_NAMES, ROOM_CLASSES

__all__ = ["CONFIDENCE", "DRAWS", "SEED", "cluster_mean_interval", "clusters_of", "confusion_intervals",
           "confusion_statistics", "group_rows", "percentile_interval", "resample_counts"]

#: Default number of bootstrap resamples, seed of their generator, and the interval's coverage.
DRAWS = 1000
SEED = 0
CONFIDENCE = 0.95


def _check_draws(draws: int, seed: int) -> None:
    if int(draws) < 0:
        raise UserError(f"bootstrap draws: must be >= 0, got {draws}")
    if int(seed) < 0:
        raise UserError(f"bootstrap seed: must be >= 0, got {seed}")


def resample_counts(n_clusters: int, draws: int = DRAWS, seed: int = SEED) -> np.ndarray:
    """(draws, n_clusters) int64: how often each cluster is drawn in each resample of n_clusters draws."""
    _check_draws(draws, seed)
    n, d = int(n_clusters), int(draws)
    if n < 1 or d < 1:
        return np.zeros((max(d, 0), max(n, 0)), dtype=np.int64)
    idx = np.random.default_rng(int(seed)).integers(0, n, size=(d, n))
    flat = (idx + n * np.arange(d)[:, None]).ravel()
    return np.bincount(flat, minlength=d * n).reshape(d, n).astype(np.int64)


def percentile_interval(samples: np.ndarray, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """(low, high): the central ``confidence`` percentile interval of ``samples``, NaN values ignored."""
    x = np.asarray(samples, dtype=np.float64).ravel()
    x = x[~np.isnan(x)]
    if x.size == 0:
        return float("nan"), float("nan")
    tail = 100.0 * (1.0 - confidence) / 2.0
    low, high = np.percentile(x, [tail, 100.0 - tail])
    return float(low), float(high)


def group_rows(keys: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sorted unique keys, per-key sums of ``rows``): rows (N, ...) summed over equal keys (N,)."""
    keys = np.asarray(keys, dtype=np.int64).ravel()
    rows = np.asarray(rows)
    if rows.shape[:1] != keys.shape:
        raise UserError(f"layout: {keys.size} keys for {rows.shape[0] if rows.ndim else 0} rows")
    uniq, inv = np.unique(keys, return_inverse=True)
    out = np.zeros((uniq.size, *rows.shape[1:]), dtype=rows.dtype)
    np.add.at(out, inv.ravel(), rows)
    return uniq, out


# ------------------------------------------------------------------------------------ pixel metrics
def _diag(cm: np.ndarray) -> np.ndarray:
    return np.diagonal(cm, axis1=-2, axis2=-1)


def _pa(cm: np.ndarray) -> np.ndarray:
    """Pixel accuracy of each (C, C) matrix of a (D, C, C) stack (NaN where empty)."""
    total = cm.sum(axis=(-2, -1))
    return np.divide(_diag(cm).sum(axis=-1), total, out=np.full(total.shape, np.nan), where=total > 0)


def _miou(cm: np.ndarray, classes: Sequence[int] = ROOM_CLASSES) -> np.ndarray:
    """Mean IoU over the ``classes`` present (t_i > 0) of each matrix of a stack (``functional.mean_iou``)."""
    idx = np.asarray(list(classes), dtype=np.int64)
    t = cm.sum(axis=-1)[..., idx]
    tp = _diag(cm)[..., idx]
    union = t + cm.sum(axis=-2)[..., idx] - tp
    present = t > 0
    iou = np.divide(tp, union, out=np.zeros(t.shape), where=present)
    n = present.sum(axis=-1)
    return np.divide((iou * present).sum(axis=-1), n, out=np.full(n.shape, np.nan), where=n > 0)


def _f1(cm: np.ndarray, c: int) -> np.ndarray:
    """F1 of class ``c`` of each matrix of a stack (``functional.precision_recall_f1``: NaN if absent)."""
    tp = cm[..., c, c]
    denom = cm[..., c, :].sum(axis=-1) + cm[..., :, c].sum(axis=-1)
    return np.divide(2.0 * tp, denom, out=np.full(denom.shape, np.nan), where=denom > 0)


def confusion_statistics() -> dict[str, tuple[int, Callable[[np.ndarray], np.ndarray]]]:
    """``keys.CI_METRICS`` name -> (kind, vectorised statistic); kind 0: strict confusion, 1: relaxed."""
    f1 = {f"f1_{CLASS_NAMES[c]}": (0, lambda cm, c=c: _f1(cm, c)) for c in ROOM_CLASSES}
    return {"pa": (0, _pa), "pa_relaxed": (1, _pa), "miou": (0, _miou), **f1}


def confusion_intervals(layout_cms: np.ndarray, metrics: Sequence[str], draws: int = DRAWS, seed: int = SEED,
                        confidence: float = CONFIDENCE) -> dict[str, tuple[float, float]]:
    """{metric: (low, high)} by resampling layouts: ``layout_cms`` is (L, 2, C, C) (kind 0 strict, 1 relaxed).

    Each resample sums the drawn layouts' confusions and recomputes the metric from the sum; NaN bounds
    with fewer than two layouts or no draws.
    """
    _check_draws(draws, seed)
    cms = np.asarray(layout_cms, dtype=np.float64)
    if cms.ndim != 4 or cms.shape[1] != 2 or cms.shape[2] != cms.shape[3]:
        raise UserError(f"layout confusions: expected (L, 2, C, C), got shape {cms.shape}")
    stats = confusion_statistics()
    unknown = [m for m in metrics if m not in stats]
    if unknown:
        raise UserError(f"bootstrap metrics: unknown {unknown}; known {sorted(stats)}")
    nan = (float("nan"), float("nan"))
    if cms.shape[0] < 2 or int(draws) < 1:
        return {m: nan for m in metrics}
    weights = resample_counts(cms.shape[0], draws, seed).astype(np.float64)
    resampled = (weights @ cms.reshape(cms.shape[0], -1)).reshape(int(draws), *cms.shape[1:])
    return {m: percentile_interval(stats[m][1](resampled[:, stats[m][0]]), confidence) for m in metrics}


# ------------------------------------------------------------------------------------ navigation means
def cluster_mean_interval(values: Sequence[float] | np.ndarray, clusters: Sequence[int] | np.ndarray,
                          draws: int = DRAWS, seed: int = SEED,
                          confidence: float = CONFIDENCE) -> tuple[float, float | None, float | None, int]:
    """(mean, low, high, number of clusters) of per-item ``values`` grouped by ``clusters`` (e.g. layouts).

    The mean is over items; a resample draws clusters with replacement and takes the mean over the items
    of the drawn clusters. Bounds are None with fewer than two clusters or no draws.
    """
    _check_draws(draws, seed)
    x = np.asarray(values, dtype=np.float64).ravel()
    keys = np.asarray(clusters, dtype=np.int64).ravel()
    if x.shape != keys.shape:
        raise UserError(f"clusters: {keys.size} cluster ids for {x.size} values")
    if x.size == 0:
        return float("nan"), None, None, 0
    mean = float(x.mean())
    uniq, sums = group_rows(keys, np.stack([x, np.ones_like(x)], axis=1))
    if uniq.size < 2 or int(draws) < 1:
        return mean, None, None, int(uniq.size)
    resampled = resample_counts(uniq.size, draws, seed).astype(np.float64) @ sums
    low, high = percentile_interval(resampled[:, 0] / resampled[:, 1], confidence)
    return mean, low, high, int(uniq.size)


def clusters_of(items: Sequence[int], layout_of: Mapping[int, int] | None) -> np.ndarray:
    """Cluster id of each item: ``layout_of[item]``, or the item itself (its own cluster) without a map."""
    if layout_of is None:
        return np.asarray(list(items), dtype=np.int64)
    missing = [i for i in items if i not in layout_of]
    if missing:
        raise UserError(f"layouts: no layout index for episode(s) {missing[:5]}")
    return np.asarray([layout_of[i] for i in items], dtype=np.int64)
