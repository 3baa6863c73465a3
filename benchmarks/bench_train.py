"""Training throughput: Lightning ``Trainer.fit`` vs a bare PyTorch loop on the same model, batch and data.

Both loops train the same predictor (``ForesightPredictor.forward`` + ``compute_loss``, Adam with the
per-iteration polynomial schedule) on the same pre-built in-memory batches (`harness.synthetic_batches`,
served by the same ``DataLoader``). Lightning runs with logging on (CSVLogger, ``log_every_n_steps``)
but without checkpointing, progress bar or validation. Each measurement runs in its own subprocess (so
peak RSS via ``resource`` is per loop), the modes alternate ``--repeats`` times, and the best samples/s
of each is reported.

    python benchmarks/bench_train.py                       # PSPNet-R18 depth 3, batch 8, 128 px
    python benchmarks/bench_train.py --model UNet --encoder resnet34 --depth 5 --size 256 --steps 20
    python benchmarks/bench_train.py --size 256 --input-downsample 2 --psp-out 128 --memory-format both
                                                           # the quick recipe, NCHW against channels-last

Bar: Lightning >= 0.9x the bare loop's samples/s. ``--memory-format both`` also times the
Lightning loop with ``channels_last=True`` against the default NCHW layout, alternating in the same run.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Any

import torch
from harness import Table, Timing, header, set_threads, synthetic_batches, time_call
from torch.utils.data import DataLoader, Dataset

import predictors
from predictors.base import poly_lr_factor

BAR = 0.9
#: mode -> the mode it is compared with
BASELINE = {"bare": None, "lightning": "bare", "lightning-cl": "lightning"}


class BatchCycle(Dataset):
    """Map-style dataset of pre-collated batches (``DataLoader(batch_size=None)``): no collation cost."""

    def __init__(self, batches: list[dict], length: int) -> None:
        self.batches, self.length = batches, length

    def __len__(self) -> int:
        return self.length

    def __getitem__(self, i: int) -> dict:
        return self.batches[i % len(self.batches)]


def make_model(args: argparse.Namespace) -> predictors.ForesightPredictor:
    """The predictor of ``--model`` with the command line's encoder, head and layout."""
    torch.manual_seed(0)
    kwargs = {"encoder_name": args.encoder, "encoder_depth": args.depth,
              "max_steps": args.warmup + args.steps, "channels_last": args.mode == "lightning-cl",
              "input_downsample": args.input_downsample}
    if args.model in ("PSPNet", "ObservedOnly"):
        kwargs["psp_out_channels"] = args.psp_out
    return getattr(predictors, args.model)(**kwargs)


def bare_steps(model: predictors.ForesightPredictor, loader: DataLoader, args: argparse.Namespace) -> Timing:
    """Seconds per iteration of a bare PyTorch loop (batch fetch included), after ``--warmup`` iterations."""
    hp, total = model.hparams, args.warmup + args.steps
    opt = torch.optim.Adam(model.parameters(), lr=hp.lr)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: poly_lr_factor(s, total, hp.lr, hp.min_lr, hp.poly_power))
    model.train()
    batches = iter(loader)

    def step() -> None:
        batch = next(batches)
        g, t = model(batch["x"], batch["query"])
        loss = model.compute_loss(g, t, batch["labels"], batch["explored"], batch["target"])["loss"]
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        _ = loss.item()  # what a progress print/log would cost; Lightning also reads the loss

    return time_call(step, repeats=args.steps, warmup=args.warmup)


def lightning_steps(model: predictors.ForesightPredictor, loader: DataLoader,
                    args: argparse.Namespace) -> Timing:
    """Seconds per iteration of ``Trainer.fit`` (batch start to next batch start), after ``--warmup``."""
    from lightning.pytorch import Callback, Trainer
    from lightning.pytorch.loggers import CSVLogger

    marks: list[float] = []  # the Trainer drives the loop, so its callbacks mark the step boundaries

    class Marks(Callback):
        def on_train_batch_start(self, trainer: Trainer, *_: Any) -> None:
            if trainer.global_step >= args.warmup:
                marks.append(time.perf_counter())

        def on_train_batch_end(self, trainer: Trainer, *_: Any) -> None:
            if trainer.global_step == args.warmup + args.steps:
                marks.append(time.perf_counter())

    with tempfile.TemporaryDirectory() as tmp:
        trainer = Trainer(max_steps=args.warmup + args.steps, logger=CSVLogger(tmp),
                          log_every_n_steps=args.log_every, enable_checkpointing=False,
                          enable_progress_bar=False, enable_model_summary=False, num_sanity_val_steps=0,
                          limit_val_batches=0, accelerator="cpu", devices=1,
                          callbacks=[Marks()], default_root_dir=tmp, precision=args.precision)
        trainer.fit(model, train_dataloaders=loader)
    return Timing(tuple(b - a for a, b in zip(marks[:-1], marks[1:], strict=True)))


def child(args: argparse.Namespace) -> dict:
    """One measurement of ``--mode`` (run in its own process): samples/s, s/step, peak RSS."""
    batches = synthetic_batches(args.distinct, args.batch, args.size, 0)
    loader = DataLoader(BatchCycle(batches, args.warmup + args.steps), batch_size=None, shuffle=False,
                        num_workers=0)
    model = make_model(args)
    timing = (bare_steps if args.mode == "bare" else lightning_steps)(model, loader, args)
    elapsed = sum(timing.wall)
    return {"mode": args.mode, "samples_per_s": args.steps * args.batch / elapsed,
            "s_per_step": elapsed / args.steps, "threads": torch.get_num_threads(),
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--model", default="PSPNet", help="predictor class (PSPNet, UNet, ObservedOnly)")
    p.add_argument("--encoder", default="resnet18")
    p.add_argument("--depth", type=int, default=3)
    p.add_argument("--psp-out", type=int, default=64, help="PSPNet psp_out_channels")
    p.add_argument("--batch", type=int, default=8)
    p.add_argument("--size", type=int, default=128)
    p.add_argument("--steps", type=int, default=30, help="timed steps per run")
    p.add_argument("--warmup", type=int, default=5, help="untimed steps first")
    p.add_argument("--distinct", type=int, default=4, help="distinct batches cycled through")
    p.add_argument("--repeats", type=int, default=2, help="alternating runs per mode (best is reported)")
    p.add_argument("--log-every", type=int, default=10, help="Lightning log_every_n_steps")
    p.add_argument("--precision", default="32-true", help="Lightning precision (bare loop is always fp32)")
    p.add_argument("--threads", type=int, default=0, help="torch threads (0 = torch's default)")
    p.add_argument("--json", default=None, help="also write the results to this JSON file")
    p.add_argument("--input-downsample", type=int, default=1, help="the predictor's input_downsample")
    p.add_argument("--memory-format", choices=("nchw", "both"), default="nchw",
                   help="both: also time Lightning with channels_last=True (default: nchw only)")
    p.add_argument("--mode", choices=tuple(BASELINE), default=None, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    set_threads(args.threads)
    if args.mode:
        print(json.dumps(child(args)))
        return 0
    print(header(f"model {args.model} encoder {args.encoder} depth {args.depth} batch {args.batch} size "
                 f"{args.size} steps {args.steps} (+{args.warmup} warm-up) repeats {args.repeats}; each run "
                 "in its own process, best samples/s of each mode"), flush=True)
    passthrough = [a for a in (argv if argv is not None else sys.argv[1:]) if not a.startswith("--json")]
    if args.json:
        passthrough = [a for a in passthrough if a != args.json]
    modes = ("bare", "lightning") + (("lightning-cl",) if args.memory_format == "both" else ())
    results: dict[str, list[dict]] = {m: [] for m in modes}
    for _ in range(args.repeats):
        for mode in modes:
            out = subprocess.run([sys.executable, __file__, *passthrough, "--mode", mode],
                                 capture_output=True, text=True, check=False)
            if out.returncode != 0:
                print(out.stderr[-3000:], file=sys.stderr)
                return 1
            results[mode].append(json.loads(out.stdout.strip().splitlines()[-1]))
    table = Table("loop", ("s/step", "peak RSS MB", "all runs samples/s"))
    for m, runs in results.items():
        best = max(runs, key=lambda d: d["samples_per_s"])
        cells = (f"{best['s_per_step']:.3f}", f"{best['peak_rss_mb']:.0f}",
                 ", ".join(f"{r['samples_per_s']:.2f}" for r in runs))
        table.add_timing(m, Timing(tuple(r["s_per_step"] for r in runs)), rate="samples/s", units=args.batch,
                         best=True, baseline=BASELINE[m], cells=cells)
    table.print()
    med = {m: statistics.median(r["samples_per_s"] for r in results[m]) for m in results}
    ratio = table.ratio("lightning")
    print(f"lightning / bare = {ratio:.3f} (best of each; median of each: "
          f"{med['lightning'] / med['bare']:.3f})  (bar >= {BAR}: {'PASS' if ratio >= BAR else 'FAIL'})")
    if "lightning-cl" in results:
        cl = table.ratio("lightning-cl")
        print(f"channels-last / NCHW (Lightning) = {cl:.3f} (best of each; median of each: "
              f"{med['lightning-cl'] / med['lightning']:.3f})")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"results": results, "ratio": ratio, "median_ratio": med["lightning"] / med["bare"],
                       "bar": BAR, "pass": ratio >= BAR, "table": table.to_dict()}, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
