"""torchmetrics classes: agreement with independent NumPy, accumulation, sum-reduction (two ranks)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy import ndimage
from torchmetrics.utilities.data import dim_zero_sum

from semsight_bench.metrics import (
    ConfusionMatrixMetric,
    ForesightMetrics,
    StructuralConsistencyMetric,
    TargetCalibrationMetric,
    functional,
)
from semsight_bench.metrics.torch_metrics import _argmax_channels, boundary_mask_torch, calibration_sums_torch
from semsight_bench.semantics import CLASS_NAMES, NUM_CLASSES, ROOM_CLASSES

EXPECTED_KEYS = ["pa", "fwiou", "pa_relaxed", "fwiou_relaxed", "sc", "ece", "brier"] + [
    f"{k}_{CLASS_NAMES[c]}" for c in ROOM_CLASSES for k in ("precision", "recall", "f1")
]


def make_batch(seed: int, b: int = 3, size: int = 48, block: int = 8):
    """Random room-like labels, logits that mostly agree with them, explored masks, queries."""
    g = torch.Generator().manual_seed(seed)
    k = size // block
    labels = torch.randint(0, NUM_CLASSES, (b, k, k), generator=g)
    labels = labels.repeat_interleave(block, 1).repeat_interleave(block, 2)
    onehot = torch.nn.functional.one_hot(labels, NUM_CLASSES).permute(0, 3, 1, 2).float()
    global_logits = 2.0 * onehot + torch.randn(b, NUM_CLASSES, size, size, generator=g) * 1.5
    target_logits = torch.randn(b, 1, size, size, generator=g) * 2.0
    explored = torch.rand(b, size, size, generator=g) < 0.35
    query = torch.randint(0, 6, (b,), generator=g)
    return global_logits, target_logits, labels, explored, query


# ----------------------------------------------------------------------------- independent references


def np_reference(global_logits, target_logits, labels, explored, query, tol=2, bins=15):
    """Straightforward NumPy evaluation of every ForesightMetrics key."""
    pred = global_logits.argmax(1).numpy()
    lab = labels.numpy()
    ex = explored.numpy()
    prob = 1.0 / (1.0 + np.exp(-target_logits[:, 0].double().numpy()))
    y = lab == query.numpy()[:, None, None]
    valid = ~ex
    near = np.zeros_like(valid)
    for i in range(lab.shape[0]):  # boundary: min/max filters over a (2t+1) square, nearest-edge padding
        hi = ndimage.maximum_filter(lab[i], size=2 * tol + 1, mode="nearest")
        lo = ndimage.minimum_filter(lab[i], size=2 * tol + 1, mode="nearest")
        near[i] = hi != lo
    out = {}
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
    for c in ROOM_CLASSES:
        tp = np.sum((gt == c) & (pr == c))
        p = tp / max(np.sum(pr == c), 1)
        r = tp / max(np.sum(gt == c), 1)
        out[f"precision_{CLASS_NAMES[c]}"] = p
        out[f"recall_{CLASS_NAMES[c]}"] = r
        out[f"f1_{CLASS_NAMES[c]}"] = 0.0 if p + r == 0 else 2 * p * r / (p + r)
    pv, yv = prob[valid], y[valid].astype(np.float64)
    ece = 0.0
    for b in range(bins):
        inb = (pv >= b / bins) & ((pv < (b + 1) / bins) if b < bins - 1 else (pv <= 1.0))
        if inb.any():
            ece += inb.mean() * abs(yv[inb].mean() - pv[inb].mean())
    out["ece"] = ece
    out["brier"] = np.mean((pv - yv) ** 2)
    return out


def assert_close_dict(got: dict, ref: dict, atol=1e-5):
    for k, v in ref.items():
        assert float(got[k]) == pytest.approx(float(v), abs=atol, nan_ok=True), k


# ----------------------------------------------------------------------------- tests


def test_keys_and_dtype():
    m = ForesightMetrics()
    m.update(*make_batch(0))
    out = m.compute()
    assert list(out) == EXPECTED_KEYS == ForesightMetrics.keys()
    assert all(v.dtype == torch.float32 and v.ndim == 0 for v in out.values())


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_foresight_matches_numpy_reference(seed):
    batch = make_batch(seed)
    m = ForesightMetrics()
    m.update(*batch)
    out = m.compute()
    assert_close_dict(out, np_reference(*batch))
    pred, labels, explored = batch[0].argmax(1).numpy(), batch[2].numpy(), batch[3].numpy()
    sc_ref = np.mean(functional.structural_consistency(pred, labels, explored))
    assert float(out["sc"]) == pytest.approx(sc_ref, abs=1e-6)
    assert 0.0 < float(out["pa"]) < 1.0 and 0.0 < float(out["ece"]) < 1.0


@pytest.mark.parametrize("seed", [0, 1])
def test_fused_cpu_pass_equals_torch_path(seed):
    batch = make_batch(seed)
    fused, plain = ForesightMetrics(fused_cpu=True), ForesightMetrics(fused_cpu=False)
    mask = torch.rand(batch[2].shape, generator=torch.Generator().manual_seed(seed)) < 0.8
    for m in (fused, plain):
        m.update(*batch, mask=mask)
        m.update(batch[0].permute(0, 2, 3, 1).contiguous().permute(0, 3, 1, 2), *batch[1:])  # strided logits
    assert torch.equal(fused.cm, plain.cm) and torch.equal(fused.cm_relaxed, plain.cm_relaxed)
    assert torch.equal(fused.bin_count, plain.bin_count) and fused.sc_sum == plain.sc_sum
    torch.testing.assert_close(fused.bin_prob, plain.bin_prob, rtol=1e-9, atol=1e-6)
    torch.testing.assert_close(fused.brier_sum, plain.brier_sum, rtol=1e-9, atol=1e-6)


def test_component_metrics_agree_with_umbrella():
    batch = make_batch(3)
    gl, tl, labels, explored, query = batch
    full = ForesightMetrics()
    full.update(*batch)
    ref = full.compute()
    cmm, scm, cal = ConfusionMatrixMetric(), StructuralConsistencyMetric(), TargetCalibrationMetric()
    cmm.update(gl, labels, explored)
    scm.update(gl, labels, explored)
    cal.update(tl[:, 0], labels, explored, query)  # (B,H,W) target logits are accepted too
    parts = {**cmm.compute(), "sc": scm.compute(), **cal.compute()}
    for k in EXPECTED_KEYS:  # component metrics use the torch path, the umbrella the fused CPU pass
        assert float(parts[k]) == pytest.approx(float(ref[k]), abs=1e-6, nan_ok=True), k
    cmm2 = ConfusionMatrixMetric()
    cmm2.update(gl.argmax(1), labels, explored)  # class maps instead of logits
    assert torch.equal(cmm2.cm, cmm.cm)


def test_perfect_and_all_wrong():
    _, tl, labels, explored, query = make_batch(4)
    onehot = torch.nn.functional.one_hot(labels, NUM_CLASSES).permute(0, 3, 1, 2).float()
    m = ForesightMetrics()
    m.update(onehot, tl, labels, explored, query)
    out = m.compute()
    present = set(labels[~explored].unique().tolist())
    for k in ["pa", "fwiou", "pa_relaxed", "fwiou_relaxed", "sc"] + [
        f"f1_{CLASS_NAMES[c]}" for c in ROOM_CLASSES if c in present
    ]:
        assert float(out[k]) == 1.0, k
    wrong = torch.roll(onehot, 1, dims=1)  # predicts (label + 1) % C everywhere
    m = ForesightMetrics()
    m.update(wrong, tl, labels, explored, query)
    out = m.compute()
    for k in ["pa", "fwiou", "pa_relaxed", "fwiou_relaxed"] + [
        f"f1_{CLASS_NAMES[c]}" for c in present if c < 6
    ]:
        assert float(out[k]) == 0.0, k
    # perfectly confident, correct target map: ECE = Brier = 0
    target = (labels == query.view(-1, 1, 1)).float() * 40.0 - 20.0
    m = ForesightMetrics()
    m.update(onehot, target, labels, explored, query)
    out = m.compute()
    assert float(out["ece"]) == pytest.approx(0.0, abs=1e-7) and float(out["brier"]) == pytest.approx(
        0.0, abs=1e-7
    )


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
    for k in EXPECTED_KEYS:
        if k != "sc":  # SC uses the observed labels at explored pixels, hence also invariant
            assert torch.equal(outs[0][k], outs[1][k]) or outs[0][k].isnan(), k
    assert torch.equal(outs[0]["sc"], outs[1]["sc"])


def test_extra_mask_restricts_pixels():
    gl, tl, labels, explored, query = make_batch(6)
    mask = torch.zeros_like(explored)
    mask[:, :, :24] = True
    m = ForesightMetrics()
    m.update(gl, tl, labels, explored, query, mask=mask)
    ref = np_reference(gl, tl, labels, explored | ~mask, query)
    out = m.compute()
    assert_close_dict(
        {k: out[k] for k in ("pa", "fwiou", "ece", "brier")},
        {k: ref[k] for k in ("pa", "fwiou", "ece", "brier")},
    )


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
    acc = ForesightMetrics()
    for b in batches:
        acc.update(*b)
    one = ForesightMetrics()
    one.update(*[torch.cat([b[i] for b in batches]) for i in range(5)])
    a, o = acc.compute(), one.compute()
    for k in EXPECTED_KEYS:
        assert float(a[k]) == pytest.approx(float(o[k]), abs=1e-6), k
    assert torch.equal(acc.cm, one.cm) and torch.equal(acc.bin_count, one.bin_count)


def test_sum_reduction_two_ranks():
    b1, b2 = make_batch(20), make_batch(21)
    single = ForesightMetrics()
    single.update(*b1)
    single.update(*b2)
    ref = single.compute()
    # rank states merged with torchmetrics' merge_state ...
    r0, r1 = ForesightMetrics(), ForesightMetrics()
    r0.update(*b1)
    r1.update(*b2)
    r0.merge_state(r1)
    merged = r0.compute()
    # ... and by summing raw states as the DDP all-gather + sum would
    s0, s1 = ForesightMetrics(), ForesightMetrics()
    s0.update(*b1)
    s1.update(*b2)
    summed = ForesightMetrics()
    for name in summed._defaults:
        setattr(summed, name, getattr(s0, name) + getattr(s1, name))
    summed._update_count = 2
    out_summed = summed.compute()
    for k in EXPECTED_KEYS:
        assert float(merged[k]) == pytest.approx(float(ref[k]), abs=1e-6), k
        assert float(out_summed[k]) == pytest.approx(float(ref[k]), abs=1e-6), k
    for metric in (
        ForesightMetrics(),
        ConfusionMatrixMetric(),
        StructuralConsistencyMetric(),
        TargetCalibrationMetric(),
    ):
        assert metric._reductions and all(fx is dim_zero_sum for fx in metric._reductions.values())


def test_reset_and_empty():
    m = ForesightMetrics()
    m.update(*make_batch(30))
    m.reset()
    assert int(m.cm.sum()) == 0 and int(m.sc_count) == 0
    gl, tl, labels, explored, query = make_batch(31)
    m.update(gl, tl, labels, torch.ones_like(explored), query)  # fully explored: no evaluated pixel
    out = m.compute()
    assert out["pa"].isnan() and out["ece"].isnan() and float(out["sc"]) == 1.0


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
    with pytest.raises(ValueError, match="target logits"):
        m.update(gl, tl.expand(-1, 2, -1, -1), labels, explored, query)
    with pytest.raises(ValueError, match="class codes"):
        m.update(gl, tl, labels + 20, explored, query)
    with pytest.raises(ValueError, match="tolerance"):
        ForesightMetrics(tolerance=-1)
    with pytest.raises(ValueError, match="ece_bins"):
        ForesightMetrics(ece_bins=0)


def _ddp_worker(rank: int, world: int, port: int, queue) -> None:
    import torch.distributed as dist

    dist.init_process_group("gloo", init_method=f"tcp://127.0.0.1:{port}", rank=rank, world_size=world)
    try:
        m = ForesightMetrics()
        m.update(*make_batch(50 + rank))
        out = m.compute()  # all-gathers and sums the states of both ranks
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
    single.update(*make_batch(50))
    single.update(*make_batch(51))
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
    assert float(m.compute()["brier"]) == float(ref.compute()["brier"])
    m.reset()
    assert m.bin_prob.dtype == torch.float64
