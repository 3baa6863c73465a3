"""One training iteration of the quick recipe (forward, loss, backward, Adam step) in the main process:
float32 against bfloat16 autocast (what ``precision: bf16-mixed`` does on a CPU), the loss
differentiated op by op by autograd against the fused BCE + Dice node (``predictors.fused_loss``, what
``compute_loss`` uses), and the logits resized by ``F.interpolate`` against
``predictors.upsample.resize_bilinear`` (two matrix products, what the networks use). The naive
baseline is float32 + autograd + F.interpolate. The variants alternate ``--repeats`` times on the same
synthetic batches (the datamodule's batch contract, blocky label maps); the table gives the median ms
per iteration and the speed-up over the baseline measured in the same run.

    python benchmarks/bench_step.py [--batch 8] [--size 256] [--steps 16] [--repeats 2] [--threads 2]

bfloat16 pays off where the CPU has bf16 instructions (AVX-512 BF16 / AMX); elsewhere it can be slower.
"""

from __future__ import annotations

import argparse
import contextlib
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import predictors.loss as loss_module  # noqa: E402
import predictors.smp_net as smp_net_module  # noqa: E402
from bench_train import _batches  # noqa: E402
from bench_upsample import _interpolate  # noqa: E402
from predictors import PSPNet  # noqa: E402
from semsight_bench.semantics import ROOM_CLASSES  # noqa: E402

QUICK_RECIPE = dict(encoder_name="resnet18", encoder_depth=3, psp_out_channels=128, psp_dropout=0.1, lr=2e-3,
                    input_downsample=2, channels_last=True, lambda_dice=1.0, max_steps=1000)


def _autograd_pair(x, labels, mask, weights, first, count, smooth=1.0):
    """The two label-indexed terms, each differentiated by autograd (the pre-fusion form)."""
    dice = loss_module.masked_soft_dice_labels(x, labels, mask, range(first, first + count), smooth)
    return loss_module.masked_weighted_bce_labels(x, labels, mask, weights), dice


def _time_variant(batches, precision: str, loss_fn: Callable, resize_fn: Callable, steps: int) -> float:
    """Median ms of ``steps`` iterations (after 3 warm-up ones) with the given precision, loss and resize."""
    fused, resize = loss_module.masked_bce_dice_labels, smp_net_module.resize_bilinear
    loss_module.masked_bce_dice_labels = loss_fn
    smp_net_module.resize_bilinear = resize_fn
    try:
        torch.manual_seed(0)
        model = PSPNet(**QUICK_RECIPE)
        model.to(memory_format=torch.channels_last)
        opt = torch.optim.Adam(model.parameters(), 2e-3)
        autocast = (lambda: torch.autocast("cpu", dtype=torch.bfloat16)) if precision == "bf16" \
            else contextlib.nullcontext
        times = []
        for i in range(steps + 3):
            b = batches[i % len(batches)]
            t0 = time.perf_counter()
            with autocast():
                _, _, losses = model._step(b)
            losses["loss"].backward()
            opt.step()
            opt.zero_grad()
            if i >= 3:
                times.append(time.perf_counter() - t0)
        return statistics.median(times) * 1000
    finally:
        loss_module.masked_bce_dice_labels = fused
        smp_net_module.resize_bilinear = resize


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--steps", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    assert ROOM_CLASSES[0] == 0
    batches = _batches(4, args.batch, args.size, seed=0)
    fused, matmul = loss_module.masked_bce_dice_labels, smp_net_module.resize_bilinear
    variants = [("float32", "fp32", "autograd", _autograd_pair, "interpolate", _interpolate),
                ("float32", "fp32", "fused", fused, "matmul", matmul),
                ("bf16 autocast", "bf16", "autograd", _autograd_pair, "interpolate", _interpolate),
                ("bf16 autocast", "bf16", "fused", fused, "interpolate", _interpolate),
                ("bf16 autocast", "bf16", "fused", fused, "matmul", matmul)]
    results: dict[tuple[str, str, str], list[float]] = {}
    for _ in range(args.repeats):
        for label, precision, loss_name, loss_fn, resize_name, resize_fn in variants:
            ms = _time_variant(batches, precision, loss_fn, resize_fn, args.steps)
            results.setdefault((label, loss_name, resize_name), []).append(ms)
    print(f"training iteration, quick recipe (PSPNet-R18/3, 128-channel head, input_downsample 2, channels-last, "
          f"Dice), batch {args.batch}, {args.size} px, {args.threads} threads, torch {torch.__version__}, "
          f"{platform.machine()} {platform.processor() or platform.system()}; median of {args.steps} iterations, "
          f"best of {args.repeats} alternating repeats")
    base = min(results[("float32", "autograd", "interpolate")])
    print(f"{'precision':<16}{'loss':<10}{'resize':<13}{'ms / iteration':>16}{'vs float32+autograd+interpolate':>34}")
    for (label, loss_name, resize_name), values in results.items():
        ms = min(values)
        print(f"{label:<16}{loss_name:<10}{resize_name:<13}{ms:>16.1f}{base / ms:>33.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
