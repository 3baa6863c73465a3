"""The global BCE and the soft Dice term of ``predictors.loss`` as one autograd function.

Autograd differentiates `masked_weighted_bce_labels` and `masked_soft_dice_labels` op by op: it keeps
every intermediate (B,C,H,W) tensor, recomputes the sigmoid inside ``softplus``'s backward and walks
each elementwise op back separately. Both gradients have short closed forms in p = sigmoid(x):

    d BCE_w / d x_c  = m w_c (p_c - y_c) / N
    d Dice  / d x_k  = (1/K) m p_k (1 - p_k) [(2 I_k + s) / D_k^2 - 2 y_k / D_k]   (room class k)

with I_k = sum m p_k y_k, D_k = sum m p_k + sum m y_k + s. `masked_bce_dice_labels` computes p once,
keeps only p, and writes the gradient in a few passes. The values are the same sums as the two
op-by-op functions (tests compare value and gradient with the one-hot definitions); the speed-up is
measured by ``benchmarks/bench_loss.py``.
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor


def _work_dtype(t: Tensor) -> torch.dtype:
    """float64 stays float64 (gradcheck); everything else (bf16/fp16 under autocast, fp32) runs in float32."""
    return torch.float64 if t.dtype == torch.float64 else torch.float32


class _BceDiceLabels(torch.autograd.Function):
    """(logits, labels, mask, weights, first, count, smooth) -> (BCE_w, Dice); ``count`` = 0 skips Dice."""

    @staticmethod
    def forward(ctx: Any, logits: Tensor, labels: Tensor, mask: Tensor, weights: Tensor,  # type: ignore[override]
                first: int, count: int, smooth: float) -> tuple[Tensor, Tensor]:
        dtype = _work_dtype(logits)
        # channels-last logits (the quick recipe's) are read once into NCHW: every later pass, and above all
        # the sums over the channel dimension, runs several times faster on the contiguous layout
        x = logits.to(dtype=dtype, memory_format=torch.contiguous_format)
        m = mask.to(dtype)
        w = weights.to(dtype)
        lab = labels.long().unsqueeze(1)  # (B,1,H,W)
        n = m.sum()
        n_safe = n.clamp_min(1.0)
        p = torch.sigmoid(x)
        w_own = w[lab]  # (B,1,H,W): each pixel's own-class weight
        # elementwise ops and reductions only: a matrix product here would run in bf16 under autocast
        per = F.softplus(x).mul_(w.view(1, -1, 1, 1)).sum(dim=1) - (w_own * x.gather(1, lab)).squeeze(1)
        bce = (per * m).sum() / n_safe
        dice = bce.new_zeros(())
        a_k = b_k = pos = None
        if count > 0:
            pr = p.narrow(1, first, count)  # (B,K,H,W), a view
            pos = lab.squeeze(1) - first  # the pixel's slot in the block; K: its class is not in the block
            pos = torch.where((pos >= 0) & (pos < count), pos, torch.full_like(pos, count))
            own = pr.gather(1, pos.clamp_max(count - 1).unsqueeze(1)).squeeze(1) * m  # masked p of own class
            flat = pos.reshape(-1)
            inter = own.new_zeros(count + 1).scatter_add_(0, flat, own.reshape(-1))[:count]
            y_sum = torch.bincount(flat, weights=m.reshape(-1), minlength=count + 1)[:count].to(dtype)
            d_k = (pr * m.unsqueeze(1)).sum(dim=(0, 2, 3)) + y_sum + smooth
            ratio = (2.0 * inter + smooth) / d_k
            dice = (1.0 - ratio).mean() * (n > 0).to(dtype)
            a_k = ratio / d_k  # (2 I + s) / D^2
            b_k = 2.0 / d_k
        ctx.save_for_backward(p, lab, m, w, w_own, n_safe, (n > 0).to(dtype),
                              *((a_k, b_k, pos) if count > 0 else ()))
        ctx.first, ctx.count, ctx.in_dtype = first, count, logits.dtype
        return bce, dice

    @staticmethod
    def backward(ctx: Any, grad_bce: Tensor, grad_dice: Tensor) -> tuple[Tensor | None, ...]:  # type: ignore[override]
        p, lab, m, w, w_own, n_safe, nonempty, *dice_saved = ctx.saved_tensors
        mb = (m * (grad_bce.to(p.dtype) / n_safe)).unsqueeze(1)  # (B,1,H,W)
        grad = p * w.view(1, -1, 1, 1)
        grad.mul_(mb)
        grad.scatter_add_(1, lab, -(w_own * mb))  # the -w_l y_l term at each pixel's own class
        if ctx.count > 0:
            a_k, b_k, pos = dice_saved
            k, first = ctx.count, ctx.first
            md = (m * (grad_dice.to(p.dtype) * nonempty / k)).unsqueeze(1)
            pr = p.narrow(1, first, k)
            slot = pos.clamp_max(k - 1).unsqueeze(1)
            p_own = pr.gather(1, slot)
            q_own = p_own - p_own * p_own  # p (1 - p) of the pixel's own class, before q is scaled in place
            q = torch.addcmul(pr, pr, pr, value=-1.0).mul_(md)  # m' p (1 - p)
            gr = grad.narrow(1, first, k)
            gr.addcmul_(q, a_k.view(1, -1, 1, 1))
            is_room = (pos < k).unsqueeze(1).to(p.dtype)
            gr.scatter_add_(1, slot, -(b_k[slot] * q_own * md * is_room))
        return grad.to(ctx.in_dtype), None, None, None, None, None, None


def masked_bce_dice_labels(logits: Tensor, labels: Tensor, mask: Tensor, weights: Tensor | None = None,
                           dice_first: int = 0, dice_count: int = 0,
                           smooth: float = 1.0) -> tuple[Tensor, Tensor]:
    """(`masked_weighted_bce_labels`, `masked_soft_dice_labels` over channels ``dice_first`` ..
    ``dice_first + dice_count - 1``) in one autograd node; ``dice_count`` 0 returns Dice = 0 (no cost).

    logits (B,C,H,W) of any float dtype (computed in float32, float64 kept), labels (B,H,W) integer in
    [0, C), mask (B,H,W). The gradient is returned in the logits' dtype.
    """
    c = logits.shape[1]
    if not (0 <= dice_count and 0 <= dice_first and dice_first + dice_count <= c):
        raise ValueError(f"dice channels {dice_first}..{dice_first + dice_count - 1} outside 0..{c - 1}")
    w = torch.ones(c, dtype=_work_dtype(logits), device=logits.device) if weights is None else weights
    return _BceDiceLabels.apply(logits, labels, mask, w, int(dice_first), int(dice_count), float(smooth))
