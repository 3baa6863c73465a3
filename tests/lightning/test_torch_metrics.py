"""torchmetrics classes: agreement with independent NumPy (both regions), accumulation, reduction, layouts."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy import ndimage
from torchmetrics.utilities.data import dim_zero_cat, dim_zero_sum

from semsight_bench.errors import UserError
from semsight_bench.lightning.foresight_metrics import ForesightMetrics
from semsight_bench.lightning.torch_metrics import (
    _argmax_channels,
    boundary_mask_torch,
    calibration_sums_torch,
    pq_histogram_torch,
)
from semsight_bench.metrics import (
    ci_keys,
    flat_metric_name,
    functional,
    metric_keys,
)
from semsight_bench.semantics import CLASS_NAMES, NUM_CLASSES, OUTSIDE, ROOM_CLASSES
from tests.helpers import exact_ap, exact_auc

REGION_KEYS = ["pa", "pa_relaxed", "relaxed_dropped", "fwiou", "fwiou_relaxed", "miou", "sc"] + [
    f"{k}_{CLASS_NAMES[c]}" for c in ROOM_CLASSES for k in ("precision", "recall", "f1")
] + ["pq_auc", "pq_ap", "pq_ece", "pq_brier"]
CI_KEYS = [f"{r}/{m}_{s}" for r in ("inside", "canvas")
           for m in ["pa", "pa_relaxed", "miou"] + [f"f1_{CLASS_NAMES[c]}" for c in ROOM_CLASSES]
           for s in ("ci_low", "ci_high")]
EXPECTED_KEYS = [f"{r}/{k}" for r in ("inside", "canvas") for k in REGION_KEYS] + ["explored_pq_mean"]
EXPECTED_KEYS += CI_KEYS

def make_batch(seed: int, b: int = 3, size: int = 48, block: int = 8):
    """Random room-like labels (about a third outside), logits that mostly agree, explored masks, queries."""
    g = torch.Generator().manual_seed(seed)
    k = size // block
    labels = torch.randint(0, NUM_CLASSES, (b, k, k), generator=g)
    labels[torch.rand(b, k, k, generator=g) < 0.25] = OUTSIDE
    labels = labels.repeat_interleave(block, 1).repeat_interleave(block, 2)
    onehot = torch.nn.functional.one_hot(labels, NUM_CLASSES).permute(0, 3, 1, 2).float()
    global_logits = 2.0 * onehot + torch.randn(b, NUM_CLASSES, size, size, generator=g) * 1.5
    query = torch.randint(0, 6, (b,), generator=g)
    pos = (labels == query.view(-1, 1, 1)).float()
    target_logits = (torch.randn(b, 1, size, size, generator=g) * 2.0 + 1.5 * pos[:, None] - 1.0)
    explored = torch.rand(b, size, size, generator=g) < 0.35
    return global_logits, target_logits, labels, explored, query


# ----------------------------------------------------------------------------- independent references


def np_region_reference(global_logits, target_logits, labels, explored, query, region, mask=None, tol=2,
                        bins=15):
    """Straightforward NumPy evaluation of every per-region key (without SC) from the definitions."""
    pred = global_logits.argmax(1).numpy()
    lab = labels.numpy()
    ex = explored.numpy()
    logit = target_logits[:, 0].numpy().astype(np.float32)
    prob = torch.sigmoid(target_logits[:, 0].float()).double().numpy()
    qmap = np.broadcast_to(query.numpy()[:, None, None], lab.shape)
    y = lab == qmap
    valid = ~ex if mask is None else ~ex & mask.numpy()
    if region == "inside":
        valid = valid & (lab != OUTSIDE)
    near = np.zeros_like(valid)
    for i in range(lab.shape[0]):  # boundary: min/max filters over a (2t+1) square, nearest-edge padding
        hi = ndimage.maximum_filter(lab[i], size=2 * tol + 1, mode="nearest")
        lo = ndimage.minimum_filter(lab[i], size=2 * tol + 1, mode="nearest")
        near[i] = hi != lo
    out = {"relaxed_dropped": np.mean(near[valid])}
    for suffix, v in (("", valid), ("_relaxed", valid & ~near)):
        gt, pr = lab[v], pred[v]
        out["pa" + suffix] = np.mean(gt == pr)
        fw = 0.0
        for c in range(NUM_CLASSES):
            inter, union = np.sum((gt == c) & (pr == c)), np.sum((gt == c) | (pr == c))
            if union:
                fw += np.mean(gt == c) * inter / union
        out["fwiou" + suffix] = fw
    gt, pr = lab[valid], pred[valid]
    ious = []
    for c in ROOM_CLASSES:
        tp = np.sum((gt == c) & (pr == c))
        p = tp / max(np.sum(pr == c), 1)
        r = tp / max(np.sum(gt == c), 1)
        out[f"precision_{CLASS_NAMES[c]}"] = p
        out[f"recall_{CLASS_NAMES[c]}"] = r
        out[f"f1_{CLASS_NAMES[c]}"] = 0.0 if p + r == 0 else 2 * p * r / (p + r)
        if np.any(gt == c):
            ious.append(tp / np.sum((gt == c) | (pr == c)))
    out["miou"] = np.mean(ious)
    pv, yv = prob[valid], y[valid].astype(np.float64)
    ece = 0.0
    for b in range(bins):
        inb = (pv >= b / bins) & ((pv < (b + 1) / bins) if b < bins - 1 else (pv <= 1.0))
        if inb.any():
            ece += inb.mean() * abs(yv[inb].mean() - pv[inb].mean())
    out["pq_ece"] = ece
    out["pq_brier"] = np.mean((pv - yv) ** 2)
    aucs, aps = [], []
    for q in ROOM_CLASSES:  # pooled over the region's pixels of all samples with query q
        sel = valid & (qmap == q)
        if y[sel].any() and (~y[sel]).any():
            score = 1.0 / (1.0 + np.exp(-logit[sel].astype(np.float64)))
            aucs.append(exact_auc(score, y[sel]))
            aps.append(exact_ap(score, y[sel]))
    out["pq_auc"], out["pq_ap"] = np.mean(aucs), np.mean(aps)
    return {f"{region}/{k}": v for k, v in out.items()}


def np_reference(global_logits, target_logits, labels, explored, query, mask=None):
    """Both regions (pixel keys), explored_pq_mean, and the SC of both completed maps."""
    out = {}
    for region in ("inside", "canvas"):
        out.update(np_region_reference(global_logits, target_logits, labels, explored, query, region, mask))
    prob = torch.sigmoid(target_logits[:, 0].float()).double().numpy()
    seen = explored.numpy() if mask is None else explored.numpy() & mask.numpy()
    out["explored_pq_mean"] = prob[seen].mean()
    pred, lab, ex = global_logits.argmax(1).numpy(), labels.numpy(), explored.numpy()
    out["canvas/sc"] = np.mean(functional.structural_consistency(pred, lab, ex))
    out["inside/sc"] = np.mean(functional.structural_consistency(pred, lab, ex | (lab == OUTSIDE)))
    return out


def assert_close_dict(got: dict, ref: dict, atol=1e-5, ranking_atol=1e-3):
    for k, v in ref.items():
        tol = ranking_atol if k.endswith(("pq_auc", "pq_ap")) else atol
        assert float(got[k]) == pytest.approx(float(v), abs=tol, nan_ok=True), k


# ----------------------------------------------------------------------------- tests


def test_keys_and_dtype():
    m = ForesightMetrics()
    m.update(*make_batch(0), layout=torch.tensor([0, 1, 2]))
    out = m.compute()
    assert list(out) == EXPECTED_KEYS == ForesightMetrics.keys() == metric_keys()
    assert ci_keys() == CI_KEYS
    assert all(v.dtype == torch.float32 and v.ndim == 0 for v in out.values())
    assert all(0.0 <= float(v) <= 1.0 for v in out.values())
    flat = [flat_metric_name(k) for k in out]
    assert flat[:3] == ["inside_pa", "inside_pa_relaxed", "inside_relaxed_dropped"]
    assert "canvas_f1_bedroom" in flat
    assert "inside_pq_auc" in flat and "explored_pq_mean" in flat and len(set(flat)) == len(flat)
    assert {"canvas_miou_ci_low", "canvas_miou_ci_high", "inside_pa_relaxed_ci_low"} <= set(flat)
    for key in ("canvas/miou", "inside/pa_relaxed", "canvas/f1_bedroom"):
        assert float(out[f"{key}_ci_low"]) <= float(out[f"{key}_ci_high"]), key
    no_layout = ForesightMetrics()
    no_layout.update(*make_batch(0))  # no layout index: no interval
    assert all(no_layout.compute()[k].isnan() for k in CI_KEYS)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_foresight_matches_numpy_reference(seed):
    batch = make_batch(seed)
    m = ForesightMetrics()
    m.update(*batch)
    out = m.compute()
    assert_close_dict(out, np_reference(*batch))
    assert 0.0 < float(out["inside/pa"]) < 1.0 and 0.0 < float(out["inside/pq_auc"]) < 1.0
    assert float(out["inside/pq_auc"]) > 0.6  # the batch's target logits carry signal
    bounds = m.auc_tie_bounds()
    for region in ("inside", "canvas"):
        assert 0.0 <= bounds[region] < 5e-3


def test_inside_is_canvas_restricted_and_ignores_outside_pixels():
    """canvas = all unexplored pixels; inside = the canvas computation restricted by ``labels != outside``."""
    batch = make_batch(9)
    gl, tl, labels, explored, query = batch
    m = ForesightMetrics()
    m.update(*batch)
    out = m.compute()
    inside = ForesightMetrics()
    inside.update(*batch, mask=labels != OUTSIDE)
    restricted = inside.compute()
    for k in REGION_KEYS:  # inside = canvas restricted to labels != outside (SC: whole maps)
        if k != "sc":
            assert float(out[f"inside/{k}"]) == pytest.approx(float(restricted[f"canvas/{k}"]), abs=1e-6,
                                                               nan_ok=True), k
    # predictions at unexplored *outside* pixels change canvas scores but no inside score
    gl2, tl2 = gl.clone(), tl.clone()
    out_px = (labels == OUTSIDE) & ~explored
    gl2.permute(0, 2, 3, 1)[out_px] = torch.randn(int(out_px.sum()), NUM_CLASSES) * 10
    tl2[:, 0][out_px] = torch.randn(int(out_px.sum())) * 10
    m2 = ForesightMetrics()
    m2.update(gl2, tl2, labels, explored, query)
    out2 = m2.compute()
    for k in REGION_KEYS:
        assert torch.equal(out[f"inside/{k}"], out2[f"inside/{k}"]) or out[f"inside/{k}"].isnan(), k
    assert not torch.equal(out["canvas/pa"], out2["canvas/pa"])


@pytest.mark.parametrize("seed", [0, 1])
def test_fused_cpu_pass_equals_torch_path(seed):
    batch = make_batch(seed)
    fused, plain = ForesightMetrics(fused_cpu=True), ForesightMetrics(fused_cpu=False)
    mask = torch.rand(batch[2].shape, generator=torch.Generator().manual_seed(seed)) < 0.8
    for m in (fused, plain):
        m.update(*batch, mask=mask, layout=torch.tensor([4, 1, 4]))
        m.update(batch[0].permute(0, 2, 3, 1).contiguous().permute(0, 3, 1, 2), *batch[1:],  # strided logits
                 layout=torch.tensor([2, 1, 0]))
    for name in ("cm", "cm_relaxed", "bin_count", "pq_hist", "explored_count", "sc_sum"):
        assert torch.equal(getattr(fused, name), getattr(plain, name)), name
    for a, b in zip(fused.layout_confusions(), plain.layout_confusions(), strict=True):
        np.testing.assert_array_equal(a, b)
    for name in ("bin_prob", "bin_target", "brier_sum", "explored_prob_sum"):
        torch.testing.assert_close(getattr(fused, name), getattr(plain, name), rtol=1e-9, atol=1e-6)


@pytest.mark.parametrize("fused_cpu", [True, False])
def test_byte_labels_give_the_states_of_int64_labels(fused_cpu):
    """The predictors hand the metrics one byte per label (the batch's packed bytes): the same states."""
    gl, tl, labels, explored, query = make_batch(5)
    wide, narrow = ForesightMetrics(fused_cpu=fused_cpu), ForesightMetrics(fused_cpu=fused_cpu)
    wide.update(gl, tl, labels, explored, query, layout=torch.tensor([0, 1, 1]))
    narrow.update(gl, tl, labels.to(torch.uint8), explored, query, layout=torch.tensor([0, 1, 1]))
    for name in wide._defaults:
        if name != "layout_rows":
            assert torch.equal(getattr(wide, name), getattr(narrow, name)), name
    with pytest.raises(ValueError, match="class codes"):
        narrow.update(gl, tl, (labels + 20).to(torch.uint8), explored, query)


def test_fused_cpu_argmax_breaks_ties_as_torch():
    """Tied logits (the baselines' copies are ties but for one channel): the first largest channel wins in
    the compiled pass, as in the torch path."""
    gl, *rest = make_batch(3)
    fused, plain = ForesightMetrics(fused_cpu=True), ForesightMetrics(fused_cpu=False)
    for m in (fused, plain):
        m.update(gl.round().clamp(-1, 1), *rest)
    for name in ("cm", "cm_relaxed", "sc_sum"):
        assert torch.equal(getattr(fused, name), getattr(plain, name)), name


def test_pq_histogram_torch_matches_functional():
    gl, tl, labels, explored, query = make_batch(13)
    valid = ~explored
    ref = functional.pq_histogram(tl[:, 0].numpy(), labels.numpy(), query.numpy(), valid.numpy())
    got = pq_histogram_torch(tl[:, 0], labels == query.view(-1, 1, 1), query, valid, functional.PQ_BINS,
                             functional.PQ_LOGIT_RANGE)
    np.testing.assert_array_equal(got.numpy(), ref)


def test_ranking_accuracy_on_a_larger_pooled_split():
    """Histogram AUC/AP vs exact sorting on 8 x 96 x 96 maps with confident, mostly-negative logits."""
    g = torch.Generator().manual_seed(77)
    gl, _, labels, explored, query = make_batch(77, b=8, size=96)
    pos = (labels == query.view(-1, 1, 1)).float()
    tl = (torch.randn(labels.shape, generator=g) * 1.5 - 6.0 + 4.0 * pos)[:, None]
    m = ForesightMetrics()
    m.update(gl, tl, labels, explored, query)
    out = m.compute()
    for region in ("inside", "canvas"):
        ref = np_region_reference(gl, tl, labels, explored, query, region)
        for k in ("pq_auc", "pq_ap"):
            assert float(out[f"{region}/{k}"]) == pytest.approx(ref[f"{region}/{k}"], abs=1e-3), (region, k)


def test_perfect_and_all_wrong():
    _, tl, labels, explored, query = make_batch(4)
    onehot = torch.nn.functional.one_hot(labels, NUM_CLASSES).permute(0, 3, 1, 2).float()
    # perfectly confident, correct target map: ECE = Brier = 0, AUC = AP = 1
    target = (labels == query.view(-1, 1, 1)).float() * 40.0 - 20.0
    m = ForesightMetrics()
    m.update(onehot, target, labels, explored, query)
    out = m.compute()
    present = set(labels[~explored].unique().tolist())
    for region in ("inside", "canvas"):
        for k in ["pa", "fwiou", "pa_relaxed", "fwiou_relaxed", "miou", "sc", "pq_auc", "pq_ap"] + [
            f"f1_{CLASS_NAMES[c]}" for c in ROOM_CLASSES if c in present
        ]:
            assert float(out[f"{region}/{k}"]) == 1.0, (region, k)
        assert float(out[f"{region}/pq_ece"]) == pytest.approx(0.0, abs=1e-7)
        assert float(out[f"{region}/pq_brier"]) == pytest.approx(0.0, abs=1e-7)
    assert float(out["explored_pq_mean"]) < 0.5
    wrong = torch.roll(onehot, 1, dims=1)  # predicts (label + 1) % C everywhere
    m = ForesightMetrics()
    m.update(wrong, -target, labels, explored, query)
    out = m.compute()
    for region in ("inside", "canvas"):
        for k in ["pa", "fwiou", "pa_relaxed", "fwiou_relaxed", "miou", "pq_auc"] + [
            f"f1_{CLASS_NAMES[c]}" for c in present if c < 6
        ]:
            assert float(out[f"{region}/{k}"]) == 0.0, (region, k)


def test_explored_pixels_ignored():
    gl, tl, labels, explored, query = make_batch(5)
    gl2, tl2 = gl.clone(), tl.clone()
    noise = torch.randn_like(gl) * 10
    gl2[explored.unsqueeze(1).expand_as(gl)] = noise[explored.unsqueeze(1).expand_as(gl)]
    tl2[:, 0][explored] = torch.randn(int(explored.sum())) * 10
    outs = []
    for g, t in ((gl, tl), (gl2, tl2)):
        m = ForesightMetrics()
        m.update(g, t, labels, explored, query)
        outs.append(m.compute())
    assert not torch.equal(gl.argmax(1)[explored], gl2.argmax(1)[explored])
    for k in EXPECTED_KEYS:  # SC uses the observed labels at explored pixels, hence also invariant
        if k != "explored_pq_mean":
            assert torch.equal(outs[0][k], outs[1][k]) or outs[0][k].isnan(), k
    assert not torch.equal(outs[0]["explored_pq_mean"], outs[1]["explored_pq_mean"])


def test_extra_mask_restricts_pixels():
    gl, tl, labels, explored, query = make_batch(6)
    mask = torch.zeros_like(explored)
    mask[:, :, :24] = True
    m = ForesightMetrics()
    m.update(gl, tl, labels, explored, query, mask=mask)
    ref = np_reference(gl, tl, labels, explored, query, mask=mask)
    out = m.compute()
    assert_close_dict(out, {k: v for k, v in ref.items() if not k.endswith("/sc")})  # SC: whole maps


def test_relaxed_torch_boundary_matches_functional():
    labels = make_batch(7, b=4)[2]
    labels[0, 5, 5] = 3  # isolated pixel and image-edge cases
    labels[1, 0, :] = 9
    for tol in (0, 1, 2, 4):
        ref = functional.boundary_mask(labels.numpy(), tol)
        for use_pool in (True, False):  # max_pool2d path (accelerators) and OpenCV path (CPU)
            np.testing.assert_array_equal(boundary_mask_torch(labels, tol, use_pool=use_pool).numpy(), ref)


def test_cpu_argmax_matches_torch_argmax_with_ties():
    g = torch.Generator().manual_seed(8)
    logits = torch.randint(0, 3, (2, NUM_CLASSES, 16, 16), generator=g).float()  # many ties
    assert torch.equal(_argmax_channels(logits), logits.argmax(dim=1))


def test_accumulation_equals_concatenated_batch():
    batches = [make_batch(s, b=2) for s in (10, 11, 12)]
    layouts = [torch.tensor([0, 1]), torch.tensor([1, 2]), torch.tensor([3, 0])]  # layouts span batches
    acc = ForesightMetrics()
    for b, lay in zip(batches, layouts, strict=True):
        acc.update(*b, layout=lay)
    one = ForesightMetrics()
    one.update(*[torch.cat([b[i] for b in batches]) for i in range(5)], layout=torch.cat(layouts))
    a, o = acc.compute(), one.compute()
    for k in EXPECTED_KEYS:
        assert float(a[k]) == pytest.approx(float(o[k]), abs=1e-6), k
    assert torch.equal(acc.cm, one.cm) and torch.equal(acc.pq_hist, one.pq_hist)


def test_sum_reduction_two_ranks():
    b1, b2 = make_batch(20), make_batch(21)
    l1, l2 = torch.tensor([0, 1, 2]), torch.tensor([2, 3, 4])  # layout 2 seen by both ranks
    single = ForesightMetrics()
    single.update(*b1, layout=l1)
    single.update(*b2, layout=l2)
    ref = single.compute()
    # rank states merged with torchmetrics' merge_state ...
    r0, r1 = ForesightMetrics(), ForesightMetrics()
    r0.update(*b1, layout=l1)
    r1.update(*b2, layout=l2)
    r0.merge_state(r1)
    merged = r0.compute()
    # ... and by summing raw states (concatenating the list state) as the DDP all-gather would
    s0, s1 = ForesightMetrics(), ForesightMetrics()
    s0.update(*b1, layout=l1)
    s1.update(*b2, layout=l2)
    summed = ForesightMetrics()
    for name in summed._defaults:
        setattr(summed, name, getattr(s0, name) + getattr(s1, name))
    summed._update_count = 2
    out_summed = summed.compute()
    for k in EXPECTED_KEYS:
        assert float(merged[k]) == pytest.approx(float(ref[k]), abs=1e-6), k
        assert float(out_summed[k]) == pytest.approx(float(ref[k]), abs=1e-6), k
    reductions = dict(ForesightMetrics()._reductions)
    assert reductions.pop("layout_rows") is dim_zero_cat  # per-layout rows concatenated, the rest summed
    assert reductions and all(fx is dim_zero_sum for fx in reductions.values())


def test_reset_and_empty():
    m = ForesightMetrics()
    m.update(*make_batch(30), layout=torch.tensor([0, 1, 2]))
    m.reset()
    assert int(m.cm.sum()) == 0 and int(m.sc_count) == 0 and int(m.pq_hist.sum()) == 0
    assert m.layout_rows == [] and m.layout_confusions()[0].size == 0
    gl, tl, labels, explored, query = make_batch(31)
    m.update(gl, tl, labels, torch.ones_like(explored), query)  # fully explored: no evaluated pixel
    out = m.compute()
    for region in ("inside", "canvas"):
        assert (out[f"{region}/pa"].isnan() and out[f"{region}/pq_ece"].isnan()
                and out[f"{region}/pq_auc"].isnan())
        assert float(out[f"{region}/sc"]) == 1.0
    assert not out["explored_pq_mean"].isnan()


def test_calibration_loop_path_equals_bincount_path():
    g = torch.Generator().manual_seed(0)
    p = torch.rand(2, 32, 32, generator=g)
    y = torch.rand(2, 32, 32, generator=g) < p
    valid = torch.rand(2, 32, 32, generator=g) < 0.8
    a = calibration_sums_torch(p, y, valid, 15, per_bin_loop=False)
    b = calibration_sums_torch(p, y, valid, 15, per_bin_loop=True)
    assert torch.equal(a[0], b[0])
    for x, z in zip(a[1:], b[1:], strict=True):
        torch.testing.assert_close(x, z, rtol=0, atol=1e-9)
    count, sum_p, sum_y = functional.calibration_bins(p.numpy(), y.numpy(), valid.numpy())
    np.testing.assert_array_equal(a[0].numpy(), count)
    np.testing.assert_allclose(a[1].numpy(), sum_p, atol=1e-9)
    np.testing.assert_allclose(a[2].numpy(), sum_y, atol=1e-9)


def test_bad_inputs_raise():
    gl, tl, labels, explored, query = make_batch(40)
    m = ForesightMetrics()
    with pytest.raises(ValueError, match="explored shape"):
        m.update(gl, tl, labels, explored[:, :10], query)
    with pytest.raises(ValueError, match="global logits"):
        m.update(gl[:, :5], tl, labels, explored, query)
    with pytest.raises(ValueError, match="global logits"):
        m.update(gl[..., :40], tl, labels, explored, query)  # spatial size must match the labels
    with pytest.raises(ValueError, match="target logits"):
        m.update(gl, tl[..., :40], labels, explored, query)
    with pytest.raises(ValueError, match="query"):
        m.update(gl, tl, labels, explored, query[:1])
    with pytest.raises(ValueError, match="query"):
        m.update(gl, tl, labels, explored, query + 6)  # not a room class
    with pytest.raises(ValueError, match="target logits"):
        m.update(gl, tl.expand(-1, 2, -1, -1), labels, explored, query)
    with pytest.raises(ValueError, match="class codes"):
        m.update(gl, tl, labels + 20, explored, query)
    with pytest.raises(UserError, match="layout: must have one entry per sample"):
        m.update(gl, tl, labels, explored, query, layout=torch.tensor([0, 1]))
    with pytest.raises(UserError, match="layout: indices must be >= 0"):
        m.update(gl, tl, labels, explored, query, layout=torch.tensor([0, -1, 2]))
    with pytest.raises(UserError, match="layout: must hold integer"):
        m.update(gl, tl, labels, explored, query, layout=torch.tensor([0.0, 1.0, 2.0]))
    with pytest.raises(ValueError, match="bootstrap_draws"):
        ForesightMetrics(bootstrap_draws=-1)
    with pytest.raises(ValueError, match="tolerance"):
        ForesightMetrics(tolerance=-1)
    with pytest.raises(ValueError, match="ece_bins"):
        ForesightMetrics(ece_bins=0)
    with pytest.raises(ValueError, match="metric key"):
        flat_metric_name("inside/")


def _ddp_worker(rank: int, world: int, port: int, queue) -> None:
    import torch.distributed as dist

    dist.init_process_group("gloo", init_method=f"tcp://127.0.0.1:{port}", rank=rank, world_size=world)
    try:
        m = ForesightMetrics()
        m.update(*make_batch(50 + rank), layout=torch.tensor([0, 1, 2]) + 2 * rank)
        out = m.compute()  # all-gathers the states of both ranks (sums, concatenated layout rows)
        queue.put((rank, {k: float(v) for k, v in out.items()}))
    finally:
        dist.destroy_process_group()


@pytest.mark.slow
def test_real_ddp_gloo_two_ranks_equals_single_process():
    import socket

    import torch.multiprocessing as mp

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    procs = [ctx.Process(target=_ddp_worker, args=(r, 2, port, queue)) for r in range(2)]
    for p in procs:
        p.start()
    results = dict(queue.get(timeout=120) for _ in procs)
    for p in procs:
        p.join(timeout=60)
    single = ForesightMetrics()
    single.update(*make_batch(50), layout=torch.tensor([0, 1, 2]))
    single.update(*make_batch(51), layout=torch.tensor([2, 3, 4]))
    ref = single.compute()
    for rank in (0, 1):
        for k in EXPECTED_KEYS:
            assert results[rank][k] == pytest.approx(float(ref[k]), abs=1e-6, nan_ok=True), (rank, k)


def test_states_keep_dtype_under_module_casts():
    holder = torch.nn.Module()
    holder.metric = ForesightMetrics()
    holder.half()
    holder.to(torch.bfloat16)  # what "bf16-true" precision does to the LightningModule
    m = holder.metric
    assert m.cm.dtype == torch.int64 and m.bin_prob.dtype == torch.float64 and m.sc_sum.dtype == torch.float64
    batch = make_batch(60)
    m.update(*batch)
    ref = ForesightMetrics()
    ref.update(*batch)
    assert float(m.compute()["inside/pq_brier"]) == float(ref.compute()["inside/pq_brier"])
    m.reset()
    assert m.bin_prob.dtype == torch.float64
