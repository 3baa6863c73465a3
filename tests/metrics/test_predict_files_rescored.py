"""Independent check of the headline and inside metrics: `predict` files scored by NumPy from the
definitions vs `test`'s numbers.

A fitted LayoutPrior runs `predict` (PredictionWriter) and `test` on the same split with the default
evaluated frames. The canvas and inside F1 per room class and mIoU, and the inside P_q AUC, are recomputed
here from the written arrays (ground truth, explored mask, raw argmax, P_q) with plain NumPy and compared
with the flat `canvas_*` and `inside_*` keys of the logged test metrics (within 0.5 points).
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from lightning.pytorch import Trainer

from datamodules import ExplorationDataModule
from datamodules.synthetic import write_synthetic_dataset
from predictors import LayoutPrior, PredictionWriter
from semsight_bench.benchmark.results import flat_test_metrics
from semsight_bench.semantics import CLASS_NAMES, OUTSIDE, ROOM_CLASSES

NAME = re.compile(r"layout(\d{6})_frame(\d{2})_q(\d)\.npz")


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("rescored")
    write_synthetic_dataset(d, 30, layouts_per_shard=10, seed=11, size=64, steps=60, num_frames=14)
    return d


def _trainer(**kw) -> Trainer:
    return Trainer(logger=False, enable_progress_bar=False, enable_model_summary=False, accelerator="cpu",
                   devices=1, **kw)


def _dm(data_dir, **kw) -> ExplorationDataModule:
    return ExplorationDataModule(str(data_dir), num_workers=0, batch_size=8, crop_size=64, augment=False,
                                 **kw)


@pytest.fixture(scope="module")
def model(data_dir):
    m = LayoutPrior()
    m.fit_baseline(_dm(data_dir))
    return m


def _auc(score: np.ndarray, y: np.ndarray) -> float:
    """P(score of a positive > score of a negative) + 1/2 P(tie), by counting over sorted negatives."""
    neg = np.sort(score[~y])
    pos = score[y]
    below = np.searchsorted(neg, pos, side="left")
    ties = np.searchsorted(neg, pos, side="right") - below
    return float(np.sum(below + 0.5 * ties) / (pos.size * neg.size))


def test_predict_files_match_test_metrics(model, data_dir, tmp_path):
    out = tmp_path / "pred"
    _trainer(callbacks=[PredictionWriter(str(out), write_png=False)]).predict(
        model, datamodule=_dm(data_dir), return_predictions=False)
    files = sorted(out.glob("*.npz"))
    frames = sorted({int(NAME.fullmatch(f.name).group(2)) for f in files})
    assert frames == list(range(10))  # default: the first 10 recorded frames (14 are recorded)
    assert len(files) == 3 * 10  # 3 test layouts x 10 frames

    logged = _trainer().test(model, datamodule=_dm(data_dir), verbose=False)[0]
    flat = flat_test_metrics(logged)

    counts = {region: np.zeros((3, len(ROOM_CLASSES))) for region in ("inside", "canvas")}  # tp, fp, fn
    scores: dict[int, list[np.ndarray]] = {q: [] for q in ROOM_CLASSES}
    hits: dict[int, list[np.ndarray]] = {q: [] for q in ROOM_CLASSES}
    for f in files:
        with np.load(f) as z:
            labels, explored, pred = z["labels"], z["explored"], z["predicted"]
            prob, q = z["target_prob"], int(z["query"])
            assert int(z["frame"]) == int(NAME.fullmatch(f.name).group(2))
        inside = ~explored & (labels != OUTSIDE)  # unexplored pixels of the building
        regions = {"inside": inside, "canvas": ~explored}  # canvas: every unexplored pixel (the headline)
        for region, mask in regions.items():
            g, p = labels[mask], pred[mask]
            for i, c in enumerate(ROOM_CLASSES):
                counts[region][:, i] += (np.sum((g == c) & (p == c)), np.sum((g != c) & (p == c)),
                                         np.sum((g == c) & (p != c)))
        scores[q].append(prob[inside])
        hits[q].append(labels[inside] == q)
    for region, (tp, fp, fn) in counts.items():  # within 0.5 points of the logged numbers
        present = (tp + fn) > 0
        iou = tp / np.maximum(tp + fp + fn, 1)
        assert flat[f"{region}_miou"] == pytest.approx(iou[present].mean(), abs=5e-3), region
        assert flat[f"{region}_miou"] > 0.05  # a real, non-zero check
        for i, c in enumerate(ROOM_CLASSES):
            denom = 2 * tp[i] + fp[i] + fn[i]
            if denom:
                assert (flat[f"{region}_f1_{CLASS_NAMES[c]}"]
                        == pytest.approx(2 * tp[i] / denom, abs=5e-3)), (region, CLASS_NAMES[c])
        assert 0.0 < flat[f"{region}_relaxed_dropped"] < 1.0  # reported beside the relaxed PA
    aucs = []
    for q in ROOM_CLASSES:
        if scores[q]:
            s, y = np.concatenate(scores[q]), np.concatenate(hits[q])
            if y.any() and (~y).any():
                aucs.append(_auc(s.astype(np.float64), y))
    assert flat["inside_pq_auc"] == pytest.approx(np.mean(aucs), abs=1e-3)


def test_predict_names_carry_the_recorded_frame_index(model, data_dir, tmp_path):
    out = tmp_path / "pred-frames"
    _trainer(callbacks=[PredictionWriter(str(out), write_png=False)]).predict(
        model, datamodule=_dm(data_dir, eval_frames=[3, 12]), return_predictions=False)
    frames = {int(NAME.fullmatch(f.name).group(2)) for f in out.glob("*.npz")}
    assert frames == {3, 12}


def test_flat_test_metrics_names():
    flat = flat_test_metrics({"test/inside/pa": 0.5, "test/canvas/f1_bedroom": 0.25,
                              "test/explored_pq_mean": 0.0})
    assert flat == {"inside_pa": 0.5, "canvas_f1_bedroom": 0.25, "explored_pq_mean": 0.0}
