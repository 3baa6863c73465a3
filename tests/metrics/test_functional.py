"""Functional metrics against independent straightforward NumPy/SciPy computations and hand cases."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from scipy import ndimage

from semsight_bench.metrics import functional as fn
from semsight_bench.semantics import (
    BATHROOM,
    BEDROOM,
    CLASS_NAMES,
    KITCHEN,
    LIVING_ROOM,
    NUM_CLASSES,
    OUTSIDE,
    ROOM_CLASSES,
    WALL,
)
from tests.helpers import exact_ap, exact_auc

# ----------------------------------------------------------------------------- references


def ref_confusion(pred, labels, valid, c=NUM_CLASSES):
    cm = np.zeros((c, c), dtype=np.int64)
    for i in range(c):
        for j in range(c):
            cm[i, j] = np.sum((labels == i) & (pred == j) & valid)
    return cm


def ref_pa_fwiou(pred, labels, valid):
    g, p = labels[valid], pred[valid]
    pa = np.mean(g == p)
    fw = 0.0
    for i in range(NUM_CLASSES):
        t_i = np.sum(g == i)
        if t_i == 0:
            continue
        inter = np.sum((g == i) & (p == i))
        union = np.sum((g == i) | (p == i))
        fw += t_i / g.size * inter / union
    return pa, fw


def ref_boundary(labels, tol):
    """Pixel flagged iff some in-image pixel at Chebyshev distance <= tol has another class."""
    h, w = labels.shape
    sentinel = -1
    padded = np.full((h + 2 * tol, w + 2 * tol), sentinel, dtype=np.int64)
    padded[tol : tol + h, tol : tol + w] = labels
    out = np.zeros((h, w), dtype=bool)
    for dy in range(-tol, tol + 1):
        for dx in range(-tol, tol + 1):
            shifted = padded[tol + dy : tol + dy + h, tol + dx : tol + dx + w]
            out |= (shifted != sentinel) & (shifted != labels)
    return out


def ref_edges(label_map, min_area=16, adjacency_px=4) -> Counter:
    """Typed edge multiset via scipy labelling and per-room binary dilation."""
    rooms = []
    for c in ROOM_CLASSES:
        comp, n = ndimage.label(label_map == c, structure=np.ones((3, 3)))
        for k in range(1, n + 1):
            m = comp == k
            if m.sum() >= min_area:
                rooms.append((c, m))
    square = np.ones((2 * adjacency_px + 1, 2 * adjacency_px + 1), dtype=bool)
    edges: Counter = Counter()
    for i in range(len(rooms)):
        grown = ndimage.binary_dilation(rooms[i][1], structure=square)
        for j in range(i + 1, len(rooms)):
            if np.any(grown & rooms[j][1]):
                edges[tuple(sorted((rooms[i][0], rooms[j][0])))] += 1
    return edges


def ref_sc(pred, labels, explored, **kw):
    filled = np.where(explored, labels, pred)
    a, b = ref_edges(filled, **kw), ref_edges(labels, **kw)
    union = sum((a | b).values())
    return 1.0 if union == 0 else sum((a & b).values()) / union


def ref_ece(p, y, bins=15):
    n = p.size
    total = 0.0
    for b in range(bins):
        lo, hi = b / bins, (b + 1) / bins
        inb = (p >= lo) & ((p < hi) if b < bins - 1 else (p <= hi))
        if inb.any():
            total += inb.sum() / n * abs(y[inb].mean() - p[inb].mean())
    return total


def blocky_map(rng, size=64, block=8, noise=0.03):
    """Room-like random map: random class per block, plus scattered pixel noise (small fragments)."""
    k = size // block
    m = np.kron(rng.integers(0, NUM_CLASSES, (k, k)), np.ones((block, block), dtype=np.int64))
    flip = rng.random(m.shape) < noise
    m[flip] = rng.integers(0, NUM_CLASSES, int(flip.sum()))
    return m.astype(np.uint8)


# ----------------------------------------------------------------------------- pixel metrics


def test_confusion_pa_fwiou_match_reference(rng):
    labels = blocky_map(rng, 64, 8, 0.1)
    pred = np.where(rng.random(labels.shape) < 0.6, labels, rng.integers(0, NUM_CLASSES, labels.shape))
    explored = rng.random(labels.shape) < 0.4
    extra = rng.random(labels.shape) < 0.9
    valid = fn.evaluation_mask(explored, extra)
    np.testing.assert_array_equal(valid, ~explored & extra)
    cm = fn.confusion_matrix(pred, labels, valid)
    np.testing.assert_array_equal(cm, ref_confusion(pred, labels, valid))
    pa, fw = ref_pa_fwiou(pred, labels, valid)
    assert fn.pixel_accuracy(cm) == pytest.approx(pa, abs=1e-12)
    assert fn.fwiou(cm) == pytest.approx(fw, abs=1e-12)
    assert 0.0 < fn.fwiou(cm) < fn.pixel_accuracy(cm) < 1.0


def test_precision_recall_f1_match_reference(rng):
    labels = blocky_map(rng, 64, 8, 0.1)
    pred = np.where(rng.random(labels.shape) < 0.5, labels, rng.integers(0, NUM_CLASSES, labels.shape))
    valid = np.ones(labels.shape, dtype=bool)
    precision, recall, f1 = fn.precision_recall_f1(fn.confusion_matrix(pred, labels, valid))
    for c in range(NUM_CLASSES):
        tp = np.sum((pred == c) & (labels == c))
        p_ref = tp / np.sum(pred == c)
        r_ref = tp / np.sum(labels == c)
        assert precision[c] == pytest.approx(p_ref)
        assert recall[c] == pytest.approx(r_ref)
        assert f1[c] == pytest.approx(2 * p_ref * r_ref / (p_ref + r_ref))
    scores = fn.per_class_scores(fn.confusion_matrix(pred, labels, valid))
    assert set(scores) == {
        f"{k}_{CLASS_NAMES[c]}" for c in ROOM_CLASSES for k in ("precision", "recall", "f1")
    }
    assert scores["f1_kitchen"] == pytest.approx(f1[KITCHEN])


def test_perfect_and_all_wrong(rng):
    labels = blocky_map(rng, 64, 8, 0.0)
    explored = rng.random(labels.shape) < 0.3
    valid = fn.evaluation_mask(explored)
    cm = fn.confusion_matrix(labels, labels, valid)
    assert fn.pixel_accuracy(cm) == 1.0 and fn.fwiou(cm) == 1.0
    _, _, f1 = fn.precision_recall_f1(cm)
    present = np.unique(labels[valid])
    np.testing.assert_array_equal(f1[present], 1.0)
    wrong = (labels + 1) % NUM_CLASSES
    cm = fn.confusion_matrix(wrong, labels, valid)
    assert fn.pixel_accuracy(cm) == 0.0 and fn.fwiou(cm) == 0.0
    precision, recall, f1 = fn.precision_recall_f1(cm)
    np.testing.assert_array_equal(f1[present], 0.0)
    np.testing.assert_array_equal(recall[present], 0.0)


def test_absent_class_scores_nan_and_empty_is_nan():
    labels = np.zeros((8, 8), dtype=np.uint8)
    cm = fn.confusion_matrix(labels, labels, np.ones_like(labels, dtype=bool))
    precision, recall, f1 = fn.precision_recall_f1(cm)
    assert f1[BEDROOM] == 1.0 and np.isnan(f1[KITCHEN]) and np.isnan(precision[KITCHEN])
    empty = fn.confusion_matrix(labels, labels, np.zeros_like(labels, dtype=bool))
    assert np.isnan(fn.pixel_accuracy(empty)) and np.isnan(fn.fwiou(empty))


def test_explored_pixels_really_ignored(rng):
    labels = blocky_map(rng, 64, 8, 0.05)
    pred = rng.integers(0, NUM_CLASSES, labels.shape)
    prob = rng.random(labels.shape)
    explored = rng.random(labels.shape) < 0.5
    pred2 = pred.copy()
    pred2[explored] = rng.integers(0, NUM_CLASSES, int(explored.sum()))
    prob2 = prob.copy()
    prob2[explored] = rng.random(int(explored.sum()))
    assert (pred2 != pred).any()
    valid = fn.evaluation_mask(explored)
    y = labels == BEDROOM

    def scores(p, q):
        cm = fn.confusion_matrix(p, labels, valid)
        return [
            fn.pixel_accuracy(cm),
            fn.fwiou(cm),
            *fn.precision_recall_f1(cm),
            fn.expected_calibration_error(q, y, valid),
            fn.brier_score(q, y, valid),
        ]

    np.testing.assert_equal(scores(pred, prob), scores(pred2, prob2))
    # ... while the same change on unexplored pixels does change them
    pred3 = pred.copy()
    pred3[~explored] = (pred3[~explored] + 1) % NUM_CLASSES
    assert scores(pred3, prob)[0] != scores(pred, prob)[0]


def test_confusion_rejects_bad_input():
    with pytest.raises(ValueError, match="shape"):
        fn.confusion_matrix(np.zeros((4, 4)), np.zeros((4, 5)), np.ones((4, 4), bool))
    with pytest.raises(ValueError, match="class codes"):
        fn.confusion_matrix(np.full((2, 2), 10), np.zeros((2, 2)), np.ones((2, 2), bool))


# ----------------------------------------------------------------------------- relaxed / boundary


@pytest.mark.parametrize("tol", [0, 1, 2, 3])
def test_boundary_mask_matches_reference(rng, tol):
    labels = blocky_map(rng, 48, 6, 0.05)
    np.testing.assert_array_equal(fn.boundary_mask(labels, tol), ref_boundary(labels, tol))


def test_boundary_mask_hand_cases():
    labels = np.zeros((20, 20), dtype=np.uint8)
    labels[:, 10:] = 1
    flagged_cols = np.flatnonzero(fn.boundary_mask(labels, 2).any(axis=0))
    np.testing.assert_array_equal(flagged_cols, [8, 9, 10, 11])
    dot = np.zeros((20, 20), dtype=np.uint8)
    dot[10, 10] = 3
    rows, cols = np.nonzero(fn.boundary_mask(dot, 2))
    assert (rows.min(), rows.max(), cols.min(), cols.max()) == (8, 12, 8, 12)  # Chebyshev square
    assert fn.boundary_mask(dot, 2).sum() == 25
    batch = fn.boundary_mask(np.stack([labels, dot]), 2)
    assert batch.shape == (2, 20, 20) and batch[1].sum() == 25


def test_relaxed_ignores_boundary_pixels():
    labels = np.zeros((32, 32), dtype=np.uint8)
    labels[:, 16:] = LIVING_ROOM
    pred = labels.copy()
    pred[:, 15] = LIVING_ROOM  # errors only on the pixels next to the class boundary
    pred[:, 17] = BEDROOM
    explored = np.zeros_like(labels, dtype=bool)
    valid = fn.evaluation_mask(explored)
    strict = fn.confusion_matrix(pred, labels, valid)
    relaxed = fn.confusion_matrix(pred, labels, valid & ~fn.boundary_mask(labels, 2))
    assert fn.pixel_accuracy(strict) == pytest.approx(1 - 2 / 32)
    assert fn.pixel_accuracy(relaxed) == 1.0 and fn.fwiou(relaxed) == 1.0
    assert relaxed.sum() == 32 * 28


# ----------------------------------------------------------------------------- SC


def _rect(m, r0, r1, c0, c1, cls):
    m[r0:r1, c0:c1] = cls


def _three_rooms(extra_bath: bool) -> np.ndarray:
    """bedroom | living | kitchen separated by 2-px walls, optionally a bathroom below the living room."""
    m = np.full((40, 60), OUTSIDE, dtype=np.uint8)
    m[2:38, 2:58] = WALL
    _rect(m, 4, 20, 4, 18, BEDROOM)
    _rect(m, 4, 20, 20, 38, LIVING_ROOM)
    _rect(m, 4, 20, 40, 56, KITCHEN)
    if extra_bath:
        _rect(m, 22, 36, 22, 36, BATHROOM)
    return m


def test_sc_known_graphs():
    gt = _three_rooms(False)
    pred = _three_rooms(True)
    assert Counter({(0, 1): 1, (1, 2): 1}) == ref_edges(gt)
    counts = fn.edge_type_counts(gt)
    assert (
        counts.sum() == 2
        and counts[BEDROOM * 6 + LIVING_ROOM] == 1
        and counts[LIVING_ROOM * 6 + KITCHEN] == 1
    )
    assert fn.structural_consistency(pred, gt) == pytest.approx(2 / 3)
    assert fn.structural_consistency(gt, gt) == 1.0
    # explored pixels take the observed labels: the extra bathroom vanishes where observed
    explored = np.zeros_like(gt, dtype=bool)
    explored[21:, :] = True
    assert fn.structural_consistency(pred, gt, explored) == 1.0


def test_sc_multiset_and_empty():
    m = np.full((30, 50), WALL, dtype=np.uint8)
    _rect(m, 2, 14, 2, 48, LIVING_ROOM)
    _rect(m, 16, 28, 2, 20, BEDROOM)
    _rect(m, 16, 28, 30, 48, BEDROOM)  # two bedrooms, 10 px apart: 2 x (bedroom, living)
    one = m.copy()
    one[16:28, 30:48] = WALL
    assert fn.edge_type_counts(m)[BEDROOM * 6 + LIVING_ROOM] == 2
    assert fn.structural_consistency(one, m) == pytest.approx(0.5)
    empty = np.full((16, 16), WALL, dtype=np.uint8)
    assert fn.structural_consistency(empty, empty) == 1.0
    assert fn.multiset_jaccard(np.zeros(36), np.zeros(36)) == 1.0


def test_sc_min_area_and_adjacency_distance():
    m = np.full((20, 40), WALL, dtype=np.uint8)
    _rect(m, 2, 18, 2, 10, BEDROOM)
    _rect(m, 2, 18, 14, 22, KITCHEN)  # gap cols 10-13: distance 14 - 9 = 5 -> not adjacent
    assert fn.edge_type_counts(m).sum() == 0
    m[2:18, 13] = KITCHEN  # distance 13 - 9 = 4 -> adjacent
    assert fn.edge_type_counts(m).sum() == 1
    assert fn.edge_type_counts(m, adjacency_px=3).sum() == 0
    small = m.copy()
    small[:, 13:] = WALL
    small[2:5, 13:18] = KITCHEN  # 15 px component: dropped at min_area 16, kept at 15
    assert fn.edge_type_counts(small).sum() == 0
    assert fn.edge_type_counts(small, min_area=15)[BEDROOM * 6 + KITCHEN] == 1


def test_sc_8_connectivity():
    m = np.full((20, 30), WALL, dtype=np.uint8)
    for i in range(16):  # a diagonal line of bedroom pixels is one 8-connected room
        m[2 + i // 2 + (i % 2), 2 + i] = BEDROOM
    comp, n = ndimage.label(m == BEDROOM, structure=np.ones((3, 3)))
    assert n == 1
    _rect(m, 2, 18, 20, 28, KITCHEN)  # 3 px right of the line's last pixel: one edge if the line is one room
    assert fn.edge_type_counts(m, min_area=16)[BEDROOM * 6 + KITCHEN] == 1


@pytest.mark.parametrize("seed", range(6))
def test_sc_matches_reference_on_random_maps(seed):
    rng = np.random.default_rng(seed)
    labels = blocky_map(rng, 64, 8, 0.02)
    pred = blocky_map(rng, 64, 8, 0.05)
    pred = np.where(rng.random(labels.shape) < 0.5, labels, pred)
    explored = np.zeros(labels.shape, dtype=bool)
    explored[: int(rng.integers(0, 64))] = True
    kw = {"min_area": int(rng.integers(4, 24)), "adjacency_px": int(rng.integers(1, 6))}
    for m in (labels, pred):
        ref = ref_edges(m, **kw)
        counts = fn.edge_type_counts(m, **kw)
        got = Counter(
            {(a, b): int(counts[a * 6 + b]) for a in range(6) for b in range(6) if counts[a * 6 + b]}
        )
        assert got == ref
    assert fn.structural_consistency(pred, labels, explored, **kw) == pytest.approx(
        ref_sc(pred, labels, explored, **kw)
    )


def test_sc_batch_and_errors(rng):
    labels = np.stack([blocky_map(rng) for _ in range(3)])
    pred = np.stack([blocky_map(rng) for _ in range(3)])
    batch = fn.structural_consistency(pred, labels)
    assert batch.shape == (3,)
    assert batch[1] == fn.structural_consistency(pred[1], labels[1])
    with pytest.raises(ValueError, match="shape"):
        fn.structural_consistency(pred[0], labels[0][:10])
    with pytest.raises(ValueError, match="adjacency_px"):
        fn.edge_type_counts(labels[0], adjacency_px=-1)
    with pytest.raises(ValueError, match="min_area"):
        fn.edge_type_counts(labels[0], min_area=0)


# ----------------------------------------------------------------------------- calibration


def test_ece_brier_hand_computed():
    p = np.array([0.05, 0.05, 0.95, 0.95])
    y = np.array([0, 1, 1, 1])
    # bin 0: |0.5 - 0.05| * 2/4 = 0.225; bin 14: |1 - 0.95| * 2/4 = 0.025
    assert fn.expected_calibration_error(p, y) == pytest.approx(0.25)
    assert fn.brier_score(p, y) == pytest.approx((0.05**2 + 0.95**2 + 0.05**2 + 0.05**2) / 4)
    assert fn.expected_calibration_error(np.array([1.0, 0.0]), np.array([1, 0])) == 0.0
    count, sum_p, sum_y = fn.calibration_bins(p, y)
    assert count.tolist() == [2] + [0] * 13 + [2] and sum_y[0] == 1 and sum_p[14] == pytest.approx(1.9)


def test_ece_brier_match_reference(rng):
    p = rng.random((64, 64))
    y = rng.random((64, 64)) < p**2
    valid = rng.random((64, 64)) < 0.7
    assert fn.expected_calibration_error(p, y, valid) == pytest.approx(ref_ece(p[valid], y[valid]), abs=1e-12)
    assert fn.brier_score(p, y, valid) == pytest.approx(np.mean((p[valid] - y[valid]) ** 2))
    assert fn.expected_calibration_error(p, y, valid, bins=7) == pytest.approx(
        ref_ece(p[valid], y[valid], 7), abs=1e-12
    )
    assert np.isnan(fn.expected_calibration_error(p, y, np.zeros_like(valid)))
    assert np.isnan(fn.brier_score(p, y, np.zeros_like(valid)))


# ------------------------------------------------------------------------ protocol v2: regions, mIoU, ranking


def test_region_masks():
    labels = np.array([[OUTSIDE, BEDROOM], [WALL, OUTSIDE]])
    explored = np.array([[0, 0], [1, 0]])
    masks = fn.region_masks(labels, explored)
    np.testing.assert_array_equal(masks["canvas"], [[True, True], [False, True]])
    np.testing.assert_array_equal(masks["inside"], [[False, True], [False, False]])
    masks = fn.region_masks(labels, explored, mask=np.array([[1, 0], [1, 1]], bool))
    np.testing.assert_array_equal(masks["inside"], [[False, False], [False, False]])


def test_mean_iou_over_present_room_classes(rng):
    labels, pred = blocky_map(rng), blocky_map(rng)
    valid = rng.random(labels.shape) < 0.7
    cm = fn.confusion_matrix(pred, labels, valid)
    ious = []
    for c in ROOM_CLASSES:
        g, p = labels[valid] == c, pred[valid] == c
        if g.any():
            ious.append(np.sum(g & p) / np.sum(g | p))
    assert fn.mean_iou(cm) == pytest.approx(np.mean(ious), abs=1e-12)
    only_bed = np.zeros((NUM_CLASSES, NUM_CLASSES), np.int64)
    only_bed[BEDROOM, BEDROOM] = 3
    only_bed[OUTSIDE, KITCHEN] = 5  # kitchen predicted but absent from the ground truth: not averaged
    assert fn.mean_iou(only_bed) == 1.0
    assert np.isnan(fn.mean_iou(np.zeros((NUM_CLASSES, NUM_CLASSES))))


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_histogram_auc_ap_match_exact_sorting(seed):
    rng = np.random.default_rng(seed)
    n = 3000
    y = rng.random(n) < 0.2
    logits = rng.normal(0, 2.5, n) + 1.5 * y - 2.0
    logits[rng.random(n) < 0.05] = rng.choice([-30.0, 30.0])  # saturated values land in the end bins
    p = 1.0 / (1.0 + np.exp(-logits.astype(np.float32).astype(np.float64)))
    labels = np.where(y, BEDROOM, LIVING_ROOM).reshape(1, 1, n)
    hist = fn.pq_histogram(logits.reshape(1, 1, n), labels, np.array([BEDROOM]), np.ones((1, 1, n), bool))
    assert hist.shape == (6, 2, fn.PQ_BINS) and hist.sum() == n and hist[1:].sum() == 0
    neg, pos = hist[BEDROOM, 0], hist[BEDROOM, 1]
    auc, ap = fn.roc_auc_from_histogram(neg, pos), fn.average_precision_from_histogram(neg, pos)
    assert auc == pytest.approx(exact_auc(p, y), abs=1e-3)
    assert ap == pytest.approx(exact_ap(p, y), abs=1e-3)
    assert abs(auc - exact_auc(p, y)) <= fn.auc_tie_bound(neg, pos) + 1e-12
    # with one score per bin (bin indices as scores) the histogram forms are exact
    b = fn.pq_bin_index(logits)
    assert auc == pytest.approx(exact_auc(b, y), abs=1e-12)
    assert ap == pytest.approx(exact_ap(b, y), abs=1e-12)


def test_histogram_auc_ap_hand_cases():
    assert fn.roc_auc_from_histogram([0, 2], [1, 0]) == 0.0
    assert fn.roc_auc_from_histogram([2, 0], [0, 1]) == 1.0
    assert fn.roc_auc_from_histogram([1], [1]) == 0.5  # one tied bin
    assert fn.average_precision_from_histogram([2, 0], [0, 1]) == 1.0
    # scores: pos 0.9, neg 0.8, pos 0.1 -> AP = 1/2 * 1 + 1/2 * 2/3
    assert fn.average_precision_from_histogram([0, 1, 0], [1, 0, 1]) == pytest.approx(0.5 + 1 / 3)
    assert (np.isnan(fn.roc_auc_from_histogram([3], [0]))
            and np.isnan(fn.average_precision_from_histogram([3], [0])))


def test_pq_ranking_scores_mean_over_queries_with_both_labels():
    hist = np.zeros((6, 2, 4), np.int64)
    hist[BEDROOM, 0, 0], hist[BEDROOM, 1, 3] = 5, 5  # AUC 1, AP 1
    hist[KITCHEN, 0, 3], hist[KITCHEN, 1, 0] = 2, 2  # AUC 0, AP 1/2
    hist[BATHROOM, 1, 2] = 7  # no negatives: skipped
    auc, ap = fn.pq_ranking_scores(hist)
    assert auc == pytest.approx(0.5) and ap == pytest.approx(0.75)
    assert all(np.isnan(v) for v in fn.pq_ranking_scores(np.zeros((6, 2, 4))))


def test_pq_bin_index_edges():
    r, n = fn.PQ_LOGIT_RANGE, fn.PQ_BINS
    idx = fn.pq_bin_index(np.array([-100.0, -r, 0.0, r - 1e-6, r, 100.0, np.nan]))
    assert idx.tolist() == [0, 0, n // 2, n - 1, n - 1, n - 1, 0]
    with pytest.raises(ValueError, match="query"):
        fn.pq_histogram(np.zeros((1, 2, 2)), np.zeros((1, 2, 2)), np.array([7]), np.ones((1, 2, 2), bool))
