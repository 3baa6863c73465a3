"""Helpers shared by the test modules: import them as ``from tests.helpers import NAME``.

Fixtures live in conftest.py files instead: tests/conftest.py for the whole suite, a folder's own
conftest.py for that folder.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch
from lightning.pytorch import LightningDataModule
from torch.utils.data import DataLoader, Dataset

from semsight_bench.semantics import NUM_CLASSES, WALL

#: The repository root: paths the tests read (configs/, docs/, README.md, benchmarks/) are relative to it.
ROOT = Path(__file__).resolve().parents[1]


# ----------------------------------------------------------------------------- real R2V plans
def real_r2v_dir() -> Path | None:
    """The real R2V plans for tests: $SEMSIGHT_R2V_DIR, else the development copy next to the checkout."""
    env = os.environ.get("SEMSIGHT_R2V_DIR")
    folder = Path(env) if env else ROOT.parent / "shared" / "data" / "r2v"
    return folder if folder.is_dir() else None


# ------------------------------------------------------------------- synthetic predictor data
TINY_PSP = {"encoder_name": "resnet18", "encoder_depth": 3, "psp_out_channels": 32}


def synthetic_batch(n: int = 4, size: int = 64, seed: int = 0) -> dict[str, torch.Tensor]:
    """A batch in the datamodule contract: blocky random label maps, left part explored."""
    g = np.random.default_rng(seed)
    coarse = g.integers(0, NUM_CLASSES, size=(n, size // 8, size // 8))
    labels = np.kron(coarse, np.ones((8, 8), dtype=np.int64))
    cols = np.arange(size)[None, None, :]
    limit = g.integers(size // 4, 3 * size // 4, size=(n, 1, 1))
    explored = np.broadcast_to(cols < limit, (n, size, size)).copy()
    onehot = (labels[:, None] == np.arange(NUM_CLASSES)[None, :, None, None]) & explored[:, None]
    x = np.zeros((n, 14, size, size), np.float32)
    x[:, 0, size // 2 - 2 : size // 2 + 3, 2:7] = 1.0
    x[:, 1, size // 2, 2 : size // 2] = 1.0
    x[:, 2] = explored & (labels == WALL)
    x[:, 3] = explored
    x[:, 4:] = onehot
    query = g.integers(0, 6, size=n)
    target = (labels == query[:, None, None]).astype(np.float32)
    return {
        "x": torch.from_numpy(x),
        "labels": torch.from_numpy(labels),
        "explored": torch.from_numpy(explored),
        "query": torch.from_numpy(query),
        "target": torch.from_numpy(target),
        "layout_index": torch.arange(n),
        "frame": torch.zeros(n, dtype=torch.long),
    }


def compact_of(full: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """The compact (packed-byte) batch a loader gives for the full batch ``full`` (`synthetic_batch`)."""
    from semsight_bench import encoding as enc

    x = full["x"].numpy() > 0.5
    packed = torch.from_numpy(np.stack([
        enc.pack_state(full["labels"][i].numpy().astype(np.uint8), full["explored"][i].numpy(),
                       x[i, enc.CH_ROBOT], x[i, enc.CH_TRAJECTORY]) for i in range(x.shape[0])]))
    return {"packed": packed, "query": full["query"], "layout_index": full["layout_index"],
            "frame": full["frame"]}


class _DictDataset(Dataset):
    def __init__(self, batch: dict[str, torch.Tensor]) -> None:
        self.batch = batch

    def __len__(self) -> int:
        return len(self.batch["x"])

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        return {k: v[i] for k, v in self.batch.items()}


class SyntheticDataModule(LightningDataModule):
    """Tiny in-memory datamodule with the ExplorationDataModule batch contract (for CLI/Trainer tests)."""

    def __init__(self, num_samples: int = 8, size: int = 64, batch_size: int = 4, seed: int = 0,
                 num_channels: int = 14) -> None:
        super().__init__()
        self.batch = synthetic_batch(num_samples, size, seed)
        if num_channels != 14:
            self.batch["x"] = self.batch["x"][:, :num_channels]
        self.num_channels = num_channels
        self.class_weights = torch.ones(NUM_CLASSES)
        self.batch_size = batch_size

    def iter_train_labels(self):
        for lab in self.batch["labels"].numpy():
            yield lab.astype(np.uint8)

    def _loader(self) -> DataLoader:
        return DataLoader(_DictDataset(self.batch), batch_size=self.batch_size, shuffle=False)

    def train_dataloader(self) -> DataLoader:
        return self._loader()

    def val_dataloader(self) -> DataLoader:
        return self._loader()

    def test_dataloader(self) -> DataLoader:
        return self._loader()

    def predict_dataloader(self) -> DataLoader:
        return self._loader()


def tiny_unet(**kw):
    """A small UNet (resnet18 encoder, depth 3) for end-to-end runs."""
    from predictors import UNet

    return UNet(encoder_name="resnet18", encoder_depth=3, decoder_channels=[32, 16, 8], **kw)


# ----------------------------------------------------------- independent metric definitions
def exact_auc(score, y):
    """Mann-Whitney AUC with average ranks for ties (NumPy sorting), independent of the histograms."""
    score, y = np.asarray(score, np.float64), np.asarray(y, bool)
    order = np.argsort(score, kind="mergesort")
    s = score[order]
    ranks = np.empty(s.size)
    starts = np.flatnonzero(np.r_[True, s[1:] != s[:-1]])
    ends = np.r_[starts[1:], s.size]
    for a, b in zip(starts, ends, strict=True):
        ranks[a:b] = 0.5 * (a + 1 + b)  # mean of 1-based ranks a+1..b
    r = np.empty(s.size)
    r[order] = ranks
    n_pos, n_neg = y.sum(), (~y).sum()
    return (r[y].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg)


def exact_ap(score, y):
    """Step-wise average precision over distinct thresholds, descending (NumPy sorting)."""
    score, y = np.asarray(score, np.float64), np.asarray(y, bool)
    order = np.argsort(-score, kind="mergesort")
    s, t = score[order], y[order]
    last = np.r_[s[1:] != s[:-1], True]  # last index of each tie group
    tp, fp = np.cumsum(t)[last], np.cumsum(~t)[last]
    d_tp = np.diff(np.r_[0, tp])
    return float(np.sum(d_tp / y.sum() * tp / (tp + fp)))
