"""Figure renderers: shapes, what each panel shows, PNG round trip."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from semsight_bench import figures, render
from semsight_bench import semantics as sem


def _sample(h=32, w=32):
    labels = np.full((h, w), sem.OUTSIDE, np.uint8)
    labels[4:28, 4:28] = sem.WALL
    labels[5:27, 5:16] = sem.BEDROOM
    labels[5:27, 17:27] = sem.KITCHEN
    explored = np.zeros((h, w), bool)
    explored[:, :16] = True
    x = np.zeros((14, h, w), np.float32)
    x[3] = explored
    x[4:] = sem.one_hot(labels) * explored
    x[1, 10, 6:12] = 1
    x[0, 10, 12] = 1
    return labels, explored, x


def test_observation_image_shows_known_unknown_trajectory_robot():
    labels, explored, x = _sample()
    img = figures.observation_image(x)
    assert tuple(img[20, 8]) == tuple(sem.PALETTE[sem.BEDROOM])
    assert tuple(img[20, 20]) == figures.UNKNOWN_RGB
    assert tuple(img[10, 7]) == figures.TRAJECTORY_RGB and tuple(img[10, 12]) == figures.ROBOT_RGB
    with pytest.raises(ValueError, match="14,H,W"):
        figures.observation_image(x[:5])


def test_completed_map_keeps_observed_labels():
    labels, explored, _ = _sample()
    pred = np.full_like(labels, sem.BATHROOM)
    done = figures.completed_map(pred, labels, explored)
    assert np.all(done[explored] == labels[explored]) and np.all(done[~explored] == sem.BATHROOM)


def test_prediction_and_time_and_supervision_figures(tmp_path):
    labels, explored, x = _sample()
    row = {"x": x, "labels": labels, "pred_labels": labels, "target_prob": (labels == 0).astype(np.float32), "query": 0}
    img = figures.prediction_figure([row, row], scale=1)
    assert img.ndim == 3 and img.shape[1] > 4 * 32 and img.dtype == np.uint8
    img = figures.heatmap_over_time_figure([{"x": x, "target_prob": row["target_prob"], "step": s} for s in (10, 20)],
                                           labels, 0)
    assert img.shape[1] >= 3 * 32
    sup = figures.supervision_figure(labels, explored, scale=1)
    # the "observed" panel shows ground truth exactly on explored pixels, hatch elsewhere
    top = 18  # title bar height
    panel_obs = sup[top:top + 32, 32 + 4:32 + 4 + 32]
    assert tuple(panel_obs[20, 8]) == tuple(sem.PALETTE[sem.BEDROOM])
    assert tuple(panel_obs[20, 20]) != tuple(sem.PALETTE[sem.KITCHEN])
    path = render.write_png(tmp_path / "f.png", sup)
    back = cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)
    np.testing.assert_array_equal(back, sup)


def test_training_curves_from_csv(tmp_path):
    p = tmp_path / "metrics.csv"
    p.write_text("epoch,step,train/loss,val/fwiou\n0,9,0.9,\n0,19,0.5,\n0,19,,0.3\n")
    assert figures.read_csv_log(p)["train/loss"] == [(9, 0.9), (19, 0.5)]
    img = figures.training_curves_figure({"a": p})
    assert img.ndim == 3 and img.shape[2] == 3
    with pytest.raises(ValueError, match="none of"):
        figures.training_curves_figure({"a": p}, keys=("nope",))
