"""Episodes held in their stored compact form: the in-RAM source of every sample.

An `EpisodeStore` keeps, for L layouts, the arrays of the dataset format (docs/generate.md)
as stored: labels uint8 (L,H,W), path float32 (L,S+1,2), frame_steps int16 (L,F) and the
bit-packed explored masks uint8 (L,F',H,ceil(W/8)) of the F' selected frames only. A
2,000-layout dataset with 20 frames is about 0.46 GB this way, against 70 GB as decoded 14-channel
float32 tensors; samples are decoded and encoded one at a time in the DataLoader workers.
The arrays are a few large NumPy buffers (no per-sample Python objects), so forked workers share
them copy-on-write without touching their pages.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from semsight_bench import semantics as sem
from semsight_bench.dataset.format import (
    DatasetFormatError,
    Manifest,
    ShardData,
    load_manifest,
    pack_explored,
    read_shard,
    unpack_explored,
)


def check_frames(frames: Sequence[int], num_frames: int, where: str) -> np.ndarray:
    """Validate recorded-frame indices against ``num_frames``; raise DatasetFormatError naming ``where``."""
    arr = np.asarray(list(frames), dtype=np.int64)
    if arr.size == 0:
        raise DatasetFormatError(f"{where}: no frames selected")
    bad = arr[(arr < 0) | (arr >= num_frames)]
    if bad.size:
        raise DatasetFormatError(f"{where}: frame index {int(bad[0])} outside the {num_frames} recorded "
                                 f"frames (0-{num_frames - 1})")
    if np.unique(arr).size != arr.size:
        raise DatasetFormatError(f"{where}: duplicate frame indices in {arr.tolist()}")
    return arr


@dataclass
class EpisodeStore:
    """Compact episodes of one split; sample i is (layout i // F', selected frame i % F')."""

    labels: np.ndarray  # (L,H,W) uint8
    path: np.ndarray  # (L,S+1,2) float32
    frame_steps: np.ndarray  # (L,F) int16, all recorded frames
    explored: np.ndarray  # (L,F',H,ceil(W/8)) uint8, selected frames only
    frames: np.ndarray  # (F',) int64 recorded-frame index of each kept frame
    layout_ids: np.ndarray  # (L,) str
    seeds: np.ndarray  # (L,) int64
    class_counts: np.ndarray  # (L,F',2,10) int32: pixels per class, all / unexplored (for query candidates)

    @property
    def num_layouts(self) -> int:
        return int(self.labels.shape[0])

    @property
    def shape(self) -> tuple[int, int]:
        return int(self.labels.shape[1]), int(self.labels.shape[2])

    def __len__(self) -> int:
        return self.num_layouts * int(self.frames.size)

    def locate(self, index: int) -> tuple[int, int]:
        """(layout, kept-frame position) of sample ``index``."""
        if not 0 <= index < len(self):
            raise IndexError(f"sample {index} outside 0..{len(self) - 1}")
        return divmod(int(index), int(self.frames.size))

    def explored_mask(self, layout: int, k: int) -> np.ndarray:
        """Unpacked (H,W) uint8 0/1 explored mask of kept frame position ``k``."""
        return np.unpackbits(self.explored[layout, k], axis=-1, count=self.shape[1])

    def step_of(self, layout: int, k: int) -> int:
        return int(self.frame_steps[layout, self.frames[k]])

    def nbytes(self) -> int:
        return sum(a.nbytes for a in (self.labels, self.path, self.frame_steps, self.explored, self.seeds,
                                      self.class_counts))

    def unexplored_class_frequencies(self) -> np.ndarray:
        """Fraction of unexplored pixels per class over the kept frames (the manifest's definition)."""
        counts = self.class_counts[:, :, 1].sum(axis=(0, 1), dtype=np.float64)
        total = counts.sum()
        return counts / total if total > 0 else counts

    @classmethod
    def from_shards(cls, shards: Sequence[ShardData], frames: Sequence[int] | None,
                    where: str = "episodes") -> EpisodeStore:
        """Concatenate in-memory shards (e.g. simulated on the fly), keeping only ``frames``."""
        if not shards:
            raise DatasetFormatError(f"{where}: no layouts")
        builder = _Builder(sum(s.num_layouts for s in shards), frames, where)
        for s in shards:
            builder.add(s, where)
        return builder.finish()

    @classmethod
    def from_directory(cls, data_dir: str | Path, split: str, frames: Sequence[int] | None,
                       manifest: Manifest | None = None, verify: bool = True) -> EpisodeStore:
        """Load one split of a `semsight-bench generate` directory, shard by shard.

        Memory peaks at the final arrays plus one decompressed shard: arrays are preallocated
        from the manifest's layout counts and each shard is copied in and dropped. Every shard
        is checked against its manifest entry (checksum with ``verify``, layout count, and the
        grid/step/frame shape shared by all shards).
        """
        data_dir = Path(data_dir)
        manifest = manifest if manifest is not None else load_manifest(data_dir)
        entries = manifest.shards_of(split)
        if not entries:
            raise DatasetFormatError(f"{data_dir / 'manifest.json'}: no shards for split {split!r}")
        builder = _Builder(sum(e.layouts for e in entries), frames, str(data_dir))
        for entry in entries:
            file = data_dir / entry.file
            shard = read_shard(file, entry.sha256 if verify else None)
            if shard.num_layouts != entry.layouts:
                raise DatasetFormatError(f"{file}: holds {shard.num_layouts} layouts but the manifest says "
                                         f"{entry.layouts}")
            builder.add(shard, str(file))
            del shard
        return builder.finish()


class _Builder:
    """Preallocates the store's arrays on the first shard and copies each shard in."""

    def __init__(self, total: int, frames: Sequence[int] | None, where: str) -> None:
        self.total, self.frames_arg, self.where = total, frames, where
        self.n = 0
        self.store: EpisodeStore | None = None

    def add(self, s: ShardData, where: str) -> None:
        if self.store is None:
            _, h, w = s.labels.shape
            nf = s.frame_steps.shape[1]
            frames = check_frames(range(nf) if self.frames_arg is None else self.frames_arg, nf, where)
            t = self.total
            self.store = EpisodeStore(
                labels=np.empty((t, h, w), np.uint8), path=np.empty((t, *s.path.shape[1:]), np.float32),
                frame_steps=np.empty((t, nf), np.int16),
                explored=np.empty((t, frames.size, h, s.explored.shape[3]), np.uint8), frames=frames,
                layout_ids=np.empty(t, dtype=f"<U{max(16, s.layout_ids.dtype.itemsize // 4)}"),
                seeds=np.empty(t, np.int64),
                class_counts=np.empty((t, frames.size, 2, sem.NUM_CLASSES), np.int32),
            )
        st = self.store
        expect = {"labels": st.labels.shape[1:], "path": st.path.shape[1:],
                  "frame_steps": st.frame_steps.shape[1:]}
        for name, shape in expect.items():
            got = getattr(s, name).shape[1:]
            if got != shape:
                raise DatasetFormatError(f"{where}: array '{name}' has per-layout shape {got}, other shards "
                                         f"have {shape}")
        n0, n1 = self.n, self.n + s.num_layouts
        if n1 > self.total:
            raise DatasetFormatError(f"{where}: more layouts than the manifest lists ({self.total})")
        st.labels[n0:n1] = s.labels
        st.path[n0:n1] = s.path
        st.frame_steps[n0:n1] = s.frame_steps
        st.explored[n0:n1] = s.explored[:, st.frames]
        if s.layout_ids.dtype.itemsize > st.layout_ids.dtype.itemsize:
            st.layout_ids = st.layout_ids.astype(s.layout_ids.dtype)
        st.layout_ids[n0:n1] = s.layout_ids
        st.seeds[n0:n1] = s.seeds
        st.class_counts[n0:n1] = frame_class_counts(s, st.frames)
        self.n = n1

    def finish(self) -> EpisodeStore:
        assert self.store is not None
        if self.n != self.total:
            raise DatasetFormatError(f"{self.where}: shards hold {self.n} layouts, the manifest lists "
                                     f"{self.total}")
        return self.store


def frame_class_counts(s: ShardData, frames: np.ndarray) -> np.ndarray:
    """(L,F',2,10) int32 pixel counts per class of each kept frame: all pixels, unexplored pixels.

    The unexplored counts come from the shard's ``unexplored_class_counts`` array (written by
    `generate`) when it has the expected (L,F,10) shape, else from one small matmul per layout.
    """
    n, f = s.num_layouts, frames.size
    out = np.empty((n, f, 2, sem.NUM_CLASSES), np.int32)
    codes = np.arange(sem.NUM_CLASSES, dtype=np.uint8)
    stored = s.extra.get("unexplored_class_counts")
    use_stored = stored is not None and stored.shape == (n, s.frame_steps.shape[1], sem.NUM_CLASSES)
    for li in range(n):
        out[li, :, 0] = np.bincount(s.labels[li].ravel(), minlength=sem.NUM_CLASSES)[: sem.NUM_CLASSES]
        if use_stored:
            out[li, :, 1] = stored[li, frames]
        else:
            onehot = (s.labels[li].reshape(1, -1) == codes[:, None]).astype(np.float32)
            explored = unpack_explored(s.explored[li, frames], s.width).reshape(f, -1)
            out[li, :, 1] = np.rint((~explored).astype(np.float32) @ onehot.T)
    return out


def shard_from_episode(labels: np.ndarray, path: np.ndarray, frame_steps: np.ndarray, explored: np.ndarray,
                       layout_id: str, seed: int) -> ShardData:
    """A one-layout `ShardData` from a simulated episode (explored (F,H,W) bool is bit-packed)."""
    return ShardData(labels=labels[None].astype(np.uint8), path=np.asarray(path, np.float32)[None],
                     frame_steps=np.asarray(frame_steps, np.int16)[None],
                     explored=pack_explored(explored)[None], layout_ids=np.array([layout_id]),
                     seeds=np.array([seed], np.int64))


__all__ = ["EpisodeStore", "check_frames", "shard_from_episode"]
