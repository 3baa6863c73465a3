"""A fast synthetic episode dataset in the real on-disk format, for tests and loader benchmarks.

Layouts are a rectangular footprint (exterior wall, outside around it) cut into a grid of rooms
by interior walls with door gaps; the "episode" is a random walk inside the footprint and the
explored mask of a frame is the path so far dilated by a sensor radius, clipped to the
footprint. It has the shapes, dtypes, sparsity and compressibility of real data at a fraction of
the simulator's cost; it is not a substitute for `semsight-bench generate` in experiments.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from semsight_bench import semantics as sem
from semsight_bench.dataset.format import (
    Manifest,
    ShardData,
    ShardInfo,
    pack_explored,
    write_manifest,
    write_shard,
)
from semsight_bench.seeding import rng_for

_ROOMS = np.array([sem.BEDROOM, sem.LIVING_ROOM, sem.KITCHEN, sem.BATHROOM, sem.BEDROOM, sem.BALCONY,
                   sem.STORAGE])


def synthetic_layout(rng: np.random.Generator, size: int = 256, steps: int = 200, num_frames: int = 20,
                     range_px: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(labels (H,W) uint8, path (S+1,2) float32, frame_steps (F,) int16, explored (F,H,W) bool)."""
    labels = np.full((size, size), sem.OUTSIDE, np.uint8)
    room = max(6, size // 12)  # smallest room side
    door = max(3, size // 20)
    r0, c0 = rng.integers(size // 8, size // 4, 2)
    r1, c1 = size - rng.integers(size // 8, size // 4, 2)
    labels[r0:r1, c0:c1] = sem.WALL
    rows = np.sort(rng.choice(np.arange(r0 + room, r1 - room), 2, replace=False))
    cols = np.sort(rng.choice(np.arange(c0 + room, c1 - room), 2, replace=False))
    rb, cb = [r0 + 3, *rows, r1 - 3], [c0 + 3, *cols, c1 - 3]
    for i in range(3):
        for j in range(3):
            labels[rb[i] + 1:rb[i + 1] - 1, cb[j] + 1:cb[j + 1] - 1] = _ROOMS[rng.integers(_ROOMS.size)]
    labels[rb[1]:rb[2], cb[1]:cb[2]] = sem.LIVING_ROOM
    for r in rows:  # doorways through horizontal interior walls
        for j in range(3):
            c = int(rng.integers(cb[j] + 2, max(cb[j] + 3, cb[j + 1] - door - 2)))
            labels[r - 1:r + 1, c:c + door] = sem.DOORWAY
    for c in cols:
        for i in range(3):
            r = int(rng.integers(rb[i] + 2, max(rb[i] + 3, rb[i + 1] - door - 2)))
            labels[r:r + door, c - 1:c + 1] = sem.DOORWAY
    labels[r0:r0 + 3, (c0 + c1) // 2:(c0 + c1) // 2 + door] = sem.ENTRANCE_DOOR
    range_px = range_px if range_px is not None else max(4, size // 6)
    inside = sem.traversable_mask(labels)
    pos = np.array([(rb[1] + rb[2]) / 2, (cb[1] + cb[2]) / 2])
    path = np.empty((steps + 1, 2), np.float32)
    heading = rng.uniform(0, 2 * np.pi)
    for t in range(steps + 1):
        path[t] = pos
        heading += rng.normal(0, 0.6)
        nxt = pos + max(1.0, size / 64) * np.array([np.sin(heading), np.cos(heading)])
        rr, cc = int(nxt[0] + 0.5), int(nxt[1] + 0.5)
        if 0 <= rr < size and 0 <= cc < size and inside[rr, cc]:
            pos = nxt
        else:
            heading += np.pi
    frame_steps = np.linspace(steps // num_frames, steps, num_frames).astype(np.int16)
    pts = np.floor(path[:, ::-1] + 0.5).astype(np.int32)
    explored = np.zeros((num_frames, size, size), bool)
    seen = np.zeros((size, size), np.uint8)
    done = 0
    for k, step in enumerate(frame_steps):
        seg = pts[max(done - 1, 0):step + 1].reshape(-1, 1, 2)
        cv2.polylines(seen, [seg], False, 1, 2 * range_px, cv2.LINE_8)
        done = int(step) + 1
        explored[k] = (seen > 0) & (labels != sem.OUTSIDE)
    return labels, path, frame_steps, explored


def write_synthetic_dataset(out: str | Path, layouts: int, layouts_per_shard: int = 50, seed: int = 0,
                            size: int = 256, steps: int = 200, num_frames: int = 20,
                            split_fractions: tuple[float, float, float] = (0.8, 0.1, 0.1)) -> Manifest:
    """Write a synthetic dataset (manifest + shards, split by layout) and return its manifest."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    n_train = int(round(layouts * split_fractions[0]))
    n_val = int(round(layouts * split_fractions[1]))
    bounds = {"train": (0, n_train), "val": (n_train, n_train + n_val), "test": (n_train + n_val, layouts)}
    shards: list[ShardInfo] = []
    counts = np.zeros(sem.NUM_CLASSES, np.float64)
    for split, (a, b) in bounds.items():
        for s0 in range(a, b, layouts_per_shard):
            ids = range(s0, min(b, s0 + layouts_per_shard))
            parts = [synthetic_layout(rng_for(seed, "synthetic", i), size, steps, num_frames) for i in ids]
            data = ShardData(labels=np.stack([p[0] for p in parts]), path=np.stack([p[1] for p in parts]),
                             frame_steps=np.stack([p[2] for p in parts]),
                             explored=pack_explored(np.stack([p[3] for p in parts])),
                             layout_ids=np.array([f"synthetic-{i:06d}" for i in ids]),
                             seeds=np.array(list(ids), np.int64))
            if split == "train":
                for lab, _, _, exp in parts:
                    for e in exp[: min(10, num_frames)]:
                        counts += np.bincount(lab[~e], minlength=sem.NUM_CLASSES)
            name = f"{split}-{s0:06d}.npz"
            shards.append(ShardInfo(name, split, len(ids), write_shard(out / name, data)))
    freqs = (counts / counts.sum()).tolist() if counts.sum() > 0 else [0.0] * sem.NUM_CLASSES
    manifest = Manifest(config={"source": "synthetic", "layouts": layouts, "seed": seed,
                                "splits": list(split_fractions), "sim": None, "procedural": None,
                                "layouts_per_shard": layouts_per_shard},
                        shards=shards, class_frequencies=freqs)
    write_manifest(out, manifest)
    return manifest
