"""Speed of the training loss, forward + backward on a quick-recipe batch (8 x 10 x 256 x 256 logits): the
label-indexed global BCE and Dice terms against their one-hot definitions (`masked_weighted_bce` /
`masked_soft_dice` on ``onehot(labels)``, the naive form); the fused BCE + Dice node
(`predictors.fused_loss`, what `MaskedLossMixin` uses) against the two label-indexed terms differentiated
by autograd; and the whole `compute_loss` against the one-hot form, in float32 and with the bfloat16
logits that ``precision: bf16-mixed`` hands it. Every fast form is first checked to agree (value and
gradient) with its reference.

    python benchmarks/bench_loss.py [--batch 8] [--size 256] [--repeats 10] [--threads 2]
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import torch
import torch.nn.functional as F

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from predictors import fused_loss as FL  # noqa: E402
from predictors import loss as L  # noqa: E402
from semsight_bench.semantics import NUM_CLASSES, ROOM_CLASSES  # noqa: E402


def _reference_loss(mixin: L.MaskedLossMixin, g, t, labels, explored, target) -> torch.Tensor:
    """compute_loss as it was written before the label-indexed terms: one-hot targets throughout."""
    mask = L.supervision_mask(explored, mixin.supervision)
    onehot = F.one_hot(labels.long(), g.shape[1]).permute(0, 3, 1, 2)
    loss = mixin.lambda_global * L.masked_weighted_bce(g, onehot, mask, mixin.class_weights)
    t_target = target * (~explored.bool()).to(target.dtype)
    loss = loss + mixin.lambda_area * L.masked_weighted_bce(t, t_target.unsqueeze(1), torch.ones_like(mask))
    return loss + mixin.lambda_dice * L.masked_soft_dice(g, onehot, mask, ROOM_CLASSES)


class _Loss(L.MaskedLossMixin, torch.nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self._init_loss(lambda_dice=1.0, class_weights=torch.linspace(0.5, 2.0, NUM_CLASSES).tolist())


def _ms(fn, x: torch.Tensor, repeats: int) -> float:
    """Best-of-three mean ms of forward + backward of ``fn(x)``."""
    for _ in range(2):
        fn(x).backward()
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(repeats):
            fn(x).backward()
        best = min(best, (time.perf_counter() - t0) / repeats * 1000)
    return best


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    gen = torch.Generator().manual_seed(0)
    b, s = args.batch, args.size
    g = (torch.randn(b, NUM_CLASSES, s, s, generator=gen) * 3).requires_grad_()
    t = (torch.randn(b, 1, s, s, generator=gen) * 3).requires_grad_()
    labels = torch.randint(0, NUM_CLASSES, (b, s, s), generator=gen)
    explored = torch.rand(b, s, s, generator=gen) < 0.3
    target = (labels == 2).float()
    mask = (~explored).float()
    onehot = F.one_hot(labels, NUM_CLASSES).permute(0, 3, 1, 2)
    mixin = _Loss()
    w = mixin.class_weights

    # agreement first: a faster loss that computes something else is no result
    for ref, fast, extra in ((L.masked_weighted_bce, L.masked_weighted_bce_labels, w),
                             (L.masked_soft_dice, L.masked_soft_dice_labels, ROOM_CLASSES)):
        a, ga = _value_grad(lambda x, ref=ref, extra=extra: ref(x, onehot, mask, extra), g)
        c, gc = _value_grad(lambda x, fast=fast, extra=extra: fast(x, labels, mask, extra), g)
        if not (torch.allclose(a, c, rtol=1e-5, atol=1e-6) and torch.allclose(ga, gc, rtol=1e-4, atol=1e-9)):
            raise SystemExit(f"{fast.__name__} disagrees with {ref.__name__}: {a.item()} vs {c.item()}")
    full_ref = _reference_loss(mixin, g, t, labels, explored, target)
    full = mixin.compute_loss(g, t, labels, explored, target)["loss"]
    if not torch.allclose(full_ref, full, rtol=1e-5):
        raise SystemExit(f"compute_loss disagrees with the one-hot reference: {full.item()} vs {full_ref.item()}")

    def autograd_pair(x):
        return L.masked_weighted_bce_labels(x, labels, mask, w) + L.masked_soft_dice_labels(x, labels, mask, ROOM_CLASSES)

    def fused_pair(x):
        bce, dice = FL.masked_bce_dice_labels(x, labels, mask, w, ROOM_CLASSES[0], len(ROOM_CLASSES))
        return bce + dice

    a, ga = _value_grad(autograd_pair, g)
    c, gc = _value_grad(fused_pair, g)
    if not (torch.allclose(a, c, rtol=1e-5, atol=1e-6) and torch.allclose(ga, gc, rtol=1e-4, atol=1e-9)):
        raise SystemExit(f"the fused BCE + Dice disagrees with the autograd form: {c.item()} vs {a.item()}")
    g16 = g.detach().bfloat16().requires_grad_()

    def onehot_of():
        return F.one_hot(labels, NUM_CLASSES).permute(0, 3, 1, 2)

    rows = [
        ("global BCE (10 classes, weighted)",
         _ms(lambda x: L.masked_weighted_bce_labels(x, labels, mask, w), g, args.repeats),
         "one-hot", _ms(lambda x: L.masked_weighted_bce(x, onehot_of(), mask, w), g, args.repeats)),
        ("soft Dice (6 room classes)",
         _ms(lambda x: L.masked_soft_dice_labels(x, labels, mask, ROOM_CLASSES), g, args.repeats),
         "one-hot", _ms(lambda x: L.masked_soft_dice(x, onehot_of(), mask, ROOM_CLASSES), g, args.repeats)),
        ("BCE + Dice, one fused node",
         _ms(fused_pair, g, args.repeats), "autograd", _ms(autograd_pair, g, args.repeats)),
        ("BCE + Dice, fused, bf16 logits",
         _ms(fused_pair, g16, args.repeats), "autograd", _ms(autograd_pair, g16, args.repeats)),
        ("compute_loss (global + target + Dice)",
         _ms(lambda x: mixin.compute_loss(x, t, labels, explored, target)["loss"], g, args.repeats),
         "one-hot", _ms(lambda x: _reference_loss(mixin, x, t, labels, explored, target), g, args.repeats)),
        ("compute_loss, bf16 logits",
         _ms(lambda x: mixin.compute_loss(x, t, labels, explored, target)["loss"], g16, args.repeats),
         "one-hot", _ms(lambda x: _reference_loss(mixin, x, t, labels, explored, target), g16, args.repeats)),
    ]
    print(f"loss forward + backward, logits {b}x{NUM_CLASSES}x{s}x{s}, {args.threads} threads, torch "
          f"{torch.__version__}, {platform.machine()} {platform.system()}; best of 3 x {args.repeats}")
    print(f"{'term':<40}{'this ms':>10}{'baseline':>10}{'baseline ms':>13}{'speed-up':>10}")
    for name, fast_ms, base_name, ref_ms in rows:
        print(f"{name:<40}{fast_ms:>10.1f}{base_name:>10}{ref_ms:>13.1f}{ref_ms / fast_ms:>9.2f}x")
    return 0


def _value_grad(fn, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    leaf = x.detach().clone().requires_grad_()
    out = fn(leaf)
    (grad,) = torch.autograd.grad(out, leaf)
    return out.detach(), grad


if __name__ == "__main__":
    raise SystemExit(main())
