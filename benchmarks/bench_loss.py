"""Speed of the training loss, forward + backward on a quick-recipe batch (8 x 10 x 256 x 256 logits): the
label-indexed global BCE and Dice terms against their one-hot definitions (`masked_weighted_bce` /
`masked_soft_dice` on ``onehot(labels)``, the naive form); the fused BCE + Dice node
(`predictors.fused_loss`, what `MaskedLossMixin` uses) against the two label-indexed terms differentiated
by autograd (`predictors.kernels.autograd_bce_dice_labels`); and the whole `compute_loss` against the
one-hot form, in float32 and with the bfloat16 logits that ``precision: bf16-mixed`` hands it. Every fast
form is first checked to agree (value and gradient) with its reference; each row is the median of
``--repeats`` timed calls after two warm-up ones.

    python benchmarks/bench_loss.py [--batch 8] [--size 256] [--repeats 10] [--threads 2]
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

import torch
import torch.nn.functional as F
from harness import Table, check_agreement, header, set_threads, time_call

from predictors import loss as L
from predictors.fused_loss import masked_bce_dice_labels
from predictors.kernels import autograd_bce_dice_labels
from semsight_bench.semantics import NUM_CLASSES, ROOM_CLASSES


def onehot_loss(mixin: L.MaskedLossMixin, g, t, labels, explored, target) -> torch.Tensor:
    """compute_loss written with one-hot targets throughout (the naive form of the label-indexed terms)."""
    mask = L.supervision_mask(explored, mixin.supervision)
    onehot = F.one_hot(labels.long(), g.shape[1]).permute(0, 3, 1, 2)
    loss = mixin.lambda_global * L.masked_weighted_bce(g, onehot, mask, mixin.class_weights)
    t_target = target * (~explored.bool()).to(target.dtype)
    loss = loss + mixin.lambda_area * L.masked_weighted_bce(t, t_target.unsqueeze(1), torch.ones_like(mask))
    return loss + mixin.lambda_dice * L.masked_soft_dice(g, onehot, mask, ROOM_CLASSES)


class WeightedLoss(L.MaskedLossMixin, torch.nn.Module):
    """The mixin with the Dice term on and class weights 0.5-2, as a trained predictor carries it."""

    def __init__(self) -> None:
        super().__init__()
        self._init_loss(lambda_dice=1.0, class_weights=torch.linspace(0.5, 2.0, NUM_CLASSES).tolist())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--repeats", type=int, default=10, help="timed calls per row (the median is shown)")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args(argv)
    set_threads(args.threads)
    gen = torch.Generator().manual_seed(0)
    b, s = args.batch, args.size
    g = (torch.randn(b, NUM_CLASSES, s, s, generator=gen) * 3).requires_grad_()
    t = (torch.randn(b, 1, s, s, generator=gen) * 3).requires_grad_()
    labels = torch.randint(0, NUM_CLASSES, (b, s, s), generator=gen)
    explored = torch.rand(b, s, s, generator=gen) < 0.3
    target = (labels == 2).float()
    mask = (~explored).float()
    mixin = WeightedLoss()
    w, dice = mixin.class_weights, (ROOM_CLASSES[0], len(ROOM_CLASSES))

    def onehot() -> torch.Tensor:
        return F.one_hot(labels, NUM_CLASSES).permute(0, 3, 1, 2)

    # (name, fast form, its baseline's name, the baseline): each a function of the logits
    pairs: list[tuple[str, Callable, str, Callable]] = [
        ("global BCE (10 classes, weighted), label-indexed",
         lambda x: L.masked_weighted_bce_labels(x, labels, mask, w),
         "global BCE, one-hot", lambda x: L.masked_weighted_bce(x, onehot(), mask, w)),
        ("soft Dice (6 room classes), label-indexed",
         lambda x: L.masked_soft_dice_labels(x, labels, mask, ROOM_CLASSES),
         "soft Dice, one-hot", lambda x: L.masked_soft_dice(x, onehot(), mask, ROOM_CLASSES)),
        ("BCE + Dice, one fused node", lambda x: sum(masked_bce_dice_labels(x, labels, mask, w, *dice)),
         "BCE + Dice, autograd", lambda x: sum(autograd_bce_dice_labels(x, labels, mask, w, *dice))),
        ("compute_loss (global + target + Dice)",
         lambda x: mixin.compute_loss(x, t, labels, explored, target)["loss"],
         "compute_loss, one-hot", lambda x: onehot_loss(mixin, x, t, labels, explored, target)),
    ]
    for name, fast, base_name, base in pairs:  # agreement first: a faster loss that computes something else
        check_agreement(f"{name} against {base_name}", fast, base, g)
    print(header(f"loss forward + backward, logits {b}x{NUM_CLASSES}x{s}x{s}; median of {args.repeats} timed "
                 "calls"))
    table = Table("term")
    g16 = g.detach().bfloat16().requires_grad_()
    for logits, suffix in ((g, ""), (g16, ", bf16 logits")):
        for name, fast, base_name, base in pairs:
            if suffix and name.startswith(("global", "soft")):
                continue  # the single terms are timed in float32 only
            for row, fn, of in ((base_name + suffix, base, None), (name + suffix, fast, base_name + suffix)):
                timing = time_call(lambda fn=fn, x=logits: fn(x).backward(), repeats=args.repeats, warmup=2)
                table.add_timing(row, timing, baseline=of)
    table.print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
