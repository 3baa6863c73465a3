"""Shared synthetic data for the predictor tests, and tests of the base class (schedule, checks, hparams)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from lightning.pytorch import LightningDataModule
from torch.utils.data import DataLoader, Dataset

from semsight_bench.errors import UserError
from semsight_bench.semantics import NUM_CLASSES, WALL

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


# ------------------------------------------------------------------------------------------ tests
def test_poly_schedule_endpoints_and_shape():
    from predictors.base import poly_lr_factor

    lr, mn = 5e-4, 1e-5
    assert poly_lr_factor(0, 100, lr, mn, 0.9) * lr == pytest.approx(lr)
    assert poly_lr_factor(100, 100, lr, mn, 0.9) * lr == pytest.approx(mn)
    assert poly_lr_factor(1000, 100, lr, mn, 0.9) * lr == pytest.approx(mn)
    mid = poly_lr_factor(50, 100, lr, mn, 0.9) * lr
    assert mid == pytest.approx(0.5**0.9 * (lr - mn) + mn)


def test_scheduler_steps_per_iteration():
    from predictors import PSPNet

    model = PSPNet(**TINY_PSP, max_steps=10)
    cfg = model.configure_optimizers()
    opt, sched = cfg["optimizer"], cfg["lr_scheduler"]["scheduler"]
    assert cfg["lr_scheduler"]["interval"] == "step"
    assert opt.param_groups[0]["lr"] == pytest.approx(5e-4)
    for _ in range(10):
        opt.step()
        sched.step()
    assert opt.param_groups[0]["lr"] == pytest.approx(1e-5)


@pytest.mark.parametrize(
    "kwargs, field",
    [({"lr": 0.0}, "lr"), ({"lr": -1.0}, "lr"), ({"lr": math.nan}, "lr"), ({"supervision": "some"}, "supervision"),
     ({"min_lr": 1.0}, "min_lr"), ({"lambda_global": -1.0}, "lambda_global"), ({"max_steps": 0}, "max_steps"),
     ({"class_weights": [1.0, 2.0]}, "class_weights"), ({"query_mode": "concat"}, "query_mode"),
     ({"encoder_name": "no_such_encoder"}, "encoder_name")],
)
def test_bad_config_values_fail_clearly(kwargs, field):
    from predictors import PSPNet

    with pytest.raises(UserError, match=field):
        PSPNet(**{**TINY_PSP, **kwargs})


def test_hparams_saved():
    from predictors import PSPNet, UNet

    m = PSPNet(**TINY_PSP, lambda_area=0.5, query_mode="global_channel")
    assert m.hparams.encoder_name == "resnet18" and m.hparams.lambda_area == 0.5
    assert m.hparams.query_mode == "global_channel" and m.hparams.in_channels == 14
    u = UNet(encoder_name="resnet18", encoder_depth=3, supervision="all")
    assert u.hparams.supervision == "all" and u.hparams.encoder_depth == 3


def test_class_weights_buffer_in_state_dict():
    from predictors import PSPNet

    w = torch.arange(1, 11, dtype=torch.float32)
    m = PSPNet(**TINY_PSP, class_weights=w)
    assert torch.equal(m.state_dict()["class_weights"], w)


def test_input_channel_mismatch_in_batch_is_clear():
    from predictors import PSPNet

    m = PSPNet(**TINY_PSP)
    batch = synthetic_batch(2)
    batch["x"] = batch["x"][:, :12]
    with pytest.raises(UserError, match="in_channels=14"):
        m.training_step(batch, 0)
