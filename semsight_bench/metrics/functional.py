"""Functional (NumPy/OpenCV) forms of the unexplored-region metrics (docs/metrics.md).

These functions are the reference semantics: the torchmetrics class ``ForesightMetrics``
(``semsight_bench.lightning``) accumulates exactly these quantities (the pixel metrics
and the calibration sums in torch, SC through :func:`structural_consistency` on CPU).

Conventions
-----------
* ``labels`` and ``pred`` are channel-code maps (0-9, ``semantics.CLASS_NAMES``).
* ``explored`` is the explored mask E_t; metrics are evaluated on unexplored pixels
  (``explored == 0``), further restricted by an optional boolean ``mask`` (True = evaluate).
* Confusion matrix ``cm[i, j]`` = number of evaluated pixels with ground truth ``i`` predicted ``j``.
* Near-boundary pixels (relaxed metrics): a pixel is ignored when some pixel within Chebyshev
  distance ``tolerance`` (a ``(2*tolerance+1)`` square window, clipped to the image) has a
  different ground-truth class. Computed as ``max_filter(labels) != min_filter(labels)``.
* Rooms (SC): 8-connected components of each room class 0-5 with at least ``min_area`` pixels.
  Rooms A and B are adjacent when the Chebyshev distance between some pixel of A and some pixel
  of B is at most ``adjacency_px``, i.e. A dilated by a ``(2*adjacency_px+1)`` square overlaps B
  (computed on horizontal runs by compiled kernels, ``_sc_kernels``).
* Binary ECE: 15 equal-width bins on [0, 1], bin ``b = min(floor(p * bins), bins - 1)``;
  ``ECE = sum_b (n_b / N) * |mean(y in b) - mean(p in b)| = (1/N) * sum_b |sum(y in b) - sum(p in b)|``
  with p the positive-class probability and y the 0/1 label. Brier = ``mean((p - y)^2)``.
* Regions (protocol v3): ``canvas`` = the evaluated pixels above (the headline region); ``inside`` =
  those whose ground truth is not ``outside`` (:func:`region_masks`). The ground truth only selects
  pixels. :func:`relaxed_dropped` is the share of a region's pixels the relaxation leaves out.
* Ranking scores of P_q (ROC-AUC, AP) come from fixed-bin histograms of the target *logit*
  (:data:`PQ_BINS` equal-width bins on [-PQ_LOGIT_RANGE, PQ_LOGIT_RANGE], clamped; a monotone
  re-binning of P_q that is fine where P_q is near 0 or 1), one per query class and label, so they
  are sums (DDP-reducible). Scores in one bin count as tied; :func:`auc_tie_bound` bounds the
  resulting AUC error.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from semsight_bench.errors import UserError
from semsight_bench.metrics._sc_kernels import room_adjacency
from semsight_bench.semantics import CLASS_NAMES, NUM_CLASSES, OUTSIDE, ROOM_CLASSES

__all__ = ["NUM_EDGE_TYPES", "PQ_BINS", "PQ_LOGIT_RANGE", "auc_tie_bound", "average_precision_from_histogram",
           "mean_iou", "pq_bin_index", "pq_histogram", "pq_ranking_scores", "region_masks", "relaxed_dropped",
           "roc_auc_from_histogram", "boundary_mask", "calibration_bins", "calibration_from_bins",
           "completed_map", "confusion_matrix", "edge_type_counts", "evaluation_mask",
           "expected_calibration_error", "brier_score", "fwiou", "multiset_jaccard", "per_class_scores",
           "pixel_accuracy", "precision_recall_f1", "structural_consistency"]

#: Number of unordered room-class pairs (a, b) with a <= b over the 6 room classes; an edge type
#: (a, b) has index ``a * 6 + b`` in a 36-long count vector (entries with a > b stay 0).
NUM_EDGE_TYPES = len(ROOM_CLASSES) * len(ROOM_CLASSES)

#: Histogram bins of the target logit for ROC-AUC / AP, and the clamped logit range they cover
#: (bin width 2 * 16 / 4096 = 1/128 in logit, i.e. under 0.2% of P_q at P_q = 0.5).
PQ_BINS = 4096
PQ_LOGIT_RANGE = 16.0


def _check_same_shape(name_a: str, a: np.ndarray, name_b: str, b: np.ndarray) -> None:
    if a.shape != b.shape:
        raise ValueError(f"{name_a} shape {a.shape} does not match {name_b} shape {b.shape}")


def evaluation_mask(explored: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Boolean mask of evaluated pixels: unexplored (``explored == 0``) and, if given, ``mask``."""
    explored = np.asarray(explored)
    keep = explored == 0
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        _check_same_shape("mask", mask, "explored", explored)
        keep &= mask
    return keep


def region_masks(
    labels: np.ndarray, explored: np.ndarray, mask: np.ndarray | None = None
) -> dict[str, np.ndarray]:
    """``{"inside": unexplored & labels != outside [& mask], "canvas": unexplored [& mask]}``."""
    canvas = evaluation_mask(explored, mask)
    labels = np.asarray(labels)
    _check_same_shape("labels", labels, "explored", np.asarray(explored))
    return {"inside": canvas & (labels != OUTSIDE), "canvas": canvas}


def confusion_matrix(
    pred: np.ndarray, labels: np.ndarray, valid: np.ndarray, num_classes: int = NUM_CLASSES
) -> np.ndarray:
    """(C, C) int64 counts ``cm[gt, pred]`` over pixels where ``valid`` is True (any matching shapes)."""
    pred = np.asarray(pred)
    labels = np.asarray(labels)
    valid = np.asarray(valid, dtype=bool)
    _check_same_shape("pred", pred, "labels", labels)
    _check_same_shape("valid", valid, "labels", labels)
    g = labels[valid].astype(np.int64)
    p = pred[valid].astype(np.int64)
    if g.size and (g.min() < 0 or g.max() >= num_classes or p.min() < 0 or p.max() >= num_classes):
        raise ValueError(f"class codes must lie in 0-{num_classes - 1}")
    return np.bincount(g * num_classes + p, minlength=num_classes * num_classes).reshape(
        num_classes, num_classes
    )


def pixel_accuracy(cm: np.ndarray) -> float:
    """PA = sum_i n_ii / sum_i t_i; NaN when no pixel was evaluated."""
    cm = np.asarray(cm, dtype=np.float64)
    total = cm.sum()
    return float(np.trace(cm) / total) if total > 0 else float("nan")


def relaxed_dropped(cm: np.ndarray, cm_relaxed: np.ndarray) -> float:
    """Share of the evaluated pixels the boundary relaxation leaves out: 1 - N_relaxed / N; NaN when N = 0.

    Reported beside every relaxed score, so a relaxed PA is never read without how much it ignored.
    """
    total = float(np.asarray(cm, dtype=np.float64).sum())
    kept = float(np.asarray(cm_relaxed, dtype=np.float64).sum())
    if kept > total:
        raise UserError(f"cm_relaxed: counts {kept:.0f} pixels, more than the {total:.0f} of cm")
    return (total - kept) / total if total > 0 else float("nan")


def fwiou(cm: np.ndarray) -> float:
    """FWIoU = sum_i (t_i / sum_k t_k) * n_ii / (t_i + sum_j n_ji - n_ii); NaN when empty.

    Classes absent from the ground truth (t_i = 0) carry weight 0 and contribute nothing.
    """
    cm = np.asarray(cm, dtype=np.float64)
    t = cm.sum(axis=1)
    total = t.sum()
    if total <= 0:
        return float("nan")
    tp = np.diag(cm)
    union = t + cm.sum(axis=0) - tp
    iou = np.divide(tp, union, out=np.zeros_like(tp), where=union > 0)
    return float(np.sum(t * iou) / total)


def mean_iou(cm: np.ndarray, classes: Sequence[int] = ROOM_CLASSES) -> float:
    """Mean IoU n_ii / (t_i + sum_j n_ji - n_ii) over ``classes`` present in the ground truth (t_i > 0).

    NaN when none of them is present among the evaluated pixels.
    """
    cm = np.asarray(cm, dtype=np.float64)
    idx = np.asarray(list(classes), dtype=np.int64)
    t = cm.sum(axis=1)[idx]
    tp = np.diag(cm)[idx]
    union = t + cm.sum(axis=0)[idx] - tp
    present = t > 0
    return float(np.mean(tp[present] / union[present])) if present.any() else float("nan")


def precision_recall_f1(cm: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-class precision, recall and F1 (float64, length C) from a confusion matrix.

    precision_c = n_cc / sum_i n_ic, recall_c = n_cc / t_c, F1_c = 2 n_cc / (2 n_cc + FP_c + FN_c)
    (equal to 2PR/(P+R)). A zero denominator gives 0, except that all three are NaN for a class
    absent from both the ground truth and the prediction (nothing to score).
    """
    cm = np.asarray(cm, dtype=np.float64)
    tp = np.diag(cm)
    pred_count = cm.sum(axis=0)
    gt_count = cm.sum(axis=1)
    precision = np.divide(tp, pred_count, out=np.zeros_like(tp), where=pred_count > 0)
    recall = np.divide(tp, gt_count, out=np.zeros_like(tp), where=gt_count > 0)
    denom = pred_count + gt_count
    f1 = np.divide(2.0 * tp, denom, out=np.zeros_like(tp), where=denom > 0)
    absent = denom == 0
    precision[absent] = recall[absent] = f1[absent] = np.nan
    return precision, recall, f1


def boundary_mask(labels: np.ndarray, tolerance: int = 2) -> np.ndarray:
    """True where a pixel within Chebyshev distance ``tolerance`` has a different ground-truth class.

    ``labels`` is (H, W) or (B, H, W). Pixels outside the image do not count (the window is
    clipped). ``tolerance = 0`` marks nothing.
    """
    labels = np.asarray(labels)
    if tolerance < 0:
        raise ValueError(f"tolerance must be >= 0, got {tolerance}")
    if labels.ndim == 3:
        return np.stack([boundary_mask(m, tolerance) for m in labels]) if len(labels) else labels.astype(bool)
    if labels.ndim != 2:
        raise ValueError(f"labels must be (H,W) or (B,H,W), got shape {labels.shape}")
    if tolerance == 0:
        return np.zeros(labels.shape, dtype=bool)
    lab = np.ascontiguousarray(labels, dtype=np.uint8)
    kernel = np.ones((2 * tolerance + 1, 2 * tolerance + 1), dtype=np.uint8)
    # Default border values make out-of-image pixels neutral for both filters.
    hi = cv2.dilate(lab, kernel)
    lo = cv2.erode(lab, kernel)
    return hi != lo


def completed_map(pred: np.ndarray, labels: np.ndarray, explored: np.ndarray) -> np.ndarray:
    """Observed ground truth where explored, the prediction elsewhere (the map SC is scored on)."""
    _check_same_shape("pred", np.asarray(pred), "labels", np.asarray(labels))
    return np.where(np.asarray(explored, dtype=bool), labels, pred).astype(np.uint8)


def edge_type_counts(label_map: np.ndarray, min_area: int = 16, adjacency_px: int = 4) -> np.ndarray:
    """Typed room-adjacency multiset of a map as a (36,) int64 count vector (index ``a*6+b``, a <= b).

    Rooms are 8-connected components of each room class 0-5 with at least ``min_area`` pixels. Each
    pair of distinct rooms whose pixels come within Chebyshev distance ``adjacency_px`` (one room dilated
    by a ``(2*adjacency_px+1)`` square overlaps the other) is one edge, typed by its unordered class pair.
    """
    if adjacency_px < 0:
        raise ValueError(f"adjacency_px must be >= 0, got {adjacency_px}")
    label_map = np.asarray(label_map)
    if label_map.ndim != 2:
        raise ValueError(f"label map must be (H,W), got shape {label_map.shape}")
    if label_map.size and (label_map.min() < 0 or label_map.max() > 255):
        raise ValueError("label map must hold class codes 0-255")
    if min_area < 1:
        raise ValueError(f"min_area must be >= 1, got {min_area}")
    lab = np.ascontiguousarray(label_map, dtype=np.uint8)
    classes, adj = room_adjacency(lab, len(ROOM_CLASSES), int(min_area), int(adjacency_px))
    a, b = np.nonzero(adj)
    lo = np.minimum(classes[a], classes[b])
    hi = np.maximum(classes[a], classes[b])
    return np.bincount(lo * len(ROOM_CLASSES) + hi, minlength=NUM_EDGE_TYPES).astype(np.int64)


def multiset_jaccard(counts_a: np.ndarray, counts_b: np.ndarray) -> float:
    """|A ∩ B| / |A ∪ B| of two multisets given as count vectors; 1.0 when both are empty."""
    a = np.asarray(counts_a, dtype=np.int64)
    b = np.asarray(counts_b, dtype=np.int64)
    _check_same_shape("counts_a", a, "counts_b", b)
    union = int(np.maximum(a, b).sum())
    return 1.0 if union == 0 else float(np.minimum(a, b).sum() / union)


def structural_consistency(pred: np.ndarray, labels: np.ndarray, explored: np.ndarray | None = None,
                           min_area: int = 16, adjacency_px: int = 4,
                           reference: np.ndarray | None = None) -> float | np.ndarray:
    """SC of one (H, W) map, or the per-sample SC array of a (B, H, W) batch.

    The predicted graph is built on the completed map (observed ground truth where ``explored``,
    ``pred`` elsewhere; ``explored=None`` scores ``pred`` as is), the reference graph on ``labels``
    (of one map: ``reference``, its `edge_type_counts` when already computed, e.g. for several completions).
    """
    pred = np.asarray(pred)
    labels = np.asarray(labels)
    _check_same_shape("pred", pred, "labels", labels)
    if explored is not None:
        _check_same_shape("explored", np.asarray(explored), "labels", labels)
    if pred.ndim == 3:
        maps = [None] * len(pred) if explored is None else explored
        return np.array([structural_consistency(p, g, e, min_area, adjacency_px)
                         for p, g, e in zip(pred, labels, maps, strict=True)], dtype=np.float64)
    if pred.ndim != 2:
        raise ValueError(f"pred must be (H,W) or (B,H,W), got shape {pred.shape}")
    filled = pred if explored is None else completed_map(pred, labels, explored)
    if reference is None:
        reference = edge_type_counts(labels, min_area, adjacency_px)
    return multiset_jaccard(edge_type_counts(filled, min_area, adjacency_px), reference)


def calibration_bins(
    prob: np.ndarray, target: np.ndarray, valid: np.ndarray | None = None, bins: int = 15
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-bin (count int64, sum of p float64, sum of y float64) over valid pixels, equal-width bins."""
    if bins < 1:
        raise ValueError(f"bins must be >= 1, got {bins}")
    prob = np.asarray(prob, dtype=np.float64)
    target = np.asarray(target)
    _check_same_shape("prob", prob, "target", target)
    if valid is not None:
        valid = np.asarray(valid, dtype=bool)
        _check_same_shape("valid", valid, "prob", prob)
        prob = prob[valid]
        target = target[valid]
    p = prob.ravel()
    y = target.ravel().astype(np.float64)
    idx = np.clip(np.floor(p * bins).astype(np.int64), 0, bins - 1)
    return (np.bincount(idx, minlength=bins).astype(np.int64), np.bincount(idx, weights=p, minlength=bins),
            np.bincount(idx, weights=y, minlength=bins))


def calibration_from_bins(count: np.ndarray, sum_prob: np.ndarray, sum_target: np.ndarray) -> float:
    """Binary ECE = (1/N) sum_b |sum_y_b - sum_p_b| from per-bin sums; NaN when N = 0."""
    n = float(np.sum(count))
    return float(np.sum(np.abs(np.asarray(sum_target) - np.asarray(sum_prob))) / n) if n > 0 else float("nan")


def expected_calibration_error(
    prob: np.ndarray, target: np.ndarray, valid: np.ndarray | None = None, bins: int = 15
) -> float:
    """Binary ECE of probabilities ``prob`` against 0/1 ``target`` over ``valid`` pixels."""
    return calibration_from_bins(*calibration_bins(prob, target, valid, bins))


def brier_score(prob: np.ndarray, target: np.ndarray, valid: np.ndarray | None = None) -> float:
    """Brier score mean((p - y)^2) over ``valid`` pixels; NaN when none."""
    prob = np.asarray(prob, dtype=np.float64)
    target = np.asarray(target, dtype=np.float64)
    _check_same_shape("prob", prob, "target", target)
    if valid is not None:
        keep = np.asarray(valid, dtype=bool)
        prob, target = prob[keep], target[keep]
    return float(np.mean((prob - target) ** 2)) if prob.size else float("nan")


def per_class_scores(cm: np.ndarray, classes: Sequence[int] = ROOM_CLASSES) -> dict[str, float]:
    """``precision_<name>``, ``recall_<name>``, ``f1_<name>`` of ``classes`` (room classes by default)."""
    scores = dict(zip(("precision", "recall", "f1"), precision_recall_f1(cm), strict=True))
    return {f"{m}_{CLASS_NAMES[c]}": float(v[c]) for c in classes for m, v in scores.items()}


# ----------------------------------------------------------------------------- ranking (P_q AUC / AP)
def pq_bin_index(logits: np.ndarray, bins: int = PQ_BINS, logit_range: float = PQ_LOGIT_RANGE) -> np.ndarray:
    """Histogram bin of each target logit: ``floor((clip(x, -R, R) + R) * bins / 2R)``, top edge in the last
    bin.

    Computed in float64 from the float32 logit (as the compiled metric pass does); NaN goes to bin 0.
    """
    x = np.asarray(logits, dtype=np.float32).astype(np.float64)
    x = np.nan_to_num(x, nan=-logit_range)
    idx = np.floor((np.clip(x, -logit_range, logit_range) + logit_range) * (bins / (2.0 * logit_range)))
    return np.clip(idx.astype(np.int64), 0, bins - 1)


def pq_histogram(logits: np.ndarray, labels: np.ndarray, query: np.ndarray, valid: np.ndarray,
                 bins: int = PQ_BINS, logit_range: float = PQ_LOGIT_RANGE) -> np.ndarray:
    """(6, 2, bins) int64 counts of the target-logit bin per query class and label (0: labels != q, 1: == q).

    ``logits``, ``labels``, ``valid`` are (B, H, W); ``query`` (B,) holds room classes 0-5.
    """
    logits, labels, valid = np.asarray(logits), np.asarray(labels), np.asarray(valid, dtype=bool)
    _check_same_shape("logits", logits, "labels", labels)
    _check_same_shape("valid", valid, "labels", labels)
    q = np.asarray(query, dtype=np.int64).reshape(-1)
    if labels.ndim != 3 or q.size != labels.shape[0]:
        raise ValueError(f"query must have one entry per sample of (B,H,W) labels, got {q.size} for "
                         f"{labels.shape}")
    if q.size and (q.min() < 0 or q.max() >= len(ROOM_CLASSES)):
        raise ValueError(f"query must hold room classes 0-{len(ROOM_CLASSES) - 1}")
    qmap = np.broadcast_to(q[:, None, None], labels.shape)
    pos = labels.astype(np.int64) == qmap
    code = (qmap[valid] * 2 + pos[valid]) * bins + pq_bin_index(logits[valid], bins, logit_range)
    return np.bincount(code, minlength=len(ROOM_CLASSES) * 2 * bins).reshape(len(ROOM_CLASSES), 2, bins)


def roc_auc_from_histogram(neg: np.ndarray, pos: np.ndarray) -> float:
    """ROC-AUC (Mann-Whitney, ties count 1/2) of scores given as per-bin counts in ascending score order.

    NaN unless both classes have a sample. Exact for the binned scores; see :func:`auc_tie_bound`.
    """
    neg = np.asarray(neg, dtype=np.float64)
    pos = np.asarray(pos, dtype=np.float64)
    n_neg, n_pos = neg.sum(), pos.sum()
    if n_neg <= 0 or n_pos <= 0:
        return float("nan")
    below = np.cumsum(neg) - neg  # negatives in strictly lower bins
    return float(np.sum(pos * (below + 0.5 * neg)) / (n_pos * n_neg))


def average_precision_from_histogram(neg: np.ndarray, pos: np.ndarray) -> float:
    """Average precision sum_k (R_k - R_{k-1}) P_k, thresholds at the bins from the top (a bin's scores tie).

    Equals step-wise AP (as sklearn's ``average_precision_score``) of the binned scores; NaN without
    positives.
    """
    neg = np.asarray(neg, dtype=np.float64)[::-1]
    pos = np.asarray(pos, dtype=np.float64)[::-1]
    n_pos = pos.sum()
    if n_pos <= 0:
        return float("nan")
    tp, fp = np.cumsum(pos), np.cumsum(neg)
    hit = pos > 0
    return float(np.sum(pos[hit] * tp[hit] / (tp[hit] + fp[hit])) / n_pos)


def auc_tie_bound(neg: np.ndarray, pos: np.ndarray) -> float:
    """Bound on |binned AUC - AUC of the unbinned scores|: half the share of (pos, neg) pairs in one bin."""
    neg = np.asarray(neg, dtype=np.float64)
    pos = np.asarray(pos, dtype=np.float64)
    denom = neg.sum() * pos.sum()
    return float(0.5 * np.sum(neg * pos) / denom) if denom > 0 else float("nan")


def pq_ranking_scores(hist: np.ndarray) -> tuple[float, float]:
    """(mean ROC-AUC, mean AP) over the query classes of a (6, 2, bins) histogram with both labels, or NaN."""
    hist = np.asarray(hist)
    aucs, aps = [], []
    for q in range(hist.shape[0]):
        neg, pos = hist[q, 0], hist[q, 1]
        if neg.sum() > 0 and pos.sum() > 0:
            aucs.append(roc_auc_from_histogram(neg, pos))
            aps.append(average_precision_from_histogram(neg, pos))
    if not aucs:
        return float("nan"), float("nan")
    return float(np.mean(aucs)), float(np.mean(aps))
