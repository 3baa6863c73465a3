"""Generate an episode dataset: floorplans -> frontier exploration -> manifest + `.npz` shards.

Determinism: the bytes of shard k depend only on the generation config and k, never on the
number of workers or the order in which shards finish. Layout i of a procedural dataset is the
plan of seed ``seed + i``; its episode uses ``derive_seed(seed, "episode", layout_seed)``;
layouts are assigned to splits by a seeded permutation, so no layout is in two splits.

Resumability: each finished shard is recorded (file, checksum) in ``.progress.json`` as soon as
its atomic write lands; ``manifest.json`` is written last. A rerun with the same config skips
shards whose checksum verifies and regenerates missing or corrupt ones; a rerun with a different
config is refused unless ``overwrite`` is set.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import multiprocessing as mp
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from semsight_bench import semantics as sem
from semsight_bench.dataset import format as fmt
from semsight_bench.errors import UserError
from semsight_bench.floorplans.frame import (
    FrameConfig,
    check_fits,
    jittered_offset,
    on_canvas,
    paste,
    robot_offset,
    trim,
)
from semsight_bench.floorplans.procedural import ProceduralConfig, generate_floorplan
from semsight_bench.floorplans.r2v import load_r2v
from semsight_bench.floorplans.rplan import load_rplan
from semsight_bench.floorplans.types import Floorplan
from semsight_bench.seeding import derive_seed, rng_for
from semsight_bench.sim import SimConfig, run_exploration
from semsight_bench.sim.explorer import draw_start

PROGRESS_NAME = ".progress.json"
SOURCES = ("procedural", "rplan", "r2v")
#: Extra per-shard array: unexplored-pixel class counts per (layout, frame), for class frequencies.
COUNTS_ARRAY = "unexplored_class_counts"


@dataclass(frozen=True)
class GenerateConfig:
    """Everything that determines the dataset's bytes (worker count and paths excluded)."""

    source: str = "procedural"
    layouts: int = 2000
    seed: int = 0
    splits: tuple[float, float, float] = (0.8, 0.1, 0.1)
    layouts_per_shard: int = 50
    freq_frames: int = 10
    sim: dict[str, Any] = field(default_factory=dict)
    frame: dict[str, Any] = field(default_factory=dict)  # FrameConfig fields; empty: the default robot frame
    procedural: dict[str, Any] | None = None
    rplan_files: tuple[str, ...] = ()  # absolute paths, rplan source only
    skipped_files: tuple[str, ...] = ()
    r2v_dir: str | None = None  # absolute dataset root (layout ids are relative to it), r2v source only
    r2v_files: tuple[str, ...] = ()  # absolute paths of the accepted plans, r2v source only
    skip_reasons: tuple[str, ...] = ()  # one-line reason per skipped file (r2v), same order as skipped_files

    def validate(self) -> None:
        if self.source not in SOURCES:
            raise UserError(f"generate: source must be one of {', '.join(SOURCES)}, got {self.source!r}")
        if self.layouts < 1:
            raise UserError(f"generate: layouts must be >= 1, got {self.layouts}")
        if self.layouts_per_shard < 1:
            raise UserError(f"generate: layouts_per_shard must be >= 1, got {self.layouts_per_shard}")
        if len(self.splits) != 3 or any(s < 0 for s in self.splits) or not (
                np.isclose(sum(self.splits), 1.0) or _split_counts(self.splits, self.layouts) is not None):
            raise UserError("generate: splits must be three non-negative fractions summing to 1 or three "
                            f"layout counts summing to layouts ({self.layouts}), got {list(self.splits)}")
        if self.freq_frames < 1:
            raise UserError(f"generate: freq_frames must be >= 1, got {self.freq_frames}")
        FrameConfig.from_dict(self.frame)
        if self.source == "rplan" and len(self.rplan_files) < self.layouts:
            raise UserError(f"generate: {self.layouts} layouts requested but only {len(self.rplan_files)} "
                            "RPLAN files")
        if self.source == "r2v":
            if not self.r2v_dir:
                raise UserError("generate: source r2v needs r2v_dir (the dataset root)")
            if len(self.r2v_files) < self.layouts:
                raise UserError(f"generate: {self.layouts} layouts requested but only {len(self.r2v_files)} "
                                "accepted R2V files")

    def to_json(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["frame"] = FrameConfig.from_dict(self.frame).to_dict()  # defaults spelt out: the manifest says it
        if self.source != "r2v":  # keep configs of the other sources (and their stored manifests) unchanged
            for key in ("r2v_dir", "r2v_files", "skip_reasons"):
                d.pop(key)
        # JSON-normal form (tuples -> lists) so stored and new configs compare equal
        return json.loads(json.dumps(d))


@dataclass(frozen=True)
class ShardTask:
    """One shard to produce: its file name, split and the dataset indices of its layouts."""

    file: str
    split: str
    indices: tuple[int, ...]


def _split_counts(splits: Sequence[float], num_layouts: int) -> list[int] | None:
    """``splits`` as layout counts when they are whole numbers summing to ``num_layouts`` (> 1), else None."""
    if num_layouts > 1 and all(float(s).is_integer() for s in splits) and sum(splits) == num_layouts:
        return [int(s) for s in splits]
    return None


def split_assignment(num_layouts: int, fractions: Sequence[float], seed: int) -> list[str]:
    """Split name per layout index: a seeded permutation cut at the given fractions (or layout counts)."""
    order = rng_for(seed, "split").permutation(num_layouts)
    counts = _split_counts(fractions, num_layouts)
    if counts is None:
        exact = np.asarray(fractions, dtype=np.float64) * num_layouts
        counts = np.floor(exact + 1e-9).astype(int)
        # largest-remainder rounding (ties: train, val, test order), so small datasets still get val/test
        # layouts
        for k in np.argsort(-(exact - counts), kind="stable")[: num_layouts - counts.sum()]:
            counts[k] += 1
    return np.repeat(fmt.SPLITS, counts)[np.argsort(order)].tolist()  # layout order[k] gets the k-th name


def plan_shards(config: GenerateConfig) -> list[ShardTask]:
    """The shard list: each split's layouts in index order, chunked by ``layouts_per_shard``."""
    names = split_assignment(config.layouts, config.splits, config.seed)
    tasks = []
    for split in fmt.SPLITS:
        idx = [i for i, s in enumerate(names) if s == split]
        for k in range(0, len(idx), config.layouts_per_shard):
            chunk = tuple(idx[k : k + config.layouts_per_shard])
            tasks.append(ShardTask(f"{split}-{k // config.layouts_per_shard:04d}.npz", split, chunk))
    return tasks


def layout_seed(config: GenerateConfig, index: int) -> int:
    """Floorplan seed of layout ``index`` (procedural: ``seed + index``; rplan, r2v: the index)."""
    return config.seed + index if config.source == "procedural" else index


def episode_seed(config: GenerateConfig, index: int) -> int:
    """Exploration-episode seed of layout ``index``; the streaming datamodule uses the same rule."""
    return derive_seed(config.seed, "episode", layout_seed(config, index))


def load_layout(config: GenerateConfig, index: int):
    """The Floorplan of dataset layout ``index``."""
    if config.source == "procedural":
        pcfg = ProceduralConfig(**config.procedural) if config.procedural else None
        return generate_floorplan(layout_seed(config, index), pcfg)
    if config.source == "r2v":
        return load_r2v(config.r2v_files[index], root=config.r2v_dir, max_extent=None)  # accepted by the scan
    return load_rplan(config.rplan_files[index])


def build_shard(config: GenerateConfig, task: ShardTask) -> fmt.ShardData:
    """Simulate every layout of ``task`` and assemble its arrays (pure function of config and task)."""
    sim_cfg = SimConfig.from_dict(config.sim)
    frame = FrameConfig.from_dict(config.frame)
    rows = []
    for index in task.indices:
        plan, ep = explore_in_frame(load_layout(config, index), sim_cfg, frame, episode_seed(config, index))
        rows.append((plan.labels, ep.path.astype(np.float32), np.asarray(ep.frame_steps, dtype=np.int16),
                     fmt.pack_explored(ep.explored), plan.id,
                     unexplored_class_counts(plan.labels, ep.explored)))
    labels, paths, steps, explored, ids, counts = zip(*rows, strict=True)
    return fmt.ShardData(labels=np.stack(labels), path=np.stack(paths), frame_steps=np.stack(steps),
                         explored=np.stack(explored), layout_ids=np.array(ids),
                         seeds=np.array([layout_seed(config, i) for i in task.indices], dtype=np.int64),
                         extra={COUNTS_ARRAY: np.stack(counts)})


def explore_in_frame(plan: Floorplan, sim_cfg, frame: FrameConfig, seed: int):
    """(placed plan, Episode): ``plan`` trimmed, placed by ``frame`` and explored from the episode's start.

    The start is drawn on the trimmed plan with ``seed`` (the explorer's rule and stream: start, then
    heading), so the robot frame can put it at the canvas centre before the episode runs.
    """
    if frame.kind == "centred":
        placed = on_canvas(plan, frame)
        return placed, run_exploration(placed, sim_cfg, seed=seed)
    trimmed = trim(plan)
    check_fits(trimmed, frame)
    rng = np.random.default_rng(int(seed))
    start = draw_start(trimmed, sim_cfg.robot_radius, rng)
    heading = float(rng.uniform(-np.pi, np.pi))
    offset = robot_offset(start, frame)
    if frame.jitter:
        offset = jittered_offset(offset, trimmed.shape, frame, rng)
    placed = paste(trimmed, frame.canvas, offset)
    on_placed = (start[0] + offset[0], start[1] + offset[1])  # the canvas centre unless jittered
    return placed, run_exploration(placed, sim_cfg, seed=seed, start=on_placed, heading=heading)


def unexplored_class_counts(labels: np.ndarray, explored: np.ndarray) -> np.ndarray:
    """(F, C) int64 counts of each class among the unexplored pixels of each frame (one small matmul)."""
    onehot = (labels.reshape(1, -1) == np.arange(sem.NUM_CLASSES, dtype=np.uint8)[:, None]).astype(np.float32)
    unexplored = (~explored).reshape(explored.shape[0], -1).astype(np.float32)
    return np.rint(unexplored @ onehot.T).astype(np.int64)


def _run_task(args: tuple[GenerateConfig, ShardTask, str]) -> tuple[str, str]:
    config, task, out_dir = args
    data = build_shard(config, task)
    sha = fmt.write_shard(Path(out_dir) / task.file, data)
    return task.file, sha


def _existing_record(out: Path) -> tuple[dict[str, Any] | None, dict[str, str]]:
    """(stored config, {file: sha256}) from a finished manifest or an interrupted run's progress file."""
    if (out / fmt.MANIFEST_NAME).is_file():
        manifest = fmt.load_manifest(out)
        return manifest.config, {s.file: s.sha256 for s in manifest.shards}
    progress = fmt.read_json_file(out / PROGRESS_NAME, None, UserError, "; use --overwrite to start again")
    if progress is None:
        return None, {}
    return progress.get("config"), dict(progress.get("shards", {}))


def class_frequencies(out: Path, tasks: Sequence[ShardTask], shas: dict[str, str],
                      freq_frames: int) -> list[float]:
    """Class frequencies over unexplored pixels of the first ``freq_frames`` frames of train layouts."""
    total = np.zeros(sem.NUM_CLASSES, dtype=np.float64)
    for task in tasks:
        if task.split != "train":
            continue
        shard = fmt.read_shard(out / task.file, sha256=shas[task.file])
        total += shard.extra[COUNTS_ARRAY][:, :freq_frames].sum(axis=(0, 1))
    return (total / total.sum()).tolist() if total.sum() > 0 else [0.0] * sem.NUM_CLASSES


@dataclass
class GenerateReport:
    """What `generate_dataset` did: shards in all, reused (checksum verified), written, and the time taken."""

    out: Path
    shards_total: int
    shards_reused: int
    shards_written: int
    seconds: float


def generate_dataset(config: GenerateConfig, out: str | os.PathLike, workers: int = 1,
                     overwrite: bool = False, progress: bool = True,
                     on_shard: Callable[[str], None] | None = None) -> GenerateReport:
    """Generate (or finish, or verify) the dataset of ``config`` in ``out``; see the module docstring."""
    config.validate()
    if workers < 1:
        raise UserError(f"generate: workers must be >= 1, got {workers}")
    SimConfig.from_dict(config.sim).validate()
    t0 = time.perf_counter()
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UserError(f"{out}: exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    cfg_json = config.to_json()
    if overwrite:
        for p in [*out.glob("*.npz"), out / fmt.MANIFEST_NAME, out / PROGRESS_NAME]:
            p.unlink(missing_ok=True)
    stored_cfg, recorded = _existing_record(out)
    if stored_cfg is not None and stored_cfg != cfg_json:
        keys = sorted(k for k in set(stored_cfg) | set(cfg_json) if stored_cfg.get(k) != cfg_json.get(k))
        raise UserError(f"{out}: holds a dataset made with a different config (differs in: "
                        f"{', '.join(keys[:5]) or '(unknown)'}); use another --out or --overwrite to start "
                        "again")
    tasks = plan_shards(config)
    done = {t.file: recorded[t.file] for t in tasks if recorded.get(t.file) and (out / t.file).is_file()
            and fmt.sha256_file(out / t.file) == recorded[t.file]}
    todo = [t for t in tasks if t.file not in done]
    reused = len(done)

    def record(file: str, sha: str) -> None:
        done[file] = sha
        fmt.atomic_write_bytes(out / PROGRESS_NAME,
                               json.dumps({"config": cfg_json, "shards": done}, indent=1).encode())
        if on_shard is not None:
            on_shard(file)

    if todo:
        # the dataset is incomplete until the manifest lands
        (out / fmt.MANIFEST_NAME).unlink(missing_ok=True)
        args = [(config, t, str(out)) for t in todo]
        ctx = mp.get_context("spawn" if sys.platform == "darwin" else "fork")
        with (tqdm(total=len(tasks), initial=reused, unit="shard", desc="generate", file=sys.stderr,
                   disable=not progress) as bar,
              ctx.Pool(min(workers, len(todo))) if workers > 1 else contextlib.nullcontext() as pool):
            for file, sha in pool.imap_unordered(_run_task, args) if pool else map(_run_task, args):
                record(file, sha)
                bar.update(1)
    freqs = class_frequencies(out, tasks, done, config.freq_frames)
    shard_infos = [fmt.ShardInfo(t.file, t.split, len(t.indices), done[t.file]) for t in tasks]
    manifest = fmt.Manifest(config=cfg_json, shards=shard_infos, class_frequencies=freqs)
    fmt.write_manifest(out, manifest)
    (out / PROGRESS_NAME).unlink(missing_ok=True)
    return GenerateReport(out, len(tasks), reused, len(todo), time.perf_counter() - t0)
