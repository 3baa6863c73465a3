"""The masked, class-weighted BCE: which pixels it sees, weights, N counting, N = 0; the label-indexed forms
of the global and Dice terms against their one-hot definitions."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from torch import nn

from predictors.fused_loss import masked_bce_dice_labels
from predictors.loss import (
    MaskedLossMixin,
    masked_soft_dice,
    masked_soft_dice_labels,
    masked_weighted_bce,
    masked_weighted_bce_labels,
    supervision_mask,
)
from semsight_bench.errors import UserError


class _Loss(MaskedLossMixin, nn.Module):
    def __init__(self, **kwargs):
        super().__init__()
        self._init_loss(**kwargs)


def _inputs(seed: int = 0, b: int = 2, h: int = 12, w: int = 10):
    g = torch.Generator().manual_seed(seed)
    global_logits = torch.randn(b, 10, h, w, generator=g) * 3
    target_logits = torch.randn(b, 1, h, w, generator=g) * 3
    labels = torch.randint(0, 10, (b, h, w), generator=g)
    explored = torch.rand(b, h, w, generator=g) < 0.4
    query = torch.randint(0, 6, (b,), generator=g)
    target = (labels == query[:, None, None]).float()
    return global_logits, target_logits, labels, explored, target


def _loss_and_grads(loss_fn, gl, tl, labels, explored, target):
    gl = gl.clone().requires_grad_(True)
    tl = tl.clone().requires_grad_(True)
    out = loss_fn.compute_loss(gl, tl, labels, explored, target)
    out["loss"].backward()
    return out["loss"].detach(), gl.grad, tl.grad


@pytest.mark.parametrize("mode, perturb_where", [("unexplored", "explored"), ("observed", "unexplored")])
def test_loss_ignores_exactly_the_unsupervised_pixels(mode, perturb_where):
    loss_fn = _Loss(supervision=mode, class_weights=torch.linspace(0.5, 2.0, 10),
                    target_supervision="global_mask")
    gl, tl, labels, explored, target = _inputs()
    base_loss, base_gg, base_tg = _loss_and_grads(loss_fn, gl, tl, labels, explored, target)
    region = explored if perturb_where == "explored" else ~explored
    noise = torch.randn_like(gl) * 50
    gl2 = torch.where(region[:, None], gl + noise, gl)
    tl2 = torch.where(region[:, None], tl - 40.0, tl)
    loss2, gg2, tg2 = _loss_and_grads(loss_fn, gl2, tl2, labels, explored, target)
    assert torch.equal(loss2, base_loss)
    assert torch.equal(gg2, base_gg) and torch.equal(tg2, base_tg)
    # gradients are exactly zero on the ignored pixels and non-zero on the supervised ones
    assert torch.all(base_gg.permute(0, 2, 3, 1)[region] == 0)
    assert torch.all(base_gg.abs().sum(1)[~region] > 0)
    # ...and perturbing the supervised pixels does change the loss (the test can fail)
    gl3 = torch.where((~region)[:, None], gl + noise, gl)
    loss3, _, _ = _loss_and_grads(loss_fn, gl3, tl, labels, explored, target)
    assert not torch.isclose(loss3, base_loss)


def test_all_mode_sees_every_pixel():
    gl, tl, labels, explored, target = _inputs(1)
    loss_fn = _Loss(supervision="all")
    _, gg, _ = _loss_and_grads(loss_fn, gl, tl, labels, explored, target)
    assert torch.all(gg.abs().sum(1) > 0)


def test_value_matches_paper_equation_with_numpy():
    """sum_c w_c sum_px mask * BCE / N with N = supervised pixel count (not pixels x channels)."""
    gl, tl, labels, explored, target = _inputs(2)
    w = torch.rand(10) + 0.5
    loss_fn = _Loss(supervision="unexplored", lambda_global=0.7, lambda_area=1.3, class_weights=w)
    out = loss_fn.compute_loss(gl, tl, labels, explored, target)
    x, tx = gl.double().numpy(), tl[:, 0].double().numpy()
    y = (labels.numpy()[:, None] == np.arange(10)[None, :, None, None]).astype(np.float64)
    m = (~explored.numpy()).astype(np.float64)
    s = 1 / (1 + np.exp(-x))
    bce = -(y * np.log(s) + (1 - y) * np.log(1 - s))
    n = m.sum()
    glob = (w.double().numpy()[None, :, None, None] * bce * m[:, None]).sum() / n
    st = 1 / (1 + np.exp(-tx))
    yt = target.double().numpy()
    yt = yt * m  # the target map is taught 0 on explored pixels, over every pixel
    area = (-(yt * np.log(st) + (1 - yt) * np.log(1 - st))).sum() / m.size
    assert out["loss_global"].item() == pytest.approx(glob, rel=1e-5)
    assert out["loss_area"].item() == pytest.approx(area, rel=1e-5)
    assert out["loss"].item() == pytest.approx(0.7 * glob + 1.3 * area, rel=1e-5)
    assert out["supervised_px"].item() == n


def test_class_weights_scale_their_channel_term():
    gl, tl, labels, explored, target = _inputs(3)
    base = _Loss(lambda_area=0.0).compute_loss(gl, tl, labels, explored, target)["loss_global"]
    w = torch.ones(10)
    w[4] = 3.0
    weighted = _Loss(lambda_area=0.0, class_weights=w).compute_loss(
        gl, tl, labels, explored, target)["loss_global"]
    mask = (~explored).float()
    onehot = F.one_hot(labels, 10).permute(0, 3, 1, 2).float()
    ch4 = ((F.binary_cross_entropy_with_logits(gl[:, 4], onehot[:, 4], reduction="none") * mask).sum()
           / mask.sum())
    assert weighted.item() == pytest.approx(base.item() + 2.0 * ch4.item(), rel=1e-5)
    zero = torch.zeros(10)
    zero[0] = 1.0
    only0 = _Loss(lambda_area=0.0, class_weights=zero)
    gl2 = gl.clone()
    gl2[:, 1:] += 10.0  # other channels are weighted 0: no effect
    assert torch.equal(only0.compute_loss(gl, tl, labels, explored, target)["loss"],
                       only0.compute_loss(gl2, tl, labels, explored, target)["loss"])


def test_no_supervised_pixel_is_zero_loss_with_grad_not_nan():
    gl, tl, labels, _, target = _inputs(4)
    explored = torch.ones_like(labels, dtype=torch.bool)  # everything explored -> N = 0 in unexplored mode
    loss, gg, tg = _loss_and_grads(_Loss(target_supervision="global_mask"), gl, tl, labels, explored, target)
    assert loss.item() == 0.0 and not torch.isnan(loss)
    assert gg is not None and torch.all(gg == 0) and torch.all(tg == 0)


def test_stable_for_extreme_logits():
    gl, tl, labels, explored, target = _inputs(5)
    out = _Loss().compute_loss(gl * 1e4, tl * 1e4, labels, explored, target)
    assert torch.isfinite(out["loss"])


def test_target_logits_may_be_3d():
    gl, tl, labels, explored, target = _inputs(6)
    a = _Loss().compute_loss(gl, tl, labels, explored, target)["loss"]
    b = _Loss().compute_loss(gl, tl[:, 0], labels, explored, target)["loss"]
    assert torch.equal(a, b)


def test_bad_modes_and_weights():
    with pytest.raises(UserError, match="supervision"):
        _Loss(supervision="explored")
    with pytest.raises(UserError, match="supervision"):
        supervision_mask(torch.zeros(1, 2, 2, dtype=torch.bool), "nope")
    with pytest.raises(UserError, match="class_weights"):
        _Loss(class_weights=[-1.0] * 10)
    with pytest.raises(UserError, match="lambda"):
        _Loss(lambda_global=0.0, lambda_area=0.0)


def test_masked_weighted_bce_counts_pixels_once():
    logits = torch.zeros(1, 10, 2, 2)
    target = torch.zeros(1, 10, 2, 2)
    mask = torch.tensor([[[1.0, 0.0], [0.0, 0.0]]])
    # one supervised pixel, 10 channels each log(2): sum over channels / N=1
    assert masked_weighted_bce(logits, target, mask).item() == pytest.approx(10 * np.log(2))


def test_target_map_is_taught_zero_on_explored_pixels():
    """Default target supervision: every pixel, target Y_q * (1 - E_t); v1 keeps the global mask and Y_q."""
    gl, tl, labels, explored, target = _inputs(7)
    v2 = _Loss()
    _, _, tg = _loss_and_grads(v2, gl, tl, labels, explored, target)
    tg = tg[:, 0]
    # on an explored target pixel the gradient pushes the logit down (target 0):
    # d BCE / d logit = s(x) - 0 > 0
    hit = explored & (target > 0)
    assert hit.any() and torch.all(tg[hit] > 0)
    assert torch.all(tg != 0)  # every pixel is supervised
    # unexplored target pixels keep target 1: the gradient is s(x) - 1 < 0
    miss = ~explored & (target > 0)
    assert torch.all(tg[miss] < 0)
    _, _, tg1 = _loss_and_grads(_Loss(target_supervision="global_mask"), gl, tl, labels, explored, target)
    assert torch.all(tg1[:, 0][explored] == 0)
    with pytest.raises(UserError, match="target_supervision"):
        _Loss(target_supervision="nope")


def test_global_rows_limit_the_global_term():
    gl, tl, labels, explored, target = _inputs(8, b=3)
    full = _Loss().compute_loss(gl[:1], tl[:1], labels[:1], explored[:1], target[:1])
    rows = torch.tensor([True, False, False])
    gl2 = gl.clone()
    gl2[1:] += 100.0  # rows excluded from the global term
    part = _Loss(lambda_area=0.0).compute_loss(gl2, tl, labels, explored, target, global_rows=rows)
    assert part["loss_global"].item() == pytest.approx(full["loss_global"].item(), rel=1e-6)


def test_dice_term_matches_numpy_and_respects_the_mask():
    """lambda_dice adds mean over the six room classes of 1 - (2|P.Y| + 1) / (|P| + |Y| + 1) on the
    masked pixels."""
    gl, tl, labels, explored, target = _inputs(3)
    base = _Loss().compute_loss(gl, tl, labels, explored, target)
    out = _Loss(lambda_dice=0.5).compute_loss(gl, tl, labels, explored, target)
    p = torch.sigmoid(gl).numpy()
    y = F.one_hot(labels, 10).permute(0, 3, 1, 2).numpy().astype(np.float64)
    m = (~explored).numpy()[:, None].astype(np.float64)
    dice = [1 - (2 * (p * y * m)[:, c].sum() + 1) / ((p * m)[:, c].sum() + (y * m)[:, c].sum() + 1)
            for c in range(6)]
    assert abs(out["loss_dice"].item() - np.mean(dice)) < 1e-5
    assert abs(out["loss"].item() - (base["loss"].item() + 0.5 * np.mean(dice))) < 1e-5
    assert base["loss_dice"].item() == 0.0  # off by default (the paper's loss)
    # logits on explored pixels do not move the dice term under `unexplored` supervision
    _, g1, _ = _loss_and_grads(_Loss(lambda_dice=1.0, lambda_area=0.0), gl, tl, labels, explored, target)
    _, g0, _ = _loss_and_grads(_Loss(lambda_area=0.0), gl, tl, labels, explored, target)
    assert torch.all((g1 - g0)[explored.unsqueeze(1).expand_as(g1)] == 0)
    assert (g1 - g0).abs().sum() > 0
    with pytest.raises(UserError, match="lambda_dice"):
        _Loss(lambda_dice=-1.0)


def test_dice_term_is_zero_without_supervised_pixels():
    gl, tl, labels, _, target = _inputs(4)
    everything = torch.ones_like(labels, dtype=torch.bool)
    out = _Loss(lambda_dice=1.0).compute_loss(gl.requires_grad_(True), tl, labels, everything, target)
    assert out["loss_dice"].item() == 0.0
    out["loss"].backward()
    assert torch.isfinite(gl.grad).all()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_label_indexed_terms_equal_the_one_hot_definitions(seed):
    """Same value and gradient as BCE / Dice against onehot(labels), with weights, masks and
    extreme logits."""
    gl, _, labels, explored, _ = _inputs(seed, b=3, h=16, w=14)
    gl = gl * 5
    gl[0, 0, 0, 0], gl[1, 3, 2, 2] = 80.0, -80.0
    mask = (~explored).float()
    onehot = F.one_hot(labels, 10).permute(0, 3, 1, 2)
    weights = torch.rand(10, generator=torch.Generator().manual_seed(seed)) * 3
    cases = [(masked_weighted_bce, masked_weighted_bce_labels, (mask, weights)),
             (masked_weighted_bce, masked_weighted_bce_labels, (mask, None)),
             (masked_soft_dice, masked_soft_dice_labels, (mask, (0, 1, 2, 3, 4, 5))),
             (masked_soft_dice, masked_soft_dice_labels, (mask, (4, 1, 7)))]  # not a contiguous block
    for reference, fast, (m, extra) in cases:
        a_in, b_in = gl.clone().requires_grad_(), gl.clone().requires_grad_()
        a = reference(a_in, onehot, m, extra)
        b = fast(b_in, labels, m, extra)
        (ga,), (gb,) = torch.autograd.grad(a, a_in), torch.autograd.grad(b, b_in)
        assert torch.allclose(a, b, rtol=1e-6, atol=1e-6), (fast.__name__, a.item(), b.item())
        assert torch.allclose(ga, gb, rtol=1e-5, atol=1e-9), fast.__name__
        assert (gb[mask.unsqueeze(1).expand_as(gb) == 0] == 0).all()  # masked pixels: exactly no gradient
    empty = torch.zeros_like(mask)
    x = gl.clone().requires_grad_()
    for fast, extra in ((masked_weighted_bce_labels, weights), (masked_soft_dice_labels, (0, 1, 2, 3, 4, 5))):
        out = fast(x, labels, empty, extra)
        (g,) = torch.autograd.grad(out, x)
        assert out.item() == 0.0 and torch.isfinite(g).all() and (g == 0).all()


@pytest.mark.parametrize("channels_last", [False, True])
@pytest.mark.parametrize("first,count", [(0, 6), (2, 3), (0, 0)])
def test_fused_bce_dice_equals_the_one_hot_definitions(first, count, channels_last):
    """One autograd node for BCE_w + Dice: same values and gradients, exact zeros where the mask is 0,
    for NCHW and channels-last logits (the quick recipe's network hands the loss channels-last ones)."""
    gl, _, labels, explored, _ = _inputs(3, b=3, h=16, w=14)
    gl = gl * 5
    gl[0, 0, 0, 0], gl[1, 3, 2, 2] = 80.0, -80.0
    if channels_last:
        gl = gl.contiguous(memory_format=torch.channels_last)
    mask = (~explored).float()
    onehot = F.one_hot(labels, 10).permute(0, 3, 1, 2)
    weights = torch.rand(10, generator=torch.Generator().manual_seed(1)) * 3
    a_in, b_in = gl.clone().requires_grad_(), gl.clone().requires_grad_()
    assert a_in.is_contiguous(memory_format=torch.channels_last) == channels_last
    bce, dice = masked_bce_dice_labels(a_in, labels, mask, weights, first, count)
    ref_bce = masked_weighted_bce(b_in, onehot, mask, weights)
    ref_dice = (masked_soft_dice(b_in, onehot, mask, tuple(range(first, first + count))) if count
                else 0.0 * ref_bce)
    (bce + 0.7 * dice).backward()
    (ref_bce + 0.7 * ref_dice).backward()
    assert torch.allclose(bce, ref_bce, rtol=1e-6) and torch.allclose(dice, ref_dice, rtol=1e-6, atol=1e-7)
    assert torch.allclose(a_in.grad, b_in.grad, rtol=1e-5, atol=1e-9)
    assert (a_in.grad[mask.unsqueeze(1).expand_as(a_in.grad) == 0] == 0).all()


def test_fused_bce_dice_gradcheck_empty_mask_and_low_precision():
    g = torch.Generator().manual_seed(0)
    x = (torch.randn(2, 10, 5, 4, dtype=torch.float64, generator=g) * 2).requires_grad_()
    labels = torch.randint(0, 10, (2, 5, 4), generator=g)
    mask = (torch.rand(2, 5, 4, generator=g) > 0.3).double()
    w = torch.rand(10, dtype=torch.float64, generator=g)
    assert torch.autograd.gradcheck(lambda t: masked_bce_dice_labels(t, labels, mask, w, 0, 6, smooth=0.5),
                                    (x,))
    empty = torch.zeros(2, 5, 4)
    xe = x.detach().float().requires_grad_()
    bce, dice = masked_bce_dice_labels(xe, labels, empty, w.float(), 0, 6)
    (bce + dice).backward()
    assert bce.item() == 0.0 and dice.item() == 0.0 and (xe.grad == 0).all()
    xb = x.detach().bfloat16().requires_grad_()  # autocast hands the loss bf16 logits; it computes in float32
    bce, dice = masked_bce_dice_labels(xb, labels, mask.float(), w.float(), 0, 6)
    (bce + dice).backward()
    ref_bce, ref_dice = masked_bce_dice_labels(xb.detach().float(), labels, mask.float(), w.float(), 0, 6)
    assert xb.grad.dtype == torch.bfloat16 and bce.dtype == torch.float32
    assert torch.allclose(bce, ref_bce) and torch.allclose(dice, ref_dice)
    with pytest.raises(ValueError, match="dice channels"):
        masked_bce_dice_labels(x, labels, mask, w, 8, 3)


def test_fused_bce_dice_is_the_same_under_autocast():
    """Training calls the loss inside bf16 autocast: no op in it may be cast down (a matrix product
    would be)."""
    g = torch.Generator().manual_seed(2)
    x = (torch.randn(2, 10, 12, 10, generator=g) * 3).contiguous(memory_format=torch.channels_last)
    labels = torch.randint(0, 10, (2, 12, 10), generator=g)
    mask = (torch.rand(2, 12, 10, generator=g) > 0.3).float()
    w = torch.rand(10, generator=g) + 0.5
    results = []
    for autocast in (False, True):
        xi = x.clone().requires_grad_()
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=autocast):
            bce, dice = masked_bce_dice_labels(xi, labels, mask, w, 0, 6)
        (bce + dice).backward()
        results.append((bce, dice, xi.grad))
    (b0, d0, g0), (b1, d1, g1) = results
    assert b0.dtype == b1.dtype == torch.float32
    assert torch.equal(b0, b1) and torch.equal(d0, d1) and torch.equal(g0, g1)


@pytest.mark.parametrize("mode, target_supervision",
                         [("unexplored", "unobserved"), ("observed", "global_mask"), ("all", "unobserved")])
def test_block_loss_is_the_pixel_loss_of_cell_constant_logits(mode, target_supervision):
    """loss_downsample s: for logits constant over each s x s cell, every term and every gradient equals the
    pixel-level loss (the block form only regroups its sums)."""
    g = torch.Generator().manual_seed(3)
    b, s, h, w = 3, 4, 16, 12
    coarse_g = torch.randn(b, 10, h // s, w // s, generator=g) * 3
    coarse_t = torch.randn(b, 1, h // s, w // s, generator=g) * 3
    _, _, labels, explored, target = _inputs(5, b=b, h=h, w=w)
    rows = torch.tensor([True, False, True])
    kw = dict(supervision=mode, target_supervision=target_supervision, lambda_dice=0.7,
              class_weights=torch.linspace(0.5, 2.0, 10))
    results = []
    for loss_downsample in (1, s):
        cg = coarse_g.clone().requires_grad_(True)
        ct = coarse_t.clone().requires_grad_(True)
        up = dict(scale_factor=s, mode="nearest")
        out = _Loss(**kw, loss_downsample=loss_downsample).compute_loss(
            F.interpolate(cg, **up), F.interpolate(ct, **up), labels, explored, target, global_rows=rows)
        out["loss"].backward()
        results.append((out, cg.grad, ct.grad))
    (pixel, pg, pt), (block, bg, bt) = results
    for key in ("loss", "loss_global", "loss_area", "loss_dice"):
        assert block[key].item() == pytest.approx(pixel[key].item(), rel=1e-5, abs=1e-6), key
    torch.testing.assert_close(bg, pg, rtol=1e-4, atol=1e-7)
    torch.testing.assert_close(bt, pt, rtol=1e-4, atol=1e-7)


def test_block_loss_refuses_bad_factors():
    with pytest.raises(UserError, match="loss_downsample"):
        _Loss(loss_downsample=0)
    gl, tl, labels, explored, target = _inputs(0, h=12, w=10)
    with pytest.raises(ValueError, match="not divisible"):
        _Loss(loss_downsample=4).compute_loss(gl, tl, labels, explored, target)


@pytest.mark.parametrize("mode", ["unexplored", "observed", "all"])
@pytest.mark.parametrize("target_supervision", ["unobserved", "global_mask"])
@pytest.mark.parametrize("with_rows", [False, True])
def test_the_cells_loss_from_packed_counts_equals_the_one_from_labels(mode, target_supervision, with_rows):
    """The loss on cells from each cell's pixel counts (`encoding.cell_class_counts` of the packed plane,
    `cell_loss_sums`) is the loss from the labels and the explored mask: every term, bit for bit, and the
    same gradients."""
    from semsight_bench import encoding as enc

    g = torch.Generator().manual_seed(7)
    b, s, h, w = 3, 4, 16, 12
    coarse_g = torch.randn(b, 10, h // s, w // s, generator=g) * 3
    coarse_t = torch.randn(b, 1, h // s, w // s, generator=g) * 3
    _, _, labels, explored, _ = _inputs(11, b=b, h=h, w=w)
    query = torch.tensor([0, 3, 5])
    target = (labels == query.view(-1, 1, 1)).float()
    zeros = np.zeros((h, w), bool)
    counts = torch.from_numpy(np.stack([enc.cell_class_counts(
        enc.pack_state(labels[i].numpy().astype(np.uint8), explored[i].numpy(), zeros, zeros), s)
        for i in range(b)]))
    rows = torch.tensor([True, False, True]) if with_rows else None
    loss = _Loss(supervision=mode, target_supervision=target_supervision, lambda_dice=0.7,
                 class_weights=torch.linspace(0.5, 2.0, 10), loss_downsample=s)
    results = []
    for from_counts in (False, True):
        cg = coarse_g.clone().requires_grad_(True)
        ct = coarse_t.clone().requires_grad_(True)
        if from_counts:
            out = loss.compute_loss(cg, ct, None, None, None, global_rows=rows, cell_counts=counts,
                                    query=query)
        else:
            out = loss.compute_loss(cg, ct, labels, explored, target, global_rows=rows)
        out["loss"].backward()
        results.append((out, cg.grad, ct.grad))
    (ref, rg, rt), (new, ng, nt) = results
    for key in ("loss", "loss_global", "loss_area", "loss_dice", "supervised_px"):
        assert torch.equal(new[key], ref[key]), key
    assert torch.equal(ng, rg) and torch.equal(nt, rt)
