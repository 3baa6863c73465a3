"""One training iteration of the quick recipe (forward, loss, backward, Adam step) in the main process,
for each precision (float32; bfloat16 autocast, what ``precision: bf16-mixed`` does on a CPU) and each
pair of kernels (`predictors.kernels`): the loss differentiated op by op by autograd or the fused BCE +
Dice node, the logits resized by ``F.interpolate`` or by two matrix products. The kernels are chosen
through the model's ``loss_kernel`` / ``resize_kernel`` arguments. A fifth row per precision reads the
loss on s x s cells of the crop (``loss_downsample``; ``--loss-downsample``, 4 by default, 1 skips it)
with the matrix-product resize, and three more start each iteration from a packed (one byte per pixel)
batch, as the Trainer does: expanded to the 14 full-resolution planes that the network then pools and
the labels the loss reads (``expand_batch``), given the pooled input straight from the packed bytes with
the labels expanded for the loss, or given both the pooled input and the loss's per-cell class counts
straight from the packed bytes (the datamodule's lazy `ExpandedBatch`, the Trainer's path); each is
compared with the one before it. The naive baseline of each precision is autograd + F.interpolate. The
variants alternate ``--repeats`` times on the same synthetic batches (`harness.synthetic_batches`); the
table gives the median ms per iteration (the best repeat) and the speed-up over the baseline of the same
precision, measured in the same run, and names the machine.

    python benchmarks/bench_step.py [--batch 8] [--size 256] [--steps 16] [--repeats 2] [--threads 2]
                                    [--precisions fp32,bf16] [--loss-downsample 4]

bfloat16 pays off where the CPU has bf16 instructions (AVX-512 BF16 / AMX); elsewhere it is emulated.
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np
import torch
from harness import (
    Table,
    Timing,
    autocast,
    header,
    quick_recipe,
    recipe_text,
    set_threads,
    synthetic_batches,
    time_call,
)

from datamodules.samples import ExpandedBatch, expand_batch
from predictors import PSPNet
from semsight_bench.encoding import CH_ROBOT, CH_TRAJECTORY, pack_state

KERNELS = (("autograd", "interpolate"), ("fused", "interpolate"), ("autograd", "matmul"), ("fused", "matmul"))
PRECISIONS = {"fp32": "float32", "bf16": "bf16 autocast"}


def packed_batches(batches: list[dict]) -> list[dict]:
    """The compact form of full batches, as a loader worker sends them (`encoding.pack_state`'s bits)."""
    out = []
    for b in batches:
        x = b["x"].numpy() > 0.5
        labels, explored = b["labels"].numpy().astype(np.uint8), b["explored"].numpy()
        packed = torch.from_numpy(np.stack([pack_state(labels[i], explored[i], x[i, CH_ROBOT],
                                                       x[i, CH_TRAJECTORY]) for i in range(len(labels))]))
        n = packed.shape[0]
        out.append({"packed": packed, "query": b["query"], "layout_index": torch.arange(n),
                    "frame": torch.zeros(n, dtype=torch.int64)})
    return out


class _LabelsBatch(ExpandedBatch):
    """The lazy batch without its cells' counts: the loss reads the labels and the explored mask (the
    earlier path)."""

    cell_counts = None


#: How an iteration gets its batch: already full, or packed and expanded inside the timed iteration
EXPANSIONS = {"full": lambda b: b, "eager": expand_batch, "labels": _LabelsBatch,
              "lazy": lambda b: expand_batch(b, lazy_input=True)}


def time_variant(recipe: dict, batches: list[dict], bf16: bool, loss_kernel: str, resize_kernel: str,
                 steps: int, loss_downsample: int = 1, source: str = "full") -> Timing:
    """Seconds per iteration of ``steps`` iterations (after 3 warm-up ones) of ``recipe``'s PSPNet with
    these kernels and loss resolution; ``source`` names the batch's form (`EXPANSIONS`)."""
    torch.manual_seed(0)
    model = PSPNet(**{**recipe, "loss_downsample": loss_downsample}, loss_kernel=loss_kernel,
                   resize_kernel=resize_kernel, max_steps=1000)
    model.to(memory_format=torch.channels_last)
    opt = torch.optim.Adam(model.parameters(), 2e-3)
    cycle = itertools.cycle(batches if source == "full" else packed_batches(batches))
    expand = EXPANSIONS[source]

    def iteration() -> None:
        batch = expand(next(cycle))
        with autocast(bf16):
            _, _, losses = model._step(batch)
        losses["loss"].backward()
        opt.step()
        opt.zero_grad()

    return time_call(iteration, repeats=steps, warmup=3)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--steps", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--precisions", default="fp32,bf16",
                    help="comma-separated subset of fp32,bf16 (bf16 is emulated, ~12x slower, without bf16 "
                         "units)")
    ap.add_argument("--loss-downsample", type=int, default=4,
                    help="also time the fused + matmul pair with the loss on s x s cells (1: skip)")
    args = ap.parse_args(argv)
    set_threads(args.threads)
    wanted = [p for p in PRECISIONS if p in {w.strip() for w in args.precisions.split(",")}]
    recipe = quick_recipe()
    print(header(f"training iteration, quick.yaml's PSPNet ({recipe_text(recipe)}), batch "
                 f"{args.batch}, {args.size} px; median of {args.steps} "
                 f"iterations, best of {args.repeats} alternating repeats"), flush=True)
    batches = synthetic_batches(4, args.batch, args.size, seed=0)
    cells = [1] + ([args.loss_downsample] if args.loss_downsample > 1 else [])
    variants = [(PRECISIONS[p], loss, resize, 1, "full") for p in wanted for loss, resize in KERNELS]
    variants += [(PRECISIONS[p], "fused", "matmul", s, source) for p in wanted for s in cells[1:]
                 for source in EXPANSIONS]
    runs: dict[tuple[str, str, str, int, str], list[Timing]] = {v: [] for v in variants}
    for _ in range(args.repeats):
        for v in variants:
            runs[v].append(time_variant(recipe, batches, v[0] != "float32", v[1], v[2], args.steps, v[3],
                                        v[4]))
    table = Table("precision, loss + resize kernels")
    source_text = {"full": "", "eager": ", packed batch expanded, then pooled",
                   "labels": ", packed batch, pooled input from the packed bytes",
                   "lazy": ", packed batch, pooled input and cells' counts from the packed bytes"}
    for (label, loss, resize, cell, source), timings in runs.items():
        base = f"{label}, autograd + interpolate"
        name = f"{label}, {loss} + {resize}"
        if cell > 1:
            name = f"{label}, loss on {cell}x{cell} cells + matmul{source_text[source]}"
            earlier = {"labels": "eager", "lazy": "labels"}.get(source)
            if earlier:  # against the earlier path from the same packed batches
                base = f"{label}, loss on {cell}x{cell} cells + matmul{source_text[earlier]}"
        table.add_timing(name, min(timings, key=lambda t: t.median), baseline=None if name == base else base)
    table.print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
