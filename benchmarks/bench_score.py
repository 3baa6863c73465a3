"""The benchmark's scoring of one batch (``validation_step``: forward pass, metric update) of the quick
PSPNet at the robot frame's 512 px: with the loss computed as the monitoring validations during training
do (``eval_loss`` on) and without it, as the benchmark's final scoring does (``eval_loss`` off); and with
the input converted to channels-last before the ``input_downsample`` pooling (the naive order) or after
it (the network's order). Float32, no gradients, an untrained model (the cost does not depend on the weights
except through the room-graph metric, which sees the predicted rooms), on the validation batches of a
small quick-config dataset generated into a temporary folder (the robot frame, 512 px; or ``--data DIR``),
expanded to the network input as the datamodule does after transfer (the expansion is timed on its own
row). The variants alternate ``--repeats`` times; the table gives ms per frame and the speed-up.
A second table times the three non-learned baselines' pass over a batch, its expansion included: the
observed map copied from the expanded 14-plane input through an arithmetic one-hot (``(2 * onehot - 1) *
L``, the naive form), and each baseline's net from that input (``forward``) against the same net given the
observed classes straight from the packed bytes (``forward_observed``, what the scoring does; the same
logits, bit for bit, tested). A third
timesA third
times the network's pooled input (``input_downsample``) written straight from the packed bytes
(`datamodules.samples.ExpandedBatch.pooled_input`) against the expansion to 14 full-resolution planes
and their average pooling (the same values, bit for bit).

    python benchmarks/bench_score.py [--data DIR] [--batch 8] [--batches 4] [--repeats 2] [--threads 2]
"""

from __future__ import annotations

import argparse
import itertools
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path

import torch
import torch.nn.functional as F
from harness import Table, Timing, header, quick_recipe, recipe_text, set_threads, time_call

from datamodules import ExplorationDataModule
from datamodules.samples import expand_batch
from predictors import CopyObserved, FrequencyPrior, LayoutPrior, PSPNet
from semsight_bench.dataset.generate import GenerateConfig, generate_dataset
from semsight_bench.encoding import CH_SEMANTIC
from semsight_bench.semantics import OUTSIDE


def time_scoring(model: PSPNet, batches: list[dict], eval_loss: bool, pool_first: bool,
                 rounds: int) -> Timing:
    """Seconds per batch of ``validation_step`` over ``rounds`` batches (after one warm-up batch); with
    ``pool_first`` false the input is converted to channels-last before the ``input_downsample`` pooling."""
    model.eval_loss, model.net.channels_last = eval_loss, pool_first
    cycle = itertools.cycle(batches)

    def one_batch() -> None:
        with torch.no_grad():
            model.validation_step(next(cycle), 0)

    return time_call(one_batch, repeats=rounds, warmup=1)


def naive_observed_logits(x: torch.Tensor, logit: float) -> torch.Tensor:
    """The observed map's logits through an arithmetic one-hot: CopyObserved's values, in more passes."""
    local = (x[:, CH_SEMANTIC:] > 0.5).to(x.dtype)
    none_seen = local.sum(dim=1) == 0
    local[:, OUTSIDE] = torch.where(none_seen, torch.ones_like(local[:, OUTSIDE]), local[:, OUTSIDE])
    return (2.0 * local - 1.0) * logit


def baseline_passes(data: Path) -> dict[str, Callable[[dict], object]]:
    """Each way of scoring a compact batch with a baseline, expansion included (the three fitted on the
    train split of ``data``)."""
    dm = ExplorationDataModule(str(data), batch_size=8, num_workers=0, augment=False)
    dm.setup("fit")
    models = [CopyObserved(), FrequencyPrior(), LayoutPrior()]
    for model in models[1:]:
        model.fit_baseline(dm)
    logit = models[0].net.logit
    passes = {"CopyObserved, arithmetic one-hot of the expanded input (naive)":
              lambda c: naive_observed_logits(ExplorationDataModule.expand(c)["x"], logit)}
    for model in models:
        name = type(model).__name__
        passes[f"{name}, net on the expanded input (forward)"] = \
            lambda c, m=model: m(ExplorationDataModule.expand(c)["x"], c["query"])
        passes[f"{name}, observed classes from the packed bytes (forward_observed)"] = \
            lambda c, m=model: m._forward_batch(expand_batch(c, lazy_input=True))
    return passes


def expand_then_pool(compact: dict, k: int) -> torch.Tensor:
    """The full-resolution input, then its average pooling (the naive order)."""
    return F.avg_pool2d(expand_batch(compact)["x"], k)


def pooled_from_packed(compact: dict, k: int) -> torch.Tensor:
    """The pooled input written straight from the packed bytes (what the Trainer's batches give the net)."""
    return expand_batch(compact, lazy_input=True).pooled_input(k)


POOLED_INPUTS = {"expansion to 14 planes, then avg_pool2d (naive)": expand_then_pool,
                 "pooled straight from the packed bytes (ExpandedBatch.pooled_input)": pooled_from_packed}


def validation_batches(data_dir: Path, batch: int, count: int) -> list[dict]:
    """The first ``count`` compact validation batches of the dataset in ``data_dir``."""
    dm = ExplorationDataModule(str(data_dir), batch_size=batch, num_workers=0, augment=False)
    dm.setup("validate")
    return list(itertools.islice(iter(dm.val_dataloader()), count))


def print_against_first(title: str, runs: dict[str, list[Timing]], units: int) -> None:
    """A table of each alternative's best repeat (per frame), every row against the first (the naive form)."""
    table = Table(title)
    first = next(iter(runs))
    for name, timings in runs.items():
        table.add_timing(name, min(timings, key=lambda t: t.median), units=units,
                         baseline=None if name == first else first)
    print()
    table.print()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--data", type=Path, default=None,
                    help="a generated dataset (default: 4 quick-config layouts in a temporary folder)")
    ap.add_argument("--batches", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args(argv)
    set_threads(args.threads)
    recipe = quick_recipe()
    print(header(f"scoring one batch (validation_step), quick.yaml's PSPNet ({recipe_text(recipe)}), "
                 f"float32, batch "
                 f"{args.batch}; median of {args.batches} batches, best of {args.repeats} alternating "
                 f"repeats"), flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        data = args.data
        if data is None:
            data = Path(tmp) / "data"
            generate_dataset(GenerateConfig(layouts=4, layouts_per_shard=4, splits=(0.25, 0.5, 0.25),
                                            procedural={"preset": "lifull"}), data, progress=False)
        compact = validation_batches(data, args.batch, 2)
        passes = baseline_passes(data)
    batches = [ExplorationDataModule.expand(b) for b in compact]
    size = batches[0]["x"].shape[-1]
    torch.manual_seed(0)
    model = PSPNet(**recipe).eval().to(memory_format=torch.channels_last)
    variants = {"loss, channels-last before pooling (the naive path)": (True, False),
                "no loss, channels-last before pooling": (False, False),
                "loss, pooling before channels-last (the monitoring)": (True, True),
                "no loss, pooling before channels-last (the final scoring)": (False, True)}
    runs: dict[str, list[Timing]] = {name: [] for name in variants}
    expansion: list[Timing] = []
    pooled_inputs: dict[str, list[Timing]] = {name: [] for name in POOLED_INPUTS}
    k = int(recipe.get("input_downsample", 1))
    cycle = itertools.cycle(compact)
    with warnings.catch_warnings():  # self.log outside a Trainer warns once per call
        warnings.simplefilter("ignore")
        for _ in range(args.repeats):
            for name, (eval_loss, pool_first) in variants.items():
                runs[name].append(time_scoring(model, batches, eval_loss, pool_first, args.batches))
            expansion.append(time_call(lambda: ExplorationDataModule.expand(next(cycle)),
                                       repeats=args.batches))
            for name, fn in POOLED_INPUTS.items():
                pooled_inputs[name].append(time_call(lambda fn=fn: fn(next(cycle), k), repeats=args.batches))
    print(f"{size} px frames", flush=True)
    table = Table("validation step")
    base = next(iter(variants))
    for name, timings in runs.items():
        table.add_timing(name, min(timings, key=lambda t: t.median), units=args.batch,
                         baseline=None if name == base else base)
    table.add_timing("input expansion of the batch (both variants)", min(expansion, key=lambda t: t.median),
                     units=args.batch)
    table.print()
    print_against_first(f"the network's input, pooled by input_downsample {k}", pooled_inputs, args.batch)
    with torch.no_grad():
        pass_runs: dict[str, list[Timing]] = {name: [] for name in passes}
        for _ in range(args.repeats):
            for name, fn in passes.items():
                pass_runs[name].append(time_call(lambda fn=fn: fn(next(cycle)), repeats=args.batches))
    print_against_first("the baselines' pass over a batch, its expansion included", pass_runs, args.batch)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
