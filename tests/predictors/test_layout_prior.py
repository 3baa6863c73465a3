"""LayoutPrior: the non-learned floor that scores above 0 inside the building (protocol v2)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import predictors
from datamodules import ExplorationDataModule
from datamodules.synthetic import write_synthetic_dataset
from predictors import CopyObserved, LayoutPrior
from predictors.copy_observed import observed_logits, observed_state
from predictors.layout_prior import EXPLORED_TARGET_LOGIT, NUM_CELLS, layout_features
from semsight_bench import encoding as enc
from semsight_bench.errors import UserError
from semsight_bench.lightning.foresight_metrics import ForesightMetrics
from semsight_bench.semantics import BEDROOM, NUM_CLASSES, OUTSIDE, WALL


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("layout-prior")
    write_synthetic_dataset(d, 30, layouts_per_shard=10, seed=5, size=64, steps=60, num_frames=12)
    return d


def _dm(data_dir, **kw):
    return ExplorationDataModule(str(data_dir), num_workers=0, batch_size=8, crop_size=64, **kw)


def _evaluate(model, dm) -> dict[str, float]:
    metric = ForesightMetrics()
    model.eval()
    for batch in dm.test_dataloader():
        batch = dm.expand(batch)
        with torch.no_grad():
            g, t = model(batch["x"], batch["query"])
        metric.update(g, t, batch["labels"], batch["explored"], batch["query"])
    return {k: float(v) for k, v in metric.compute().items()}


@pytest.fixture(scope="module")
def fitted(data_dir):
    model = LayoutPrior()
    model.fit_baseline(_dm(data_dir))
    return model


def test_exported_and_declares_fitting():
    assert predictors.available()["LayoutPrior"] is LayoutPrior
    assert "LayoutPrior" in predictors.__all__
    assert LayoutPrior.needs_fitting is True and not LayoutPrior().fitted


def test_iter_train_samples_are_unaugmented_training_frames(data_dir):
    dm = _dm(data_dir, train_frames=[0, 3])
    samples = list(dm.iter_train_samples())
    store = dm.store("train")
    assert len(samples) == store.num_layouts * 2
    x, labels = samples[3]  # layout 1, frame 3
    ref = enc.encode_input(store.labels[1], store.path[1], store.step_of(1, 1),
                           store.explored_mask(1, 1) == 1)
    np.testing.assert_array_equal(x, ref)
    np.testing.assert_array_equal(labels, store.labels[1])
    assert x.dtype == np.float32 and labels.dtype == np.uint8
    assert len(list(dm.iter_train_samples(limit=5))) == 5


def test_features_from_the_input_only():
    x = np.zeros((14, 16, 16), np.float32)
    x[3, 4:8, 4:8] = 1  # explored square: bedroom with a wall column
    x[4 + BEDROOM, 4:8, 4:7] = 1
    x[4 + WALL, 4:8, 7] = 1
    cell, explored, observed = layout_features(x)
    assert explored.sum() == 16 and observed[5, 7] == WALL and observed[0, 0] == OUTSIDE
    assert cell.min() >= 0 and cell.max() < NUM_CELLS
    assert cell[5, 3] != cell[5, 8]  # nearest observed class bedroom vs wall
    empty, ex, _ = layout_features(np.zeros((14, 8, 8), np.float32))  # nothing explored: one cell
    assert not ex.any() and np.unique(empty).size == 1


def test_scores_above_zero_inside_where_copy_observed_scores_zero(fitted, data_dir):
    dm = _dm(data_dir, augment=False)
    floor, copy = _evaluate(fitted, dm), _evaluate(CopyObserved(), dm)
    assert copy["inside/pa"] == 0.0 and copy["inside/miou"] == 0.0
    assert floor["inside/pa"] > 0.1 and floor["inside/miou"] > 0.1
    assert floor["inside/pq_auc"] > 0.6 > copy["inside/pq_auc"]
    assert floor["explored_pq_mean"] < 1e-6


def test_explored_pixels_copy_observed_and_target_is_zero_there(fitted, data_dir):
    dm = _dm(data_dir, augment=False)
    batch = dm.expand(next(iter(dm.test_dataloader())))
    with torch.no_grad():
        g, t = fitted.eval()(batch["x"], batch["query"])
    ex = batch["explored"]
    assert g.shape == (8, NUM_CLASSES, 64, 64) and t.shape == (8, 1, 64, 64)
    assert torch.equal(g.argmax(1)[ex], batch["labels"][ex])
    on_explored = ex.unsqueeze(1).expand_as(g)  # CopyObserved's logits there, value for value
    copied = observed_logits(observed_state(batch["x"])[0], fitted.net.observed_logit)
    assert torch.equal(g[on_explored], copied[on_explored])
    assert torch.all(t[:, 0][ex] == EXPLORED_TARGET_LOGIT)
    assert torch.sigmoid(t[:, 0][ex]).max() < 1e-6
    p = torch.sigmoid(t[:, 0][~ex])
    assert p.min() > 0 and p.max() < 1 and p.std() > 0  # a real map on unexplored pixels
    outside_pred = (g.argmax(1) == OUTSIDE) & ~ex
    assert 0 < outside_pred.sum() < (~ex).sum()  # outside where the rule says so, rooms elsewhere


def test_deterministic(fitted, data_dir):
    again = LayoutPrior()
    again.fit_baseline(_dm(data_dir))
    for name, buf in fitted.net.named_buffers():
        assert torch.equal(buf, dict(again.net.named_buffers())[name]), name
    batch = _dm(data_dir).expand(next(iter(_dm(data_dir).test_dataloader())))
    with torch.no_grad():
        a, b = fitted(batch["x"], batch["query"]), again(batch["x"], batch["query"])
    assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1])


def test_checkpoint_round_trip(fitted, data_dir, tmp_path):
    path = tmp_path / "prior.pt"
    torch.save({"state_dict": fitted.state_dict()}, path)
    fresh = LayoutPrior()
    fresh.load_state_dict(torch.load(path)["state_dict"])
    assert fresh.fitted
    batch = _dm(data_dir).expand(next(iter(_dm(data_dir).test_dataloader())))
    with torch.no_grad():
        a, b = fitted(batch["x"], batch["query"]), fresh.eval()(batch["x"], batch["query"])
    assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1])
    assert {"net.class_counts", "net.target_total", "net.target_positive", "net.num_samples"} <= set(
        fitted.state_dict())


def test_lightning_test_fits_in_setup_and_logs_v2_keys(data_dir):
    from lightning.pytorch import Trainer

    trainer = Trainer(logger=False, enable_progress_bar=False, enable_model_summary=False, accelerator="cpu",
                      devices=1, limit_test_batches=2)
    res = trainer.test(LayoutPrior(), datamodule=_dm(data_dir), verbose=False)[0]
    assert res["test/inside/pa"] > 0 and "test/canvas/pa" in res and "test/explored_pq_mean" in res


def test_errors():
    with pytest.raises(UserError, match="not fitted"):
        LayoutPrior()(torch.zeros(1, 14, 8, 8), torch.zeros(1, dtype=torch.long))
    with pytest.raises(UserError, match="smoothing"):
        LayoutPrior(smoothing=0)
    with pytest.raises(UserError, match="iter_train_samples"):
        LayoutPrior().fit_baseline(object())
    with pytest.raises(UserError, match="no training samples"):
        LayoutPrior().fit_samples([])
