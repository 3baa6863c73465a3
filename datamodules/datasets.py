"""Torch datasets over compact episodes: map-style frames (cached) and on-the-fly streaming.

`FrameDataset` serves the frames of an `EpisodeStore` and implements ``__getitems__`` so a
DataLoader worker builds a whole batch in one shared-memory allocation (pair it with
`passthrough_collate`). `StreamingTrainDataset` is an IterableDataset that simulates layouts and
episodes inside the workers and yields ready batches (use it with ``batch_size=None``).

Seeding. Streaming layout g of the training stream uses floorplan seed
``derive_seed(seed, "stream-train", g) % 2**31`` and episode seed
``derive_seed(seed, "episode", layout_seed)`` (the `generate` rule), so a layout is a pure
function of (seed, g) whatever the worker count. Epoch e covers g in [e*N, (e+1)*N) (N =
``layouts_per_epoch``); stream s = rank * num_workers + worker takes every (world * workers)-th
g, so ranks and workers see disjoint layouts. The frame interleaving and training queries of a
stream come from ``rng_for(seed, "stream-train-rng", epoch, rank, worker)``: distinct per worker,
rank and epoch, and reproducible.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, IterableDataset, get_worker_info

from datamodules.augment import AugmentConfig
from datamodules.samples import SampleWriter, alloc_compact_batch, expand_batch, numpy_views
from datamodules.store import EpisodeStore, shard_from_episode
from semsight_bench.dataset.format import ShardData
from semsight_bench.dataset.generate import explore_in_frame
from semsight_bench.floorplans.frame import FrameConfig
from semsight_bench.floorplans.procedural import generate_floorplan
from semsight_bench.seeding import derive_seed, rng_for

SEED_MODULUS = 2**31


def passthrough_collate(batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """Collate for `FrameDataset.__getitems__`, which already returns a batch."""
    return batch


class FrameDataset(Dataset):
    """The frames of an `EpisodeStore` as samples; training draws augmentation and queries at random.

    ``compact`` batches are expanded later (`expand_batch`, on the device); otherwise full
    contract batches are built here.
    """

    def __init__(self, store: EpisodeStore, augment: AugmentConfig | None, train: bool, seed: int = 0,
                 compact: bool = True, early_states: float = 0.0, sim: Any = None) -> None:
        self.store = store
        self.writer = SampleWriter(augment, train, early_states, sim)
        self.seed = seed
        self.compact = compact
        self._rng: np.random.Generator | None = None
        self._rng_pid: int | None = None

    def __len__(self) -> int:
        return len(self.store)

    def _rng_here(self) -> np.random.Generator | None:
        """This process's generator, from torch's per-worker seed (reproducible with a seeded loader)."""
        if self.writer.augment is None and not self.writer.train:
            return None
        if self._rng is None or self._rng_pid != os.getpid():
            info = get_worker_info()
            torch_seed = (info.seed if info is not None else torch.initial_seed()) & 0xFFFFFFFF
            self._rng, self._rng_pid = rng_for(self.seed, "frames", torch_seed), os.getpid()
        return self._rng

    def __getitems__(self, indices: Sequence[int]) -> dict[str, torch.Tensor]:
        h, w = self.writer.out_shape(self.store)
        batch = alloc_compact_batch(len(indices), h, w, shared=self.compact and get_worker_info() is not None)
        views = numpy_views(batch)
        rng = self._rng_here()
        for b, i in enumerate(indices):
            layout, k = self.store.locate(int(i))
            self.writer.write(self.store, layout, k, views, b, rng)
        return batch if self.compact else expand_batch(batch)

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        """One sample without the batch dimension."""
        return {k: v[0] for k, v in self.__getitems__([index]).items()}


@dataclass(frozen=True)
class StreamSpec:
    """What a streaming dataset simulates: generator configs and the base seed."""

    seed: int
    sim: Any  # semsight_bench.sim.SimConfig
    procedural: Any  # semsight_bench.floorplans.procedural.ProceduralConfig | None
    frame: FrameConfig = FrameConfig()


def simulate_shard(spec: StreamSpec, layout_seed: int) -> ShardData:
    """One procedural layout and its exploration episode (the `generate` rule) as a one-layout shard."""
    plan, episode = explore_in_frame(generate_floorplan(int(layout_seed), spec.procedural), spec.sim,
                                     spec.frame, derive_seed(spec.seed, "episode", int(layout_seed)))
    return shard_from_episode(plan.labels, episode.path, episode.frame_steps, episode.explored, plan.id,
                              int(layout_seed))


def simulate_layout(spec: StreamSpec, layout_seed: int, frames: Sequence[int] | None = None) -> EpisodeStore:
    """One simulated layout as a store keeping ``frames`` (all recorded frames by default)."""
    return EpisodeStore.from_shards([simulate_shard(spec, layout_seed)], frames,
                                    where=f"layout seed {layout_seed}")


def simulate_layouts(spec: StreamSpec, layout_seeds: Sequence[int],
                     frames: Sequence[int] | None) -> EpisodeStore:
    """A fixed, in-memory set of layouts (streaming val/test)."""
    shards = [simulate_shard(spec, s) for s in layout_seeds]
    return EpisodeStore.from_shards(shards, frames, where="streaming evaluation set")


def train_layout_seed(seed: int, g: int) -> int:
    """Floorplan seed of global streaming-training layout ``g``."""
    return derive_seed(seed, "stream-train", g) % SEED_MODULUS


def eval_layout_seeds(seed: int, split: str, n: int) -> list[int]:
    """The fixed floorplan seeds of the streaming ``split`` ("val"/"test") set."""
    return [derive_seed(seed, f"stream-{split}", i) % SEED_MODULUS for i in range(n)]


class StreamingTrainDataset(IterableDataset):
    """Endless-data training: simulates ``layouts_per_epoch`` layouts per epoch across ranks and workers.

    Yields ready batches of ``batch_size`` (the last one of a stream may be smaller). Frames of
    the most recent ``buffer_layouts`` layouts are interleaved at random so a batch mixes layouts.
    ``exclude`` holds floorplan seeds never used for training (the val/test sets).
    """

    def __init__(self, spec: StreamSpec, frames: Sequence[int], batch_size: int,
                 augment: AugmentConfig | None, layouts_per_epoch: int, buffer_layouts: int = 4,
                 exclude: Sequence[int] = (), rank: int = 0, world_size: int = 1, compact: bool = True,
                 early_states: float = 0.0) -> None:
        self.spec = spec
        self.compact = compact
        self.frames = list(frames)
        self.batch_size = batch_size
        self.writer = SampleWriter(augment, train=True, early_states=early_states, sim=spec.sim)
        self.layouts_per_epoch = layouts_per_epoch
        self.buffer_layouts = max(1, buffer_layouts)
        self.exclude = frozenset(int(s) for s in exclude)
        self.rank, self.world_size = rank, world_size
        self.loader_epochs = 0  # incremented in the main process by `EpochDataLoader`
        self._local_iters = 0  # incremented by every __iter__ on this copy

    def current_epoch(self) -> int:
        """Epoch of the iteration being started (same whether workers are persistent or not)."""
        if get_worker_info() is None:
            return self._local_iters
        return max(self.loader_epochs - 1, 0) + self._local_iters

    def stream_layouts(self, epoch: int, rank: int, worker: int, num_workers: int) -> list[int]:
        """Global layout numbers g of one stream in one epoch."""
        streams = self.world_size * num_workers
        s = rank * num_workers + worker
        start = epoch * self.layouts_per_epoch
        return list(range(start + s, start + self.layouts_per_epoch, streams))

    def __iter__(self) -> Iterator[dict[str, torch.Tensor]]:
        epoch = self.current_epoch()
        self._local_iters += 1
        info = get_worker_info()
        worker, num_workers = (info.id, info.num_workers) if info is not None else (0, 1)
        rng = rng_for(self.spec.seed, "stream-train-rng", epoch, self.rank, worker)
        pending: list[tuple[EpisodeStore, int, int]] = []  # (store, kept frame, layout seed)
        layouts = iter(self.stream_layouts(epoch, self.rank, worker, num_workers))
        exhausted = False
        while True:
            while not exhausted and len(pending) < self.buffer_layouts * len(self.frames):
                g = next(layouts, None)
                if g is None:
                    exhausted = True
                    break
                layout_seed = train_layout_seed(self.spec.seed, g)
                if layout_seed in self.exclude:
                    continue
                store = simulate_layout(self.spec, layout_seed, self.frames)
                pending.extend((store, k, layout_seed) for k in range(len(self.frames)))
            if not pending:
                return
            n = min(self.batch_size, len(pending)) if exhausted else self.batch_size
            if len(pending) < n:
                continue
            h, w = self.writer.out_shape(pending[0][0])
            batch = alloc_compact_batch(n, h, w, shared=self.compact and info is not None)
            views = numpy_views(batch)
            for b in range(n):
                store, k, layout_seed = pending.pop(int(rng.integers(len(pending))))
                self.writer.write(store, 0, k, views, b, rng, layout_index=layout_seed)
            yield batch if self.compact else expand_batch(batch)


class EpochDataLoader(DataLoader):
    """A DataLoader that tells a `StreamingTrainDataset` how many iterations it has started."""

    def __iter__(self):
        if isinstance(self.dataset, StreamingTrainDataset):
            self.dataset.loader_epochs += 1
        return super().__iter__()
