"""From a compact episode frame to one slot of a batch (the loading hot path).

Workers build *compact* batches: one packed byte per pixel (`semsight_bench.encoding.
pack_state`: labels in bits 0-3, explored, robot disk, trajectory), 64 KB per sample at 256x256
instead of the 4.5 MB of the full float32/int64 batch. `expand_batch` turns it into the full
batch after the transfer to the training device (`ExplorationDataModule.on_after_batch_transfer`),
where it is a handful of elementwise ops. Each batch is one allocation, in shared memory when
built inside a DataLoader worker; the warp of a sample writes straight into its slot, so a
sample is written once and reaches the main process without a copy.

Compact batch: ``packed`` uint8 (B,h,w), ``query``, ``layout_index``, ``frame`` int64 (B,).
Full batch (the contract): ``x`` float32 (B,14,h,w), ``labels`` int64 (B,h,w), ``explored``
bool (B,h,w), ``query`` int64 (B,), ``target`` float32 (B,h,w), ``layout_index``, ``frame``.
(h,w) is the crop size for augmented training batches and the canvas size otherwise.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from datamodules.augment import PACKED_FILL, AugmentConfig, AugmentParams, draw_params, warp_plane
from datamodules.store import EpisodeStore
from semsight_bench import encoding as enc
from semsight_bench import semantics as sem
from semsight_bench.sim.replay import ExploredReplay


def _empty(shape: tuple[int, ...], dtype: torch.dtype, shared: bool) -> torch.Tensor:
    if not shared:
        return torch.empty(shape, dtype=dtype)
    storage = torch.empty(0, dtype=dtype)._typed_storage()._new_shared(math.prod(shape), device="cpu")
    return torch.empty(0, dtype=dtype).new(storage).view(shape)


def alloc_compact_batch(n: int, h: int, w: int, shared: bool | None = None) -> dict[str, torch.Tensor]:
    """Uninitialised compact batch; ``shared`` defaults to "inside a DataLoader worker"."""
    if shared is None:
        shared = torch.utils.data.get_worker_info() is not None
    return {"packed": _empty((n, h, w), torch.uint8, shared), "query": _empty((n,), torch.int64, shared),
            "layout_index": _empty((n,), torch.int64, shared), "frame": _empty((n,), torch.int64, shared)}


def _expand_input(packed: torch.Tensor, compiled_on_cpu: bool) -> torch.Tensor:
    """The (B,14,h,w) float32 input of a packed (B,h,w) batch."""
    n, h, w = packed.shape
    if packed.device.type == "cpu" and compiled_on_cpu:
        x = torch.empty((n, enc.NUM_CHANNELS, h, w), dtype=torch.float32)
        xn, pn = x.numpy(), packed.numpy()
        for b in range(n):
            enc.encode_packed(pn[b], xn[b])
        return x
    labels = (packed & enc.LABEL_MASK).long()
    explored = (packed & enc.BIT_EXPLORED) != 0
    x = torch.empty((n, enc.NUM_CHANNELS, h, w), dtype=torch.float32, device=packed.device)
    x[:, enc.CH_ROBOT] = (packed & enc.BIT_ROBOT) != 0
    x[:, enc.CH_TRAJECTORY] = (packed & enc.BIT_TRAJECTORY) != 0
    x[:, enc.CH_OBSTACLES] = explored & (labels == sem.WALL)
    x[:, enc.CH_EXPLORED] = explored
    classes = torch.arange(sem.NUM_CLASSES, device=packed.device).view(1, -1, 1, 1)
    x[:, enc.CH_SEMANTIC:] = (labels.unsqueeze(1) == classes) & explored.unsqueeze(1)
    return x


class ExpandedBatch(dict):
    """A full contract batch that still holds ``packed`` and writes ``x``, ``labels``, ``explored`` and
    ``target`` on their first access (`dict.__missing__`; ``"x" in batch`` is false until then). A
    predictor whose network average-pools its input first reads `pooled_input` instead, and the
    full-resolution planes (56 bytes per pixel, most of the cost of loading a scored 512 px frame) are
    never written; a loss read on cells reads `cell_counts` instead of the labels and the explored mask."""

    compiled_on_cpu = True

    def __missing__(self, key: str) -> torch.Tensor:
        if "packed" not in self:
            raise KeyError(key)
        if key == "x":
            value = self["x"] = _expand_input(self["packed"], self.compiled_on_cpu)
        elif key == "labels":
            value = self["labels"] = (self["packed"] & enc.LABEL_MASK).long()
        elif key == "explored":
            value = self["explored"] = (self["packed"] & enc.BIT_EXPLORED) != 0
        elif key == "target":  # the final scoring computes no loss: it never reads it
            value = self["target"] = (self["labels"] == self["query"].view(-1, 1, 1)).float()
        else:
            raise KeyError(key)
        return value

    def cell_counts(self, s: int) -> torch.Tensor:
        """(B,2,C,h/s,w/s) float32: each s x s cell's pixels counted by explored bit and label, what the loss
        on cells reads (`predictors.loss.cell_loss_sums`); on the CPU straight from the packed bytes
        (`semsight_bench.encoding.cell_class_counts`), without writing ``labels`` or ``explored``."""
        packed = self["packed"]
        if packed.device.type == "cpu" and self.compiled_on_cpu:
            n, h, w = packed.shape
            out = torch.zeros((n, 2, sem.NUM_CLASSES, h // s, w // s), dtype=torch.float32)
            on, pn = out.numpy(), packed.numpy()
            for b in range(n):
                enc.cell_class_counts(pn[b], s, on[b])
            return out
        onehot = F.one_hot(self["labels"], sem.NUM_CLASSES).permute(0, 3, 1, 2).float()
        seen = self["explored"].unsqueeze(1).float()
        both = torch.stack([onehot * (1.0 - seen), onehot * seen], dim=1).flatten(1, 2)
        n, h, w = packed.shape  # a mean of at most s*s ones times s*s, rounded: the exact count
        return (F.avg_pool2d(both, s) * float(s * s)).round_().view(n, 2, sem.NUM_CLASSES, h // s, w // s)

    def label_bytes(self) -> torch.Tensor:
        """(B,H,W) uint8 labels, the values of ``labels`` in one byte each: what the metrics read (they
        convert int64 labels to bytes themselves); from the packed bytes while ``labels`` is not written."""
        if "labels" in self or "packed" not in self:
            return self["labels"].to(torch.uint8)
        return self["packed"] & enc.LABEL_MASK

    def pooled_input(self, k: int) -> torch.Tensor:
        """``F.avg_pool2d(self["x"], k)``, bit for bit; on the CPU, while ``x`` is not written, straight
        from the packed bytes (`semsight_bench.encoding.encode_packed_pooled`)."""
        packed = self["packed"]
        if "x" in self or packed.device.type != "cpu" or not self.compiled_on_cpu:
            return F.avg_pool2d(self["x"], k) if k > 1 else self["x"]
        n, h, w = packed.shape
        out = torch.empty((n, enc.NUM_CHANNELS, h // k, w // k), dtype=torch.float32)
        on, pn = out.numpy(), packed.numpy()
        for b in range(n):
            enc.encode_packed_pooled(pn[b], k, on[b])
        return out


def expand_batch(batch: dict[str, torch.Tensor], compiled_on_cpu: bool = True,
                 lazy_input: bool = False) -> dict[str, torch.Tensor]:
    """Full contract batch from a compact one, on the batch's device (full batches pass through).

    Channel for channel this equals `semsight_bench.encoding.encode_input` of each sample. On the
    CPU the input is written by the compiled per-sample kernel (one pass instead of a dozen
    full-batch temporaries); ``compiled_on_cpu=False`` forces the tensor-op path used on
    accelerators (for tests). ``lazy_input`` returns an `ExpandedBatch`, whose ``x`` is written only
    when read (the datamodule's transfer hook: the predictors read what they need).
    """
    if isinstance(batch, ExpandedBatch) or "packed" not in batch or "x" in batch:
        return batch
    if lazy_input:
        lazy = ExpandedBatch(batch)
        lazy.compiled_on_cpu = compiled_on_cpu
        return lazy
    packed = batch["packed"]
    labels = (packed & enc.LABEL_MASK).long()
    explored = (packed & enc.BIT_EXPLORED) != 0
    out = {k: v for k, v in batch.items() if k != "packed"}
    out.update(x=_expand_input(packed, compiled_on_cpu), labels=labels, explored=explored,
               target=(labels == batch["query"].view(-1, 1, 1)).float())
    return out


class SampleWriter:
    """Decodes, augments and rasterises samples of an `EpisodeStore` into compact batch slots.

    ``augment`` None means no augmentation (evaluation, or training with augmentation off);
    ``train`` selects the query rule (random `sample_query` rule vs deterministic `eval_query`).
    Query candidates come from the store's per-frame class counts of the un-augmented frame
    (precomputed at load time: the hot path does no histogram).
    """

    def __init__(self, augment: AugmentConfig | None, train: bool, early_states: float = 0.0,
                 sim: Any = None) -> None:
        """``early_states`` p > 0 (training): with probability p a sample is the same episode at a random step
        in [0, the frame's step], its explored mask replayed from the stored path (``sim``: its SimConfig)."""
        self.augment = augment
        self.train = train
        self.early_states = float(early_states)
        self._replay_sim = sim
        self._replay: Any = None

    def _early_state(self, store: EpisodeStore, layout: int, step: int,
                     rng: np.random.Generator) -> tuple[int, np.ndarray, np.ndarray]:
        """(step, explored uint8 (H,W), class counts (2,10)) of a replayed state at a random earlier step."""
        if self._replay is None:  # built lazily: once per worker process
            self._replay = ExploredReplay(self._replay_sim)
        t = int(rng.integers(0, step + 1))
        labels = store.labels[layout]
        explored = self._replay.explored_at(labels, store.path[layout], t)
        flat = labels.ravel().astype(np.int64)
        counts = np.stack([np.bincount(flat, minlength=sem.NUM_CLASSES),
                           np.bincount(flat[~explored.ravel()], minlength=sem.NUM_CLASSES)]).astype(np.int32)
        return t, explored.view(np.uint8), counts

    def out_shape(self, store: EpisodeStore) -> tuple[int, int]:
        return (self.augment.crop_size,) * 2 if self.augment is not None else store.shape

    def write(self, store: EpisodeStore, layout: int, k: int, batch: dict[str, np.ndarray], b: int,
              rng: np.random.Generator | None, layout_index: int | None = None,
              params: AugmentParams | None = None) -> None:
        """Write sample (layout, kept frame k) into slot ``b`` of ``batch`` (NumPy views of a compact batch).

        ``params`` fixes the augmentation instead of drawing it from ``rng`` (tests, tools).
        """
        slot = batch["packed"][b]
        step = store.step_of(layout, k)
        h, w = store.shape
        counts = store.class_counts[layout, k]
        labels = store.labels[layout]
        if self.train and self.early_states > 0 and rng is not None and rng.random() < self.early_states:
            step, explored, counts = self._early_state(store, layout, step, rng)
        else:
            explored = store.explored_mask(layout, k)
        robot, traj = enc.rasterise_pose(store.path[layout], step, (h, w))
        if self.augment is not None:
            if params is None:
                if rng is None:
                    raise ValueError("augmentation needs a random generator")
                params = draw_params(rng, self.augment, (h, w))
            packed = enc.pack_state(labels, explored, robot, traj)
            warp_plane(packed, params, self.augment.crop_size, fill=PACKED_FILL, dst=slot)
        else:
            enc.pack_state(labels, explored, robot, traj, out=slot)
        cand = enc.candidates_from_counts(counts)
        frame = int(store.frames[k])
        if self.train:
            if rng is None:
                raise ValueError("training queries need a random generator")
            q = enc.pick_train_query(cand, rng)
        else:
            q = enc.pick_eval_query(cand, str(store.layout_ids[layout]), frame)
        batch["query"][b] = q
        batch["layout_index"][b] = layout if layout_index is None else layout_index
        batch["frame"][b] = frame


def numpy_views(batch: dict[str, torch.Tensor]) -> dict[str, np.ndarray]:
    return {k: v.numpy() for k, v in batch.items()}
