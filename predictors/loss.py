"""Masked, class-weighted BCE: the SemSight paper's loss equation.

L = lambda_global * BCE_w(global_logits, onehot(labels)) + lambda_area * BCE(target_logits, target)
    [+ lambda_dice * Dice(global_logits, onehot(labels))]

The global term covers the pixels that ``supervision`` selects (``unexplored``: SemSight, 1 - E_t;
``observed``: the observed-only baseline, E_t; ``all``). The target term follows the paper's
definition of the target map, "the probability that an *unobserved* pixel belongs to q" (its Fig. 4
fades to zero once a room is observed): with ``target_supervision="unobserved"`` (the default) it
covers every pixel with target Y_q * (1 - E_t), so explored space is taught 0; ``"global_mask"``
(version 1, kept for the ablation) puts it on the global term's mask with target Y_q.

With, for a mask m (B,H,W) in {0,1} and N = sum(m) the number of supervised pixels
(each pixel counted once, not once per channel):

    BCE_w = -(1/N) * sum_c w_c * sum_{b,i,j} m_bij * [y log s(x) + (1-y) log(1-s(x))]_bijc
    BCE   = -(1/N) *             sum_{b,i,j} m_bij * [y log s(x) + (1-y) log(1-s(x))]_bij

so w_c multiplies the c-th channel's summed term and the global term is a sum over the C
channels (as in the paper), not a mean. With N = 0 both terms are an exact 0 that still has a
(zero) gradient, never NaN.

The optional Dice term (``lambda_dice`` > 0; 0 by default, the paper has none) is a soft Dice loss on
the global head's sigmoid probabilities over the same mask, one Dice per room class computed over the
whole batch and averaged over the six room classes. Room mIoU weights every room class equally while
the BCE sum is dominated by the big ones (outside, bedroom, living room); the Dice term gives balcony
and storage the same say as bedroom, which is what the inside mIoU counts.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Literal

import torch
import torch.nn.functional as F
from torch import Tensor

from predictors.fused_loss import masked_bce_dice_labels
from semsight_bench.errors import UserError
from semsight_bench.semantics import NUM_CLASSES, ROOM_CLASSES

# compute_loss hands the Dice term the room classes as one channel block (predictors.fused_loss)
assert ROOM_CLASSES == tuple(range(ROOM_CLASSES[0], ROOM_CLASSES[0] + len(ROOM_CLASSES))), ROOM_CLASSES

Supervision = Literal["unexplored", "observed", "all"]
SUPERVISION_MODES: tuple[str, ...] = ("unexplored", "observed", "all")
TargetSupervision = Literal["unobserved", "global_mask"]
TARGET_SUPERVISION_MODES: tuple[str, ...] = ("unobserved", "global_mask")


def supervision_mask(explored: Tensor, mode: str) -> Tensor:
    """Float (B,H,W) mask of the pixels that the loss supervises in ``mode``."""
    if mode == "unexplored":
        return (~explored.bool()).float()
    if mode == "observed":
        return explored.bool().float()
    if mode == "all":
        return torch.ones_like(explored, dtype=torch.float32)
    raise UserError(f"supervision: unknown mode {mode!r}; expected one of {', '.join(SUPERVISION_MODES)}")


def masked_weighted_bce(logits: Tensor, target: Tensor, mask: Tensor,
                        weights: Tensor | None = None) -> Tensor:
    """sum_c w_c sum_pixels mask * BCE(logits, target) / max(N, 1) for (B,C,H,W) logits/targets.

    ``mask`` is (B,H,W); N = mask.sum(). Computed with ``binary_cross_entropy_with_logits`` in float32
    (numerically stable for any logit), then masked, so masked-out logits get exactly zero gradient.
    """
    per = F.binary_cross_entropy_with_logits(logits.float(), target.float(), reduction="none")
    if weights is not None:
        per = per * weights.to(per.dtype).view(1, -1, 1, 1)
    per = per.sum(dim=1) * mask  # (B,H,W); masked pixels contribute exactly 0 (and 0 gradient)
    return per.sum() / mask.sum().clamp_min(1.0)


def masked_soft_dice(logits: Tensor, target: Tensor, mask: Tensor, channels: Sequence[int],
                     smooth: float = 1.0) -> Tensor:
    """Mean over ``channels`` of 1 - (2 sum m p y + s) / (sum m p + sum m y + s), pooled over the batch.

    logits/target (B,C,H,W), mask (B,H,W); p = sigmoid(logits) in float32. A channel absent from the
    masked target only penalises its predicted mass; with an empty mask the loss is 0 (with a gradient).
    """
    idx = torch.as_tensor(list(channels), device=logits.device, dtype=torch.long)
    p = torch.sigmoid(logits.float().index_select(1, idx))
    y = target.float().index_select(1, idx)
    m = mask.to(p.dtype).unsqueeze(1)
    inter = (p * y * m).sum(dim=(0, 2, 3))
    denom = (p * m).sum(dim=(0, 2, 3)) + (y * m).sum(dim=(0, 2, 3))
    dice = 1.0 - (2.0 * inter + smooth) / (denom + smooth)
    return dice.mean() * (mask.sum() > 0).to(p.dtype)


def masked_weighted_bce_labels(logits: Tensor, labels: Tensor, mask: Tensor,
                               weights: Tensor | None = None) -> Tensor:
    """`masked_weighted_bce` against ``onehot(labels)``, without building the one-hot target.

    With y one-hot, sum_c w_c BCE(x_c, y_c) = sum_c w_c softplus(x_c) - w_l x_l (l the pixel's label), so the
    per-pixel sum is one softplus pass, a weighted channel sum and a gather: the same value and gradient
    (w_c (sigmoid(x_c) - y_c)) in a fraction of the memory traffic of the one-hot form
    (benchmarks/bench_loss.py). logits (B,C,H,W), labels (B,H,W) integer in [0, C), mask (B,H,W).
    """
    x = logits.float()
    w = torch.ones(x.shape[1], dtype=x.dtype, device=x.device) if weights is None else weights.to(x)
    lab = labels.long().unsqueeze(1)
    per = (F.softplus(x) * w.view(1, -1, 1, 1)).sum(dim=1) - (w[lab] * x.gather(1, lab)).squeeze(1)
    per = per * mask
    return per.sum() / mask.sum().clamp_min(1.0)


def masked_soft_dice_labels(logits: Tensor, labels: Tensor, mask: Tensor, channels: Sequence[int],
                            smooth: float = 1.0) -> Tensor:
    """`masked_soft_dice` against ``onehot(labels)``: the intersection sums each masked pixel's probability of
    its own class, per class (a gather and a ``scatter_add``); sum m y is a per-class pixel count."""
    chans = [int(c) for c in channels]
    k = len(chans)
    x = logits.float()
    if chans == list(range(chans[0], chans[0] + k)):  # a contiguous block (the room classes): a view, no copy
        x = x.narrow(1, chans[0], k)
    else:
        x = x.index_select(1, torch.as_tensor(chans, device=x.device, dtype=torch.long))
    p = torch.sigmoid(x)  # (B,k,H,W)
    m = mask.to(p.dtype)
    slot = torch.full((logits.shape[1],), k, dtype=torch.long, device=logits.device)
    slot[chans] = torch.arange(k, device=logits.device)
    pos = slot[labels.long()]  # the pixel's class's position in ``channels``; k = none of them
    own = p.gather(1, pos.clamp_max(k - 1).unsqueeze(1)).squeeze(1)  # (B,H,W)
    flat = pos.reshape(-1)
    inter = p.new_zeros(k + 1).scatter_add(0, flat, (own * m).reshape(-1))[:k]
    count = torch.bincount(flat, weights=m.reshape(-1), minlength=k + 1)[:k].to(p.dtype)
    denom = (p * m.unsqueeze(1)).sum(dim=(0, 2, 3)) + count
    dice = 1.0 - (2.0 * inter + smooth) / (denom + smooth)
    return dice.mean() * (mask.sum() > 0).to(p.dtype)


def block_class_counts(labels: Tensor, mask: Tensor, block: int, num_classes: int) -> Tensor:
    """(B,C,H/s,W/s) float32: per ``block`` x ``block`` cell and class, the summed ``mask`` of the pixels with
    that label (one ``bincount``, no one-hot). Summed over C it is the cell's supervised-pixel count."""
    b, h, w = labels.shape
    s = int(block)
    hb, wb = h // s, w // s
    dev = labels.device
    rows, cols = torch.arange(h, device=dev) // s, torch.arange(w, device=dev) // s
    cell = rows.view(-1, 1) * wb + cols.view(1, -1)
    cell = cell.unsqueeze(0) + (torch.arange(b, device=dev) * (hb * wb)).view(-1, 1, 1)
    idx = (cell * num_classes + labels.long()).reshape(-1)
    counts = torch.bincount(idx, weights=mask.reshape(-1).float(), minlength=b * hb * wb * num_classes)
    return counts.to(torch.float32).view(b, hb, wb, num_classes).permute(0, 3, 1, 2)


def cell_loss_sums(cell_counts: Tensor, query: Tensor, supervision: str, target_supervision: str,
                   global_rows: Tensor | None = None) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """What `MaskedLossMixin.compute_loss` reads of the labels on s x s cells, from the cells' pixel counts
    (B,2,C,h,w) by explored bit (0: unexplored, 1: explored) and label
    (`semsight_bench.encoding.cell_class_counts`): the global mask's class counts (B,C,h,w) (what
    `block_class_counts` gives), the target term's cell sums of mask * target and of mask (B,h,w) (what
    `block_sum` gives) and the supervised pixel count. Sums of small integers: the same values, bit for
    bit."""
    unexplored, explored = cell_counts[:, 0], cell_counts[:, 1]
    counts = {"unexplored": unexplored, "observed": explored, "all": unexplored + explored}[supervision]
    supervised = counts.sum()
    rows = torch.arange(query.shape[0], device=query.device)
    if target_supervision == "unobserved":  # target Y_q on unexplored pixels, over every pixel
        t_sum, t_mask = unexplored[rows, query.long()], cell_counts.sum(dim=(1, 2))
    else:
        t_sum, t_mask = counts[rows, query.long()], counts.sum(dim=1)
    if global_rows is not None:
        counts = counts * global_rows.to(counts.dtype).view(-1, 1, 1, 1)
    return counts, t_sum, t_mask, supervised


def block_sum(values: Tensor, block: int) -> Tensor:
    """(B,H,W) -> (B,H/s,W/s): the sum over each ``block`` x ``block`` cell."""
    return F.avg_pool2d(values.float().unsqueeze(1), int(block)).squeeze(1) * float(block * block)


def cell_logits(logits: Tensor, size: tuple[int, int], block: int) -> Tensor:
    """float32 NCHW logits per ``block`` x ``block`` cell of a ``size`` label map: full-size logits averaged
    over each cell, or logits that a net already produced at the cells' size."""
    x = logits.float()
    cells = (size[0] // block, size[1] // block)
    if tuple(x.shape[-2:]) == tuple(size):
        x = F.avg_pool2d(x, block)
    elif tuple(x.shape[-2:]) != cells:
        raise ValueError(f"loss_downsample {block}: logits of size {tuple(x.shape[-2:])} fit neither the "
                         f"labels {tuple(size)} nor their cells {cells}")
    return x.contiguous()


def block_bce_dice(logits: Tensor, counts: Tensor, weights: Tensor | None = None, dice_first: int = 0,
                   dice_count: int = 0, smooth: float = 1.0) -> tuple[Tensor, Tensor]:
    """The global BCE_w and Dice terms for logits constant over each cell, from the cells' class counts.

    logits (B,C,h,w) (one per cell), counts (B,C,h,w) from `block_class_counts`. With a pixel's logits equal
    to its cell's, sum_pixels m [sum_c w_c softplus(x_c) - w_l x_l] = sum_cells [M sum_c w_c softplus(x_c) -
    sum_c w_c x_c Y_c] (M = sum_c Y_c), and the Dice sums are sum p_c Y_c and sum M p_c + sum Y_c: exactly
    `masked_weighted_bce_labels` and `masked_soft_dice_labels` of the pixel-level logits, at 1/s^2 of
    their pixels (tested against them).
    """
    x = logits.float()
    w = torch.ones(x.shape[1], dtype=x.dtype, device=x.device) if weights is None else weights.to(x)
    w = w.view(1, -1, 1, 1)
    m = counts.sum(dim=1)  # (B,h,w) supervised pixels per cell
    n = m.sum()
    per = m * (F.softplus(x) * w).sum(dim=1) - (x * counts * w).sum(dim=1)
    bce = per.sum() / n.clamp_min(1.0)
    if dice_count == 0:
        return bce, bce.new_zeros(())
    p = torch.sigmoid(x.narrow(1, dice_first, dice_count))
    y = counts.narrow(1, dice_first, dice_count)
    inter = (p * y).sum(dim=(0, 2, 3))
    denom = (p * m.unsqueeze(1)).sum(dim=(0, 2, 3)) + y.sum(dim=(0, 2, 3))
    dice = 1.0 - (2.0 * inter + smooth) / (denom + smooth)
    return bce, dice.mean() * (n > 0).to(p.dtype)


def block_bce(logits: Tensor, target_sum: Tensor, mask_sum: Tensor) -> Tensor:
    """`masked_weighted_bce` of one channel for logits constant over each cell: logits (B,1,h,w), the cells'
    sums of mask * target and of mask (B,h,w)."""
    x = logits.float().squeeze(1)
    per = mask_sum * F.softplus(x) - x * target_sum
    return per.sum() / mask_sum.sum().clamp_min(1.0)


def _as_weights(class_weights: Sequence[float] | Tensor | None) -> Tensor:
    if class_weights is None:
        return torch.ones(NUM_CLASSES, dtype=torch.float32)
    w = torch.as_tensor(class_weights, dtype=torch.float32).detach().clone().flatten()
    if w.numel() != NUM_CLASSES:
        raise UserError(f"class_weights: expected {NUM_CLASSES} values, got {w.numel()}")
    if not torch.isfinite(w).all() or (w < 0).any():
        raise UserError(f"class_weights: values must be finite and >= 0, got {w.tolist()}")
    return w


class MaskedLossMixin:
    """Adds the masked multi-task loss to a ``torch.nn.Module`` (call ``_init_loss`` in ``__init__``).

    ``class_weights`` is a (C,) buffer (so checkpoints carry it); by default the CLI links it from
    the datamodule's ``class_weights``; ``None`` means all ones.
    """

    supervision: str
    target_supervision: str
    lambda_global: float
    lambda_area: float
    lambda_dice: float
    class_weights: Tensor

    def _init_loss(self, supervision: str = "unexplored", lambda_global: float = 1.0,
                   lambda_area: float = 1.0, class_weights: Sequence[float] | Tensor | None = None,
                   target_supervision: str = "unobserved", lambda_dice: float = 0.0,
                   loss_downsample: int = 1) -> None:
        for name, mode, modes in (("supervision", supervision, SUPERVISION_MODES),
                                  ("target_supervision", target_supervision, TARGET_SUPERVISION_MODES)):
            if mode not in modes:
                raise UserError(f"{name}: unknown mode {mode!r}; expected one of {', '.join(modes)}")
        self.target_supervision = target_supervision
        for name, value in (("lambda_global", lambda_global), ("lambda_area", lambda_area),
                            ("lambda_dice", lambda_dice)):
            if not (float(value) >= 0.0) or float(value) == float("inf"):
                raise UserError(f"{name}: must be a finite number >= 0, got {value}")
        if float(lambda_global) == 0.0 and float(lambda_area) == 0.0:
            raise UserError("lambda_global, lambda_area: at least one must be > 0")
        self.supervision = supervision
        self.lambda_global = float(lambda_global)
        self.lambda_area = float(lambda_area)
        self.lambda_dice = float(lambda_dice)
        ds = loss_downsample
        if isinstance(ds, bool) or not isinstance(ds, (int, float)) or ds < 1 or int(ds) != ds:
            raise UserError(f"loss_downsample: must be an integer >= 1, got {loss_downsample!r}")
        self.loss_downsample = int(loss_downsample)
        self.register_buffer("class_weights", _as_weights(class_weights))  # type: ignore[attr-defined]

    def compute_loss(
        self, global_logits: Tensor, target_logits: Tensor, labels: Tensor | None, explored: Tensor | None,
        target: Tensor | None, global_rows: Tensor | None = None,
        bce_dice: Callable[..., tuple[Tensor, Tensor]] = masked_bce_dice_labels,
        cell_counts: Tensor | None = None, query: Tensor | None = None,
    ) -> dict[str, Tensor]:
        """Loss terms for one batch: ``{"loss", "loss_global", "loss_area", "loss_dice", "supervised_px"}``.

        global_logits (B,C,H,W), target_logits (B,1,H,W) or (B,H,W), labels (B,H,W) long,
        explored (B,H,W) bool, target (B,H,W) float (Y_q). ``global_rows`` (B,) bool, when given, limits
        the global term to those rows (several queries of one sample share one global map). ``bce_dice``
        computes the global BCE and Dice terms (`predictors.kernels`: the fused node or autograd's).
        Under ``loss_downsample`` s > 1, ``cell_counts`` (B,2,C,H/s,W/s) and ``query`` (B,) may stand for
        labels, explored and target (`cell_loss_sums`: the same loss, bit for bit).
        """
        dice_count = len(ROOM_CLASSES) if self.lambda_dice > 0.0 else 0
        t_logits = target_logits if target_logits.dim() == 4 else target_logits.unsqueeze(1)
        if cell_counts is not None and query is not None and self.loss_downsample > 1:
            return self._cell_counts_loss(global_logits, t_logits, dice_count, cell_counts, query,
                                          global_rows)
        mask = supervision_mask(explored, self.supervision)
        g_mask = mask if global_rows is None else mask * global_rows.to(mask.dtype).view(-1, 1, 1)
        if self.target_supervision == "unobserved":
            t_mask = torch.ones_like(mask)
            t_target = target * (~explored.bool()).to(target.dtype)
        else:
            t_mask, t_target = mask, target
        s = self.loss_downsample
        if s > 1:
            if labels.shape[-1] % s or labels.shape[-2] % s:
                raise ValueError(f"loss_downsample {s}: the labels' size {tuple(labels.shape[-2:])} is not "
                                 f"divisible by it")
            counts = block_class_counts(labels, g_mask, s, global_logits.shape[1])
            size = labels.shape[-2:]
            loss_global, loss_dice = block_bce_dice(cell_logits(global_logits, size, s), counts,
                                                    self.class_weights, ROOM_CLASSES[0], dice_count)
            loss_area = block_bce(cell_logits(t_logits, size, s), block_sum(t_mask * t_target, s),
                                  block_sum(t_mask, s))
        else:
            loss_global, loss_dice = bce_dice(global_logits, labels, g_mask, self.class_weights,
                                              ROOM_CLASSES[0], dice_count)
            loss_area = masked_weighted_bce(t_logits, t_target.unsqueeze(1), t_mask)
        return self._total(loss_global, loss_area, loss_dice, mask.sum())

    def _cell_counts_loss(self, global_logits: Tensor, t_logits: Tensor, dice_count: int, cell_counts: Tensor,
                          query: Tensor, global_rows: Tensor | None) -> dict[str, Tensor]:
        """`compute_loss` on s x s cells from the cells' pixel counts (`cell_loss_sums`); ``t_logits``
        (B,1,H,W) and ``dice_count`` as `compute_loss` derives them."""
        s = self.loss_downsample
        counts, t_sum, t_mask, supervised = cell_loss_sums(cell_counts, query, self.supervision,
                                                           self.target_supervision, global_rows)
        size = (cell_counts.shape[-2] * s, cell_counts.shape[-1] * s)
        loss_global, loss_dice = block_bce_dice(cell_logits(global_logits, size, s), counts,
                                                self.class_weights, ROOM_CLASSES[0], dice_count)
        loss_area = block_bce(cell_logits(t_logits, size, s), t_sum, t_mask)
        return self._total(loss_global, loss_area, loss_dice, supervised)

    def _total(self, loss_global: Tensor, loss_area: Tensor, loss_dice: Tensor,
               supervised: Tensor) -> dict[str, Tensor]:
        loss = self.lambda_global * loss_global + self.lambda_area * loss_area
        if self.lambda_dice > 0.0:
            loss = loss + self.lambda_dice * loss_dice
        return {"loss": loss, "loss_global": loss_global, "loss_area": loss_area, "loss_dice": loss_dice,
                "supervised_px": supervised}
