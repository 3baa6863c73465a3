"""Speed of resizing the logits to the canvas, forward + backward, on the quick recipe's shapes
(8 x 10 x 16 x 16 -> 256 x 256, channels-last as the network's head produces them):
``predictors.upsample.resize_bilinear`` (two matrix products, what the networks use) against
``F.interpolate(mode="bilinear", align_corners=False)`` (`predictors.kernels.interpolate_bilinear`, the
naive form: its CPU backward scatters each output gradient into four inputs), in float32 and under
bfloat16 autocast. The pair is first checked to agree (value and gradient); each row is the median of
``--repeats`` timed calls.

    python benchmarks/bench_upsample.py [--batch 8] [--channels 10] [--size-in 16] [--size-out 256]
                                        [--repeats 10] [--threads 2]
"""

from __future__ import annotations

import argparse

import torch
from harness import Table, autocast, check_agreement, header, set_threads, time_call

from predictors.kernels import interpolate_bilinear
from predictors.upsample import resize_bilinear


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--channels", type=int, default=10)
    ap.add_argument("--size-in", type=int, default=16)
    ap.add_argument("--size-out", type=int, default=256)
    ap.add_argument("--repeats", type=int, default=10, help="timed calls per row (the median is shown)")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args(argv)
    set_threads(args.threads)
    g = torch.Generator().manual_seed(0)
    x = torch.randn(args.batch, args.channels, args.size_in, args.size_in, generator=g)
    x = x.contiguous(memory_format=torch.channels_last)
    size = (args.size_out, args.size_out)
    grad_out = torch.randn(args.batch, args.channels, *size, generator=g)
    check_agreement("resize_bilinear against F.interpolate", lambda v: resize_bilinear(v, size),
                    lambda v: interpolate_bilinear(v, size), x.double(), tol=(1e-5, 1e-9),
                    grad_tol=(1e-5, 1e-9), grad_out=grad_out.double())
    print(header(f"bilinear resize {args.batch} x {args.channels} x {args.size_in}^2 -> {args.size_out}^2 "
                 f"(channels-last input); median of {args.repeats} timed calls"))
    table = Table("precision, pass, kernel")
    for precision, bf16 in (("float32", False), ("bf16 autocast", True)):
        for pass_name, backward in (("forward", False), ("forward + backward", True)):

            def once(fn, backward: bool = backward, bf16: bool = bf16) -> None:
                xi = x.detach().requires_grad_(backward)
                with autocast(bf16):
                    y = fn(xi, size)
                if backward:
                    y.backward(grad_out.to(y.dtype))

            base = f"{precision}, {pass_name}, F.interpolate"
            for name, fn, of in ((base, interpolate_bilinear, None),
                                 (f"{precision}, {pass_name}, resize_bilinear", resize_bilinear, base)):
                timing = time_call(lambda fn=fn: once(fn), repeats=args.repeats, warmup=2)
                table.add_timing(name, timing, baseline=of)
    table.print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
