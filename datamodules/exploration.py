"""`ExplorationDataModule`: SemSight samples from cached shards or simulated on the fly.

Select it in LightningCLI with ``--data ExplorationDataModule --data.data_dir data/semsight``.
Every batch is a dict (see `datamodules.samples`): ``x`` float32 (B,14,H,W), ``labels`` int64,
``explored`` bool, ``query`` int64, ``target`` float32, ``layout_index`` int64, ``frame`` int64.

* ``cached``: reads a `semsight-bench generate` directory split by split, keeping the arrays in
  their stored compact form (`EpisodeStore`); samples are decoded, augmented and encoded per
  batch inside the DataLoader workers.
* ``streaming``: training layouts and episodes are simulated inside the workers
  (`StreamingTrainDataset`), so no disk is needed; val/test are a fixed seeded set of layouts
  simulated once in `setup` and held compactly in memory, so numbers compare across runs.

A stored frame and the same frame simulated on the fly encode to identical tensors: both go
through `SampleWriter` from the same compact arrays.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Literal

import lightning.pytorch as pl
import numpy as np
import torch
from torch.utils.data import DataLoader

from datamodules.augment import AugmentConfig
from datamodules.datasets import (
    EpochDataLoader,
    FrameDataset,
    StreamingTrainDataset,
    StreamSpec,
    eval_layout_seeds,
    passthrough_collate,
    simulate_layout,
    simulate_layouts,
    train_layout_seed,
)
from datamodules.samples import expand_batch
from datamodules.store import EpisodeStore
from semsight_bench import semantics as sem
from semsight_bench.dataset.format import DatasetFormatError, Manifest, load_manifest
from semsight_bench.encoding import encode_input
from semsight_bench.errors import UserError
from semsight_bench.floorplans.frame import FrameConfig, frame_of
from semsight_bench.floorplans.procedural import ProceduralConfig, generate_floorplan
from semsight_bench.seeding import derive_seed
from semsight_bench.sim import SimConfig

DEFAULT_TRAIN_FRAMES = tuple(range(10))
#: Recorded frames evaluated by val/test/predict unless ``eval_frames`` says otherwise (protocol v2:
#: the first 10, steps 10-100; a dataset with fewer recorded frames evaluates all of them).
DEFAULT_EVAL_FRAMES = tuple(range(10))


def class_weights_from_frequencies(freqs: list[float] | np.ndarray) -> torch.Tensor:
    """w_c = f_c^-1/2 normalised to mean 1 (float32 (10,)).

    Classes with zero (or non-finite) frequency get the largest weight of the observed classes
    (they are at least as rare) instead of inf; all-zero frequencies give all-ones weights.
    """
    f = np.asarray(freqs, dtype=np.float64)
    if f.shape != (sem.NUM_CLASSES,):
        raise UserError(f"class frequencies: expected {sem.NUM_CLASSES} values, got shape {f.shape}")
    if np.any(f < 0):
        raise UserError(f"class frequencies: negative value {float(f[f < 0][0])}")
    ok = np.isfinite(f) & (f > 0)
    if not ok.any():
        return torch.ones(sem.NUM_CLASSES, dtype=torch.float32)
    w = np.zeros_like(f)
    w[ok] = 1.0 / np.sqrt(f[ok] / f[ok].sum())
    w[~ok] = w[ok].max()
    return torch.from_numpy((w / w.mean()).astype(np.float32))


class ExplorationDataModule(pl.LightningDataModule):
    """SemSight training/evaluation samples (docs/data.md), cached or streaming.

    Args:
        data_dir: a `semsight-bench generate` output directory. Required for ``cached``; in
            ``streaming`` mode optional: its manifest then provides the sim/procedural configs
            and class frequencies.
        mode: ``"cached"`` (read shards) or ``"streaming"`` (simulate training data on the fly).
        batch_size: samples per batch (per rank).
        num_workers: DataLoader worker processes (0 = load in the main process).
        persistent_workers: keep workers alive between epochs (ignored when num_workers = 0).
        pin_memory: pin batches for faster host-to-GPU copies.
        train_frames: recorded-frame indices used for training (default the first 10, as the paper).
        eval_frames: recorded-frame indices used for val/test/predict (default the first 10, as
            protocol v2 evaluates; all recorded frames when there are fewer).
        augment: random rotation/flip/crop on training batches (never on val/test).
        rotation_deg: rotation angles are uniform in [-rotation_deg, rotation_deg] (paper: 180).
        hflip_prob: probability of a horizontal flip.
        crop_size: side of the random training crop (paper: 256); applies only with ``augment``.
        crop_padding: the crop window may extend this many px beyond each canvas border
            (0 with crop_size = canvas size is the paper's setting: no shift).
        class_weights: 10 loss weights overriding the manifest-derived ones.
        verify_checksums: check each shard's sha256 against the manifest when loading.
        compact_batches: workers send one packed byte per pixel and `on_after_batch_transfer`
            expands it into the full batch on the device (70x less inter-process and
            host-to-device traffic). Lightning calls the hook itself; when iterating a loader by hand, pass
            each batch through `expand` (or set this to False to get full batches from the loader).
        procedural: streaming: ProceduralConfig fields (default: the manifest's, else defaults).
        sim: streaming: SimConfig fields (default: the manifest's, else defaults).
        layouts_per_epoch: streaming: training layouts simulated per epoch (all ranks together).
        buffer_layouts: streaming: frames of this many recent layouts are shuffled together.
        val_layouts: streaming: size of the fixed validation set.
        test_layouts: streaming: size of the fixed test set.
        seed: base seed of the streaming sets, shuffling and augmentation.
        early_states: probability that a training sample is replaced by the same episode at a uniformly
            random step in [0, its frame's step], the explored mask replayed from the stored path
            (`semsight_bench.sim.replay`): training sees the early states navigation asks about (steps
            0-9 are before the first recorded frame) without moving the recorded frames.
    """

    def __init__(self, data_dir: str | None = None, mode: Literal["cached", "streaming"] = "cached",
                 batch_size: int = 8, num_workers: int = 2, persistent_workers: bool = True,
                 pin_memory: bool = False, train_frames: list[int] | None = None,
                 eval_frames: list[int] | None = None, augment: bool = True, rotation_deg: float = 180.0,
                 hflip_prob: float = 0.5, crop_size: int = 256, crop_padding: int = 0,
                 class_weights: list[float] | None = None, verify_checksums: bool = True,
                 compact_batches: bool = True, procedural: dict[str, Any] | None = None,
                 sim: dict[str, Any] | None = None, layouts_per_epoch: int = 2000, buffer_layouts: int = 4,
                 val_layouts: int = 50, test_layouts: int = 50, seed: int = 0,
                 early_states: float = 0.0) -> None:
        super().__init__()
        self.save_hyperparameters()
        if mode not in ("cached", "streaming"):
            raise UserError(f"data.mode: {mode!r} is not one of cached, streaming")
        if mode == "cached" and not data_dir:
            raise UserError("data.data_dir: required in cached mode (a `semsight-bench generate` output "
                            "directory)")
        for name, value, lo in (("batch_size", batch_size, 1), ("num_workers", num_workers, 0),
                                ("layouts_per_epoch", layouts_per_epoch, 1),
                                ("buffer_layouts", buffer_layouts, 1), ("val_layouts", val_layouts, 1),
                                ("test_layouts", test_layouts, 1)):
            if not isinstance(value, int) or isinstance(value, bool) or value < lo:
                raise UserError(f"data.{name}: must be an integer >= {lo}, got {value!r}")
        for name, frames in (("train_frames", train_frames), ("eval_frames", eval_frames)):
            if frames is not None and (not frames or any((not isinstance(f, int)) or f < 0 for f in frames)
                                       or len(set(frames)) != len(frames)):
                raise UserError(f"data.{name}: must be a non-empty list of distinct frame indices >= 0, got "
                                f"{frames!r}")
        self.augment_config = AugmentConfig(float(rotation_deg), float(hflip_prob), int(crop_size),
                                            int(crop_padding))
        try:
            self.augment_config.validate()
        except UserError as exc:
            raise UserError(f"data.{exc}") from None
        self._weights_override: torch.Tensor | None = None
        if class_weights is not None:
            w = np.asarray(class_weights, dtype=np.float64)
            if w.shape != (sem.NUM_CLASSES,) or not np.all(np.isfinite(w)) or np.any(w < 0):
                raise UserError(f"data.class_weights: expected {sem.NUM_CLASSES} finite values >= 0, got "
                                f"{class_weights!r}")
            self._weights_override = torch.from_numpy(w.astype(np.float32))
        self.data_dir = Path(data_dir) if data_dir else None
        self.mode = mode
        self.batch_size = batch_size
        self.num_workers = num_workers
        self.persistent_workers = persistent_workers and num_workers > 0
        self.pin_memory = pin_memory
        self.train_frames = list(train_frames) if train_frames is not None else list(DEFAULT_TRAIN_FRAMES)
        self.eval_frames = list(eval_frames) if eval_frames is not None else None
        self.augment = augment
        self.verify_checksums = verify_checksums
        self.compact_batches = compact_batches
        self.layouts_per_epoch = layouts_per_epoch
        self.buffer_layouts = buffer_layouts
        self.val_layouts, self.test_layouts = val_layouts, test_layouts
        self.seed = seed
        if not 0.0 <= float(early_states) <= 1.0:
            raise UserError(f"data.early_states: must be a probability in [0, 1], got {early_states!r}")
        self.early_states = float(early_states)
        self._procedural_arg, self._sim_arg = procedural, sim
        self._manifest: Manifest | None = None
        self._stores: dict[str, EpisodeStore] = {}
        self._spec: StreamSpec | None = None
        self._train_stream: StreamingTrainDataset | None = None

    @property
    def num_channels(self) -> int:
        return 4 + sem.NUM_CLASSES

    @property
    def manifest(self) -> Manifest | None:
        """The dataset manifest (cached mode, or streaming with a data_dir); loaded on first use."""
        if self._manifest is None and self.data_dir is not None:
            try:
                self._manifest = load_manifest(self.data_dir)
            except DatasetFormatError as exc:
                raise UserError(str(exc)) from None
        return self._manifest

    @property
    def class_weights(self) -> torch.Tensor:
        """Per-class loss weights (10,) float32: the override, else from the manifest's frequencies.

        Streaming without a manifest: frequencies of unexplored pixels in the fixed validation set
        (its training frames), simulated on first use.
        """
        if self._weights_override is not None:
            return self._weights_override.clone()
        if self.manifest is not None:
            return class_weights_from_frequencies(self.manifest.class_frequencies)
        store = self._stream_store("val", self.train_frames)
        return class_weights_from_frequencies(store.unexplored_class_frequencies())

    def augment_or_none(self) -> AugmentConfig | None:
        return self.augment_config if self.augment else None

    def stream_spec(self) -> StreamSpec:
        """Seed and generator configs of streaming mode (manifest's configs unless overridden)."""
        if self._spec is None:
            cfg = self.manifest.config if self.manifest is not None else {}
            sim_d = self._sim_arg if self._sim_arg is not None else cfg.get("sim")
            proc_d = self._procedural_arg if self._procedural_arg is not None else cfg.get("procedural")
            if (self.manifest is not None and cfg.get("source", "procedural") != "procedural"
                    and self._procedural_arg is None):
                raise UserError(f"{self.data_dir}/manifest.json: config.source is {cfg.get('source')!r}; "
                                "streaming mode simulates procedural layouts only (pass data.procedural to "
                                "force it)")
            sim = SimConfig.from_dict(dict(sim_d)) if sim_d else SimConfig().validate()
            proc = ProceduralConfig.from_dict(dict(proc_d)) if proc_d else ProceduralConfig().validate()
            frame = (frame_of(cfg, f"{self.data_dir}/manifest.json") if self.manifest is not None
                     else FrameConfig())  # the dataset's frame; pure streaming: the default
            self._spec = StreamSpec(self.seed, sim, proc, frame)
        return self._spec

    def _replay_sim(self) -> Any:
        """SimConfig the cached episodes were recorded with (to replay early states from their paths)."""
        sim = self.manifest.config.get("sim") if self.manifest is not None else None
        return SimConfig.from_dict(dict(sim)) if sim else SimConfig().validate()

    def _stream_store(self, split: str, frames: list[int] | None) -> EpisodeStore:
        key = f"stream-{split}-{frames}"
        if key not in self._stores:
            n = self.val_layouts if split == "val" else self.test_layouts
            self._stores[key] = simulate_layouts(self.stream_spec(), eval_layout_seeds(self.seed, split, n),
                                                 frames)
        return self._stores[key]

    def _num_recorded_frames(self, split: str) -> int:
        """Recorded frames per layout: the sim config's ``num_frames``, else the split's first shard's."""
        if self.mode == "streaming":
            return int(self.stream_spec().sim.num_frames)
        manifest = self.manifest
        assert manifest is not None and self.data_dir is not None
        sim = manifest.config.get("sim")
        if isinstance(sim, dict) and isinstance(sim.get("num_frames"), int):
            return int(sim["num_frames"])
        entries = manifest.shards_of(split)
        if not entries:
            raise UserError(f"{self.data_dir / 'manifest.json'}: no shards for split {split!r}")
        try:
            with np.load(self.data_dir / entries[0].file, allow_pickle=False) as shard:
                return int(shard["frame_steps"].shape[1])
        except (OSError, KeyError, ValueError, IndexError) as exc:
            raise UserError(f"{self.data_dir / entries[0].file}: cannot read frame_steps ({exc})") from None

    def eval_frames_of(self, split: str) -> list[int]:
        """Frames evaluated on ``split``: ``eval_frames``, else the first 10 (fewer if not recorded)."""
        if self.eval_frames is not None:
            return list(self.eval_frames)
        return list(DEFAULT_EVAL_FRAMES[: self._num_recorded_frames(split)])

    def store(self, split: str) -> EpisodeStore:
        """The compact episodes of ``split`` ("train", "val", "test") with its frames selected."""
        frames = self.train_frames if split == "train" else self.eval_frames_of(split)
        if self.mode == "streaming":
            if split == "train":
                raise UserError("streaming mode has no stored training split (training layouts are simulated "
                                "on the fly)")
            return self._stream_store(split, frames)
        if split not in self._stores:
            manifest = self.manifest
            assert manifest is not None and self.data_dir is not None
            try:
                self._stores[split] = EpisodeStore.from_directory(self.data_dir, split, frames, manifest,
                                                                  verify=self.verify_checksums)
            except DatasetFormatError as exc:
                raise UserError(str(exc)) from None
        return self._stores[split]

    def setup(self, stage: str | None = None) -> None:
        splits = {"fit": ("train", "val"), "validate": ("val",), "test": ("test",), "predict": ("test",)}
        for split in splits.get(stage or "fit", ("train", "val", "test")):
            if self.mode == "streaming" and split == "train":
                self._train_stream_dataset()
            else:
                self.store(split)

    def _train_stream_dataset(self) -> StreamingTrainDataset:
        if self._train_stream is None:
            exclude = (eval_layout_seeds(self.seed, "val", self.val_layouts)
                       + eval_layout_seeds(self.seed, "test", self.test_layouts))
            self._train_stream = StreamingTrainDataset(
                self.stream_spec(), self.train_frames, self.batch_size, self.augment_or_none(),
                self.layouts_per_epoch, self.buffer_layouts, exclude, compact=self.compact_batches,
                early_states=self.early_states)
        return self._train_stream

    def _rank(self) -> tuple[int, int]:
        trainer = getattr(self, "trainer", None)
        if trainer is not None:
            return int(trainer.global_rank), int(trainer.world_size)
        if torch.distributed.is_available() and torch.distributed.is_initialized():
            return torch.distributed.get_rank(), torch.distributed.get_world_size()
        return 0, 1

    def _generator(self, purpose: str) -> torch.Generator:
        rank, _ = self._rank()
        return torch.Generator().manual_seed(derive_seed(self.seed, purpose, rank))

    def _loader_kwargs(self) -> dict[str, Any]:
        return {"num_workers": self.num_workers, "persistent_workers": self.persistent_workers,
                "pin_memory": self.pin_memory}

    def train_dataloader(self) -> DataLoader:
        if self.mode == "streaming":
            ds = self._train_stream_dataset()
            ds.rank, ds.world_size = self._rank()
            return EpochDataLoader(ds, batch_size=None, generator=self._generator("loader-train"),
                                   **self._loader_kwargs())
        ds = FrameDataset(self.store("train"), self.augment_or_none(), train=True, seed=self.seed,
                          compact=self.compact_batches, early_states=self.early_states,
                          sim=self._replay_sim() if self.early_states > 0 else None)
        return DataLoader(ds, batch_size=self.batch_size, shuffle=True, collate_fn=passthrough_collate,
                          generator=self._generator("loader-train"), **self._loader_kwargs())

    def _eval_loader(self, split: str) -> DataLoader:
        ds = FrameDataset(self.store(split), None, train=False, seed=self.seed, compact=self.compact_batches)
        return DataLoader(ds, batch_size=self.batch_size, shuffle=False, collate_fn=passthrough_collate,
                          generator=self._generator(f"loader-{split}"), **self._loader_kwargs())

    def val_dataloader(self) -> DataLoader:
        return self._eval_loader("val")

    def test_dataloader(self) -> DataLoader:
        return self._eval_loader("test")

    def predict_dataloader(self) -> DataLoader:
        return self._eval_loader("test")

    @staticmethod
    def expand(batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """The full contract batch (x, labels int64, target, ...) from a loader batch, on its device."""
        return expand_batch(batch)

    def on_after_batch_transfer(self, batch: Any, dataloader_idx: int) -> Any:
        """Expand compact batches on the device (full batches pass through unchanged); the input ``x`` is
        written when first read (`datamodules.samples.ExpandedBatch`), so a predictor whose network pools
        its input reads the pooled one straight from the packed bytes (`pooled_input`)."""
        return expand_batch(batch, lazy_input=True) if isinstance(batch, dict) else batch

    def iter_train_labels(self, limit: int | None = None) -> Iterator[np.ndarray]:
        """Un-augmented (H,W) uint8 ground-truth maps of the training layouts (for FrequencyPrior).

        Cached: every train layout. Streaming: the floorplans of epoch 0 (``layouts_per_epoch``
        of them, generated without simulating episodes). ``limit`` caps the count.
        """
        if self.mode == "cached":
            labels = self.store("train").labels
            yield from labels[: labels.shape[0] if limit is None else int(limit)]
            return
        spec = self.stream_spec()
        for s in itertools.islice(self._epoch0_seeds(), None if limit is None else max(0, int(limit))):
            yield generate_floorplan(s, spec.procedural).labels

    def iter_train_samples(self, limit: int | None = None) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """Un-augmented ``(x (14,H,W) float32, labels (H,W) uint8)`` of the training frames (for fitted
        baselines).

        One item per (train layout, frame in ``train_frames``), encoded exactly as the loaders do
        without augmentation. Cached: the stored train split. Streaming: the layouts of epoch 0,
        each simulated here (slow: pass ``limit``). ``limit`` caps the number of samples.
        """
        samples = ((encode_input(store.labels[li], store.path[li], store.step_of(li, k),
                                 store.explored_mask(li, k) == 1), store.labels[li])
                   for store in self._train_sample_stores() for li in range(store.num_layouts)
                   for k in range(int(store.frames.size)))
        yield from itertools.islice(samples, None if limit is None else max(0, int(limit)))

    def _train_sample_stores(self) -> Iterator[EpisodeStore]:
        """The stored train split (cached), or one simulated store per epoch-0 streaming layout."""
        if self.mode == "cached":
            yield self.store("train")
            return
        spec = self.stream_spec()
        for s in self._epoch0_seeds():
            yield simulate_layout(spec, s, self.train_frames)

    def _epoch0_seeds(self) -> Iterator[int]:
        """Floorplan seeds of the epoch-0 streaming training layouts (the val/test seeds left out)."""
        exclude = set(self._train_stream_dataset().exclude)
        for g in range(self.layouts_per_epoch):
            s = train_layout_seed(self.seed, g)
            if s not in exclude:
                yield s

    def layout_ids(self, split: str) -> list[str]:
        """Layout ids of a stored split, indexed by a batch's ``layout_index``."""
        return [str(s) for s in self.store(split).layout_ids]
