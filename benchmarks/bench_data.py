"""Loading throughput and memory of ExplorationDataModule against a naive loader (bar: >= 1,000 samples/s).

Measures samples/s of decode + encode + augment:

* cached shards, augmentation on, ``--workers`` DataLoader workers: compact batches as the
  loader delivers them (what a GPU run consumes: expansion happens on the GPU), and with the
  full-batch expansion done on the CPU in the main process as well;
* the same per worker (``num_workers=0``: one process), with and without augmentation;
* streaming (layouts and episodes simulated in the workers);
* a naive per-sample Python/NumPy loader: ``np.load`` of the shard per sample, per-channel
  encoding, ``scipy.ndimage.rotate`` per channel, ``default_collate``;

each the median of up to three timed rounds, with its speed-up over the naive loader; and the peak
RSS of loading a large cached dataset (default 2,000 synthetic layouts; the bar is < 2 GB), measured
in a fresh child process so this script's own allocations do not count.

    python benchmarks/bench_data.py                       # synthetic data, everything
    python benchmarks/bench_data.py --data data/semsight  # a real `semsight-bench generate` directory
    python benchmarks/bench_data.py --skip-streaming --memory-data data/semsight
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
from harness import Table, Timing, header, time_call

NAIVE = "naive per-sample loader (np.load + per-channel + scipy)"


def loader_timing(loader, batches: int, warmup: int, expand: Callable | None = None) -> Timing:
    """Seconds per sample over ``batches`` batches in up to three rounds, after ``warmup`` batches (the
    loader's epochs cycle; ``expand`` is applied to every batch, warm-up ones included)."""
    def endless():
        while True:
            yield from loader

    it = endless()

    def take(k: int) -> int:
        n = 0
        for batch in itertools.islice(it, k):
            n += int((expand(batch) if expand is not None else batch)["query"].shape[0])
        return n

    take(warmup)
    rounds = max(1, min(3, batches))
    return time_call(lambda: take(max(1, batches // rounds)), repeats=rounds, warmup=0, units=float)


def bench_cached(data_dir: str, workers: int, batch_size: int, batches: int, augment: bool,
                 expand: bool) -> Timing:
    """The cached datamodule's training loader."""
    from datamodules import ExplorationDataModule

    dm = ExplorationDataModule(data_dir, num_workers=workers, batch_size=batch_size, augment=augment,
                               persistent_workers=workers > 0)
    dm.setup("fit")
    return loader_timing(dm.train_dataloader(), batches, max(2, workers * 2), dm.expand if expand else None)


def bench_streaming(workers: int, batch_size: int, batches: int) -> Timing:
    """The streaming datamodule's training loader (layouts and episodes simulated in the workers)."""
    from datamodules import ExplorationDataModule

    dm = ExplorationDataModule(mode="streaming", num_workers=workers, batch_size=batch_size,
                               layouts_per_epoch=10_000, persistent_workers=workers > 0, val_layouts=1,
                               test_layouts=1)
    return loader_timing(dm.train_dataloader(), batches, max(1, workers))


# ----------------------------------------------------------------------------- the naive loader
def naive_sample(shard: Path, li: int, k: int, rng: np.random.Generator, crop: int) -> dict:
    """One sample the straightforward way: reload the shard, encode channel by channel, rotate each plane."""
    import cv2
    from scipy import ndimage

    from semsight_bench import semantics as sem

    with np.load(shard) as z:
        labels = z["labels"][li]
        path = z["path"][li]
        step = int(z["frame_steps"][li, k])
        h, w = labels.shape
        explored = np.unpackbits(z["explored"][li, k], axis=-1, count=w).astype(bool)
    x = np.zeros((14, h, w), np.float32)
    r, c = (int(np.floor(v + 0.5)) for v in path[step])
    for dr in range(-2, 3):
        for dc in range(-2, 3):
            if abs(dr) + abs(dc) <= 2 and 0 <= r + dr < h and 0 <= c + dc < w:
                x[0, r + dr, c + dc] = 1
    traj = np.zeros((h, w), np.uint8)
    pts = np.floor(path[: step + 1, ::-1] + 0.5).astype(np.int32)
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        cv2.line(traj, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), 1, 1, cv2.LINE_8)
    x[1] = traj
    x[2] = explored & (labels == sem.WALL)
    x[3] = explored
    for cls in range(sem.NUM_CLASSES):
        x[4 + cls] = (labels == cls) & explored
    angle = rng.uniform(-180, 180)
    flip = rng.random() < 0.5
    planes = [ndimage.rotate(x[ch], angle, order=0, reshape=False, cval=0.0) for ch in range(14)]
    lab = ndimage.rotate(labels, angle, order=0, reshape=False, cval=sem.OUTSIDE)
    exp = ndimage.rotate(explored.astype(np.uint8), angle, order=0, reshape=False, cval=0)
    if flip:
        planes = [p[:, ::-1] for p in planes]
        lab, exp = lab[:, ::-1], exp[:, ::-1]
    x = np.stack(planes)[:, :crop, :crop]
    q = int(rng.choice([cl for cl in sem.ROOM_CLASSES if (lab == cl).any()] or [sem.LIVING_ROOM]))
    return {"x": x, "labels": lab[:crop, :crop].astype(np.int64), "explored": exp[:crop, :crop].astype(bool),
            "query": q, "target": (lab[:crop, :crop] == q).astype(np.float32)}


def bench_naive(data_dir: str, batch_size: int, samples: int) -> Timing:
    """The naive loader: batches of `naive_sample` from random shards, collated by ``default_collate``."""
    from torch.utils.data import default_collate

    from semsight_bench.dataset.format import load_manifest

    shards = [s for s in load_manifest(data_dir).shards if s.split == "train"]
    rng = np.random.default_rng(0)

    def batch() -> int:
        samples = []
        for _ in range(batch_size):
            s = shards[rng.integers(len(shards))]
            samples.append(naive_sample(Path(data_dir) / s.file, int(rng.integers(s.layouts)),
                                        int(rng.integers(10)), rng, 256))
        default_collate(samples)
        return batch_size

    return time_call(batch, repeats=math.ceil(samples / batch_size), warmup=0, units=float)


# ----------------------------------------------------------------------------- memory
def _vm_hwm_mb() -> float:
    """Peak RSS of this process image (VmHWM; unlike ru_maxrss it is not inherited across fork+exec)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def memory_child(data_dir: str, workers: int, batch_size: int) -> None:
    """Load every split of ``data_dir`` and iterate a few training batches; print peak RSS as JSON."""
    from datamodules import ExplorationDataModule

    dm = ExplorationDataModule(data_dir, num_workers=workers, batch_size=batch_size)
    load_s = time_call(lambda: (dm.setup("fit"), dm.setup("test")), repeats=1, warmup=0).median
    store_bytes = sum(dm.store(s).nbytes() for s in ("train", "val", "test"))
    samples = sum(len(dm.store(s)) for s in ("train", "val", "test"))
    for _ in itertools.islice(dm.train_dataloader(), 20):
        pass
    for _ in itertools.islice(dm.val_dataloader(), 5):
        pass
    layouts = sum(dm.store(s).num_layouts for s in ("train", "val", "test"))
    print(json.dumps({
        "layouts": layouts, "samples": samples, "load_s": load_s, "store_mb": store_bytes / 2**20,
        "peak_rss_mb": _vm_hwm_mb(),
        "peak_rss_children_mb": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024,
        "decoded_14ch_gb_if_held": samples * 14 * 256 * 256 * 4 / 2**30,
    }))


def bench_memory(data_dir: str, workers: int, batch_size: int) -> dict:
    """`memory_child` in a fresh process; its JSON line as a dict."""
    out = subprocess.run([sys.executable, __file__, "--memory-child", data_dir, "--workers", str(workers),
                          "--batch-size", str(batch_size)], capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise SystemExit(f"the memory run failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", help="a generate directory for the throughput runs (default: synthetic)")
    p.add_argument("--layouts", type=int, default=200, help="synthetic layouts for throughput (default 200)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--batch-size", type=int, default=32)
    p.add_argument("--batches", type=int, default=60, help="timed batches per cached measurement")
    p.add_argument("--stream-batches", type=int, default=6, help="timed batches for streaming")
    p.add_argument("--naive-samples", type=int, default=64)
    p.add_argument("--memory-data", help="dataset for the memory run (default: synthetic, --memory-layouts)")
    p.add_argument("--memory-layouts", type=int, default=2000)
    p.add_argument("--skip-streaming", action="store_true")
    p.add_argument("--skip-memory", action="store_true")
    p.add_argument("--json", help="also write the results here")
    p.add_argument("--memory-child", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.memory_child:
        memory_child(args.memory_child, args.workers, args.batch_size)
        return 0

    from datamodules.synthetic import write_synthetic_dataset

    tmp = tempfile.TemporaryDirectory(prefix="bench_data_")
    data = args.data
    if data is None:
        data = os.path.join(tmp.name, "throughput")
        write_synthetic_dataset(data, args.layouts, seed=0)
    w, bs, n = args.workers, args.batch_size, args.batches
    print(header(f"loader throughput, data {data}, batch {bs}; median of up to 3 rounds each"), flush=True)
    table = Table("loader")

    def run(name: str, timing: Timing) -> None:
        row = table.add_timing(name, timing, rate="samples/s", baseline=None if name == NAIVE else NAIVE)
        print(f"  {name:<58} {row.value:9.1f} samples/s", flush=True)

    run(f"cached + augment, {w} workers, loader (compact batches)", bench_cached(data, w, bs, n, True, False))
    run(f"cached + augment, {w} workers, + full expansion on CPU", bench_cached(data, w, bs, n, True, True))
    run(f"cached, no augment, {w} workers, loader", bench_cached(data, w, bs, n, False, False))
    per_worker = "cached + augment, per worker (num_workers=0)"
    run(per_worker, bench_cached(data, 0, bs, n // 2, True, False))
    run("cached + augment, per worker, + full expansion", bench_cached(data, 0, bs, n // 2, True, True))
    run(NAIVE, bench_naive(data, 8, args.naive_samples))
    if not args.skip_streaming:
        run(f"streaming + augment, {w} workers (simulated episodes)",
            bench_streaming(w, bs, args.stream_batches))
    table.print()
    result = {"throughput": {r.name: r.value for r in table.rows},
              "speedup_per_worker": table.ratio(per_worker), "table": table.to_dict()}
    if not args.skip_memory:
        mem_data = args.memory_data
        if mem_data is None:
            mem_data = os.path.join(tmp.name, "memory")
            wrote = time_call(lambda: write_synthetic_dataset(mem_data, args.memory_layouts, seed=1),
                              repeats=1, warmup=0)
            print(f"wrote {args.memory_layouts} synthetic layouts in {wrote.median:.0f} s", flush=True)
        mem = bench_memory(mem_data, w, bs)
        result["memory"] = mem
        print(f"memory: {mem['layouts']} layouts, {mem['samples']} samples loaded in {mem['load_s']:.1f} s; "
              f"compact store {mem['store_mb']:.0f} MB; peak RSS main {mem['peak_rss_mb']:.0f} MB, "
              f"largest worker {mem['peak_rss_children_mb']:.0f} MB incl. pages shared with main (decoded "
              f"14-ch tensors would be {mem['decoded_14ch_gb_if_held']:.0f} GB)")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
