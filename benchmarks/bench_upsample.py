"""Speed of resizing the logits to the canvas, forward + backward, on the quick recipe's shapes (8 x 10 x 16 x 16
-> 256 x 256, channels-last as the network's head produces them): ``predictors.upsample.resize_bilinear``
(two matrix products, what the networks use) against ``F.interpolate(mode="bilinear",
align_corners=False)`` (the naive form: its CPU backward scatters each output gradient into four inputs),
in float32 and under bfloat16 autocast. Each pair is first checked to agree (value and gradient).

    python benchmarks/bench_upsample.py [--batch 8] [--channels 10] [--size-in 16] [--size-out 256] [--repeats 10] [--threads 2]
"""

from __future__ import annotations

import argparse
import contextlib
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

import torch
import torch.nn.functional as F

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from predictors.upsample import resize_bilinear  # noqa: E402


def _interpolate(x: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """The resize the networks used before `resize_bilinear`: the same values, a scattering backward."""
    return F.interpolate(x, size=size, mode="bilinear", align_corners=False)


def _ms(fn: Callable, x: torch.Tensor, size: tuple[int, int], grad_out: torch.Tensor, autocast: bool,
        repeats: int, backward: bool) -> float:
    """Best-of-three mean ms of ``fn(x)`` (and its backward with ``grad_out``)."""
    ctx = (lambda: torch.autocast("cpu", dtype=torch.bfloat16)) if autocast else contextlib.nullcontext

    def once() -> None:
        xi = x.detach().requires_grad_(backward)
        with ctx():
            y = fn(xi, size)
        if backward:
            y.backward(grad_out.to(y.dtype))

    for _ in range(2):
        once()
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(repeats):
            once()
        best = min(best, (time.perf_counter() - t0) / repeats * 1000)
    return best


def _check_agreement(x: torch.Tensor, size: tuple[int, int], grad_out: torch.Tensor) -> None:
    a, b = x.detach().double().requires_grad_(), x.detach().double().requires_grad_()
    ya, yb = resize_bilinear(a, size), _interpolate(b, size)
    ya.backward(grad_out.double())
    yb.backward(grad_out.double())
    if not (torch.allclose(ya, yb, atol=1e-9) and torch.allclose(a.grad, b.grad, atol=1e-9)):
        raise SystemExit("resize_bilinear disagrees with F.interpolate")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--channels", type=int, default=10)
    ap.add_argument("--size-in", type=int, default=16)
    ap.add_argument("--size-out", type=int, default=256)
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    g = torch.Generator().manual_seed(0)
    x = torch.randn(args.batch, args.channels, args.size_in, args.size_in, generator=g)
    x = x.contiguous(memory_format=torch.channels_last)
    size = (args.size_out, args.size_out)
    grad_out = torch.randn(args.batch, args.channels, *size, generator=g)
    _check_agreement(x, size, grad_out)
    print(f"bilinear resize {args.batch} x {args.channels} x {args.size_in}^2 -> {args.size_out}^2 (channels-last "
          f"input), {args.threads} threads, torch {torch.__version__}, {platform.machine()} "
          f"{platform.processor() or platform.system()}; best-of-3 mean of {args.repeats}")
    print(f"{'precision':<16}{'pass':<20}{'F.interpolate ms':>18}{'resize_bilinear ms':>20}{'speed-up':>10}")
    for label, autocast in (("float32", False), ("bf16 autocast", True)):
        for pass_name, backward in (("forward", False), ("forward + backward", True)):
            naive = _ms(_interpolate, x, size, grad_out, autocast, args.repeats, backward)
            ours = _ms(resize_bilinear, x, size, grad_out, autocast, args.repeats, backward)
            print(f"{label:<16}{pass_name:<20}{naive:>18.2f}{ours:>20.2f}{naive / ours:>9.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
