"""Protocol v3: layout bootstrap intervals, per-layout confusions, the canvas headline, relaxed_dropped."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import semsight_bench.lightning.foresight_metrics as fm
from semsight_bench.errors import UserError
from semsight_bench.lightning.foresight_metrics import ForesightMetrics
from semsight_bench.metrics import bootstrap, functional
from semsight_bench.semantics import BEDROOM, CLASS_NAMES, KITCHEN, NUM_CLASSES, OUTSIDE, ROOM_CLASSES

SIZE = 16


def onehot_logits(pred: torch.Tensor) -> torch.Tensor:
    """(B,10,H,W) logits whose argmax is ``pred``."""
    return torch.nn.functional.one_hot(pred, NUM_CLASSES).permute(0, 3, 1, 2).float() * 10.0


def update(m: ForesightMetrics, pred: torch.Tensor, labels: torch.Tensor,
           explored: torch.Tensor | None = None, layout: torch.Tensor | None = None) -> None:
    explored = torch.zeros_like(labels, dtype=torch.bool) if explored is None else explored
    b = labels.shape[0]
    m.update(onehot_logits(pred), torch.zeros(b, 1, *labels.shape[1:]), labels, explored,
             torch.zeros(b, dtype=torch.long), layout=layout)


# ----------------------------------------------------------------------------- bootstrap, known cases
def test_pa_interval_of_half_perfect_half_wrong_layouts():
    """40 equal-size layouts, 20 predicted perfectly and 20 all wrong: a resample's PA is K/40 with
    K ~ Binomial(40, 1/2), whose 2.5% and 97.5% quantiles are 14 and 26: the CI is about [0.35, 0.65]."""
    cms = np.zeros((40, 2, NUM_CLASSES, NUM_CLASSES))
    cms[:20, :, BEDROOM, BEDROOM] = 100  # right
    cms[20:, :, BEDROOM, KITCHEN] = 100  # wrong
    low, high = bootstrap.confusion_intervals(cms, ["pa"])["pa"]
    assert low == pytest.approx(0.35, abs=0.03) and high == pytest.approx(0.65, abs=0.03)
    assert bootstrap.confusion_intervals(cms, ["pa"]) == bootstrap.confusion_intervals(cms, ["pa"])  # seeded
    assert bootstrap.confusion_intervals(cms, ["pa"], seed=1)["pa"] == pytest.approx((0.35, 0.65), abs=0.03)
    assert not np.array_equal(bootstrap.resample_counts(40, seed=0), bootstrap.resample_counts(40, seed=1))


def test_identical_layouts_give_a_zero_width_interval_and_one_layout_none():
    cm = functional.confusion_matrix(np.array([0, 0, 2, 3]), np.array([0, 2, 2, 3]), np.ones(4, bool))
    cms = np.stack([np.stack([cm, cm])] * 5)
    point = functional.mean_iou(cm)
    for low, high in bootstrap.confusion_intervals(cms, ["miou", "pa", "f1_kitchen"]).values():
        assert low == pytest.approx(high)
    assert bootstrap.confusion_intervals(cms, ["miou"])["miou"] == pytest.approx((point, point))
    assert all(np.isnan(v).all() for v in bootstrap.confusion_intervals(cms[:1], ["miou"]).values())
    assert all(np.isnan(v).all() for v in bootstrap.confusion_intervals(cms, ["miou"], draws=0).values())
    with pytest.raises(UserError, match="bootstrap metrics"):
        bootstrap.confusion_intervals(cms, ["nope"])
    with pytest.raises(UserError, match="layout confusions"):
        bootstrap.confusion_intervals(cms[:, 0], ["pa"])


def test_vectorised_statistics_equal_the_functional_ones():
    rng = np.random.default_rng(3)
    stack = rng.integers(0, 5, size=(50, NUM_CLASSES, NUM_CLASSES)).astype(np.float64)
    stack[:, 4, :] = 0  # a class absent from the ground truth
    stack[:7, 5, :] = stack[:7, :, 5] = 0  # and absent from both in some draws (F1 NaN)
    stack[0] = 0  # an empty matrix
    stats = bootstrap.confusion_statistics()
    for i, cm in enumerate(stack):
        f1 = functional.precision_recall_f1(cm)[2]
        ref = {"pa": functional.pixel_accuracy(cm), "miou": functional.mean_iou(cm),
               **{f"f1_{CLASS_NAMES[c]}": f1[c] for c in ROOM_CLASSES}}
        for name, value in ref.items():
            got = stats[name][1](stack)[i]
            assert got == pytest.approx(value, nan_ok=True), (i, name)


def test_cluster_bootstrap_is_wider_than_treating_frames_as_independent():
    """Frames of one layout are alike: resampling layouts (10 frames together) must give a wider interval
    than pretending the 100 frames are independent, and splitting a layout into frames changes nothing."""
    labels = torch.full((100, SIZE, SIZE), BEDROOM)
    good = torch.arange(100) // 10 % 2 == 0  # layouts 0, 2, 4, ... right, the others wrong
    pred = torch.where(good.view(-1, 1, 1), labels, torch.full_like(labels, KITCHEN))
    by_layout, by_frame, merged = ForesightMetrics(), ForesightMetrics(), ForesightMetrics()
    update(by_layout, pred, labels, layout=torch.arange(100) // 10)
    update(by_frame, pred, labels, layout=torch.arange(100))
    for k in range(10):  # one update per layout, its frames as one batch
        update(merged, pred[k * 10:(k + 1) * 10], labels[:10], layout=torch.full((10,), k))
    lay, fr, mer = by_layout.compute(), by_frame.compute(), merged.compute()
    width = {name: float(o["canvas/pa_ci_high"] - o["canvas/pa_ci_low"])
             for name, o in (("l", lay), ("f", fr))}
    assert width["l"] > 1.8 * width["f"] > 0
    assert float(lay["canvas/pa_ci_low"]) == float(mer["canvas/pa_ci_low"])
    assert float(lay["canvas/pa_ci_high"]) == float(mer["canvas/pa_ci_high"])
    assert float(lay["canvas/pa"]) == pytest.approx(0.5)


def test_cluster_mean_interval_known_case_and_errors():
    """20 layouts x 3 episodes, the value a layout effect (0 or 1): a resample's mean is K/20 with
    K ~ Binomial(20, 1/2), quantiles 6 and 14, so about [0.3, 0.7] (within one step of K, 0.05)."""
    values = np.repeat(np.arange(20) % 2, 3).astype(float)
    layouts = np.repeat(np.arange(20), 3)
    mean, low, high, n = bootstrap.cluster_mean_interval(values, layouts)
    assert (mean, n) == (0.5, 20)
    assert low == pytest.approx(0.3, abs=0.06) and high == pytest.approx(0.7, abs=0.06)
    _, low_e, high_e, n_e = bootstrap.cluster_mean_interval(values, np.arange(60))  # episodes as independent
    assert n_e == 60 and high_e - low_e < high - low
    assert bootstrap.cluster_mean_interval([1.0, 2.0], [0, 0])[1:3] == (None, None)  # one layout
    with pytest.raises(UserError, match="clusters"):
        bootstrap.cluster_mean_interval([1.0], [0, 1])
    with pytest.raises(UserError, match="bootstrap draws"):
        bootstrap.resample_counts(3, draws=-1)
    counts = bootstrap.resample_counts(7, draws=11, seed=2)
    assert counts.shape == (11, 7) and (counts.sum(axis=1) == 7).all()


# ----------------------------------------------------------------------------- per-layout confusions
@pytest.mark.parametrize("compact_every", [256, 2])
def test_per_layout_confusions_sum_to_the_global_ones(monkeypatch, compact_every):
    monkeypatch.setattr(fm, "_COMPACT_EVERY", compact_every)  # 2: rows are merged during the updates
    g = torch.Generator().manual_seed(5)
    m = ForesightMetrics()
    seen: dict[int, list] = {}
    for step in range(4):
        labels = torch.randint(0, NUM_CLASSES, (3, SIZE, SIZE), generator=g)
        pred = torch.where(torch.rand(labels.shape, generator=g) < 0.6, labels,
                           torch.randint(0, NUM_CLASSES, labels.shape, generator=g))
        explored = torch.rand(labels.shape, generator=g) < 0.3
        layout = torch.tensor([step % 3, 7, step])
        update(m, pred, labels, explored, layout)
        for i, lay in enumerate(layout.tolist()):
            seen.setdefault(lay, []).append((pred[i].numpy(), labels[i].numpy(), explored[i].numpy()))
    keys, cms = m.layout_confusions()
    assert keys.tolist() == sorted(seen) and cms.shape == (len(seen), 2, 2, NUM_CLASSES, NUM_CLASSES)
    np.testing.assert_array_equal(cms[:, :, 0].sum(axis=0), m.cm.numpy())
    np.testing.assert_array_equal(cms[:, :, 1].sum(axis=0), m.cm_relaxed.numpy())
    for k, lay in enumerate(keys.tolist()):  # each layout's own confusion, straight from its samples
        p, lab, ex = (np.stack(x) for x in zip(*seen[lay], strict=True))
        canvas = ~ex
        near = functional.boundary_mask(lab, 2)
        for r, valid in enumerate((canvas & (lab != OUTSIDE), canvas)):
            np.testing.assert_array_equal(cms[k, r, 0], functional.confusion_matrix(p, lab, valid))
            np.testing.assert_array_equal(cms[k, r, 1], functional.confusion_matrix(p, lab, valid & ~near))


# ----------------------------------------------------------------------------- canvas headline
def test_room_predicted_on_outside_lowers_canvas_miou_but_not_inside_miou():
    labels = torch.full((1, SIZE, SIZE), OUTSIDE)
    labels[:, 4:12, 2:8] = BEDROOM
    labels[:, 4:12, 8:14] = KITCHEN
    perfect = labels.clone()
    spill = labels.clone()
    spill[:, 0:3, :] = BEDROOM  # a bedroom painted over true outside
    outs = []
    for pred in (perfect, spill):
        m = ForesightMetrics()
        update(m, pred, labels, layout=torch.tensor([0]))
        outs.append({k: float(v) for k, v in m.compute().items()})
    good, bad = outs
    assert good["canvas/miou"] == 1.0 and good["inside/miou"] == 1.0
    assert bad["inside/miou"] == 1.0 and bad["inside/f1_bedroom"] == 1.0  # inside cannot see it
    # canvas: bedroom IoU = 48 / (48 + 48) = 0.5, kitchen 1.0 -> mIoU 0.75; F1 bedroom = 2*48 / (2*48 + 48)
    assert bad["canvas/miou"] == pytest.approx(0.75) and bad["canvas/f1_bedroom"] == pytest.approx(2 / 3)
    assert bad["canvas/f1_kitchen"] == 1.0


# ----------------------------------------------------------------------------- relaxed_dropped
def test_relaxed_dropped_against_a_hand_count():
    """10 x 12 map: rows 0-7 bedroom (cols 0-5) | kitchen (cols 6-11), rows 8-9 outside; tolerance 2.

    Near a boundary: rows 6-9 entirely (their 5x5 window spans rooms and outside: 4 x 12 = 48 px) and
    cols 4-7 of rows 0-5 (6 x 4 = 24 px): 72 px. Explored: rows 0-1, cols 0-1 (4 px, none near).
    canvas: 116 unexplored px, 72 near -> 72/116; inside: rows 0-7 less the 4 explored = 92 px, near
    rows 6-7 (24) + cols 4-7 of rows 0-5 (24) = 48 -> 48/92.
    """
    labels = torch.full((1, 10, 12), OUTSIDE)
    labels[:, :8, :6] = BEDROOM
    labels[:, :8, 6:] = KITCHEN
    explored = torch.zeros_like(labels, dtype=torch.bool)
    explored[:, :2, :2] = True
    assert int(functional.boundary_mask(labels.numpy(), 2).sum()) == 72
    for fused in (True, False):
        m = ForesightMetrics(fused_cpu=fused)
        update(m, labels, labels, explored, layout=torch.tensor([0]))
        out = m.compute()
        assert float(out["canvas/relaxed_dropped"]) == pytest.approx(72 / 116)
        assert float(out["inside/relaxed_dropped"]) == pytest.approx(48 / 92)
        assert float(out["inside/pa_relaxed"]) == 1.0
    assert functional.relaxed_dropped(np.zeros((3, 3)), np.zeros((3, 3))) != functional.relaxed_dropped(
        np.zeros((3, 3)), np.zeros((3, 3)))  # NaN: nothing evaluated
    with pytest.raises(UserError, match="cm_relaxed"):
        functional.relaxed_dropped(np.eye(3), 2 * np.eye(3))
