"""The benchmark's scoring: the whole validation split (not ``limit_val_batches``), then the test split."""

from __future__ import annotations

import lightning as L
import torch
from torch.utils.data import DataLoader, TensorDataset

from semsight_bench.benchmark import runner
from semsight_bench.benchmark.results import flat_val_metrics
from semsight_bench.metrics.keys import PROTOCOL_VERSION


class Counting(L.LightningModule):
    """Counts the batches of each stage and logs one metric per stage under the predictors' names."""

    def __init__(self) -> None:
        super().__init__()
        self.w = torch.nn.Parameter(torch.zeros(1))
        self.seen: dict[str, int] = {"val": 0, "test": 0}

    def training_step(self, batch, batch_idx):
        return (self.w * batch[0]).sum()

    def validation_step(self, batch, batch_idx):
        self.seen["val"] += 1
        self.log("val/canvas/miou", batch[0].mean(), batch_size=len(batch[0]))

    def test_step(self, batch, batch_idx):
        self.seen["test"] += 1
        self.log("test/canvas/miou", batch[0].mean(), batch_size=len(batch[0]))

    def configure_optimizers(self):
        return torch.optim.SGD(self.parameters(), lr=0.1)


class Data(L.LightningDataModule):
    def _loader(self, n: int) -> DataLoader:
        return DataLoader(TensorDataset(torch.arange(n, dtype=torch.float32)), batch_size=1)

    def train_dataloader(self):
        return self._loader(2)

    def val_dataloader(self):
        return self._loader(5)

    def test_dataloader(self):
        return self._loader(3)


def test_evaluate_scores_the_whole_validation_split_then_test(tmp_path):
    trainer = L.Trainer(max_steps=1, limit_val_batches=1, limit_test_batches=2, logger=False,
                        enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False,
                        accelerator="cpu", default_root_dir=str(tmp_path), num_sanity_val_steps=0)
    model, dm = Counting(), Data()
    trainer.fit(model, datamodule=dm)
    model.seen = {"val": 0, "test": 0}
    scores = runner.evaluate(trainer, model, dm)
    assert model.seen == {"val": 5, "test": 2}  # every val batch despite limit_val_batches=1; test: its limit
    assert trainer.limit_val_batches == 1  # the monitoring limit is restored
    assert scores["metrics_version"] == PROTOCOL_VERSION
    assert scores["val_canvas_miou"] == 2.0 and scores["canvas_miou"] == 0.5  # means of 0..4 and of 0..1


def test_evaluation_complete_needs_current_version_val_and_intervals():
    full = {"metrics_version": PROTOCOL_VERSION, "canvas_miou": 0.1, "val_canvas_miou": 0.2,
            "canvas_miou_ci_low": 0.05}
    assert runner.evaluation_complete(full)
    for drop in full:
        assert not runner.evaluation_complete({k: v for k, v in full.items() if k != drop}), drop
    assert not runner.evaluation_complete({**full, "metrics_version": PROTOCOL_VERSION - 1})


def test_scoring_skips_the_loss_and_keeps_every_metric(tmp_path):
    from predictors import PSPNet
    from tests.helpers import TINY_PSP, SyntheticDataModule

    def trainer() -> L.Trainer:
        return L.Trainer(logger=False, enable_checkpointing=False, enable_progress_bar=False,
                         enable_model_summary=False, accelerator="cpu", default_root_dir=str(tmp_path))

    torch.manual_seed(0)
    model, dm = PSPNet(**TINY_PSP).eval(), SyntheticDataModule(num_samples=6, batch_size=3)
    with_loss = trainer().validate(model, datamodule=dm, verbose=False)[0]
    scores = runner.evaluate(trainer(), model, dm)
    assert model.eval_loss  # the monitoring default is restored
    assert "val/loss" in with_loss and "val_loss" not in scores and "loss" not in scores
    expected = flat_val_metrics({k: v for k, v in with_loss.items() if k != "val/loss"})
    for name, value in expected.items():
        assert scores[name] == value, name
