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
    row = {"x": x, "labels": labels, "pred_labels": labels, "target_prob": (labels == 0).astype(np.float32),
           "query": 0}
    img = figures.prediction_figure([row, row], scale=1)
    assert img.ndim == 3 and img.shape[1] > 4 * 32 and img.dtype == np.uint8
    img = figures.heatmap_over_time_figure([{"x": x, "target_prob": row["target_prob"], "step": s}
                                            for s in (10, 20)],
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


# --- readable figures: colour bars, legends, row and axis labels ----------------------------------


def _legend_texts(fig) -> list[str]:
    return [t.get_text() for legend in fig.legends for t in legend.get_texts()]


def _colorbars(fig) -> list:
    return [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]


def _row(x, labels, **extra):
    return {"x": x, "labels": labels, "pred_labels": labels, "target_prob": (labels == 0).astype(np.float32),
            "query": 0, **extra}


def test_prediction_plot_has_a_labelled_pq_colorbar_legend_and_row_labels():
    labels, _, x = _sample()
    fig = figures.prediction_plot([_row(x, labels, layout_id="procedural-000007", step=30),
                                   _row(x, labels, layout_id="procedural-000011", step=40)], scale=1)
    (bar,) = _colorbars(fig)  # one colour bar, for the P_q column of every row
    assert bar.get_ylabel() == render.PQ_LABEL == "P_q (probability of the queried class)"
    maps = [ax for ax in fig.axes if ax not in _colorbars(fig)]
    assert len(maps) == 8
    pq_images = [ax.images[0] for ax in maps[3::4]]
    assert all(im.get_cmap().name == render.PQ_CMAP and im.get_clim() == (0.0, 1.0) for im in pq_images)
    assert maps[0].get_ylabel() == "procedural-000007\nstep 30"
    assert maps[4].get_ylabel() == "procedural-000011\nstep 40"
    assert maps[3].get_title() == "P_q, q = bedroom"
    texts = _legend_texts(fig)
    assert render.UNKNOWN_LABEL in texts and "unknown" in render.UNKNOWN_LABEL
    assert {"trajectory so far", "robot (current position)", "explored / unexplored border"} <= set(texts)
    assert {"bedroom", "living room", "entrance door", "outside"} <= set(texts)


def test_legend_swatches_use_the_semantic_palette():
    labels, _, x = _sample()
    fig = figures.prediction_plot([_row(x, labels)], scale=1)
    (legend,) = fig.legends
    colours = {t.get_text(): h for t, h in zip(legend.get_texts(), legend.legend_handles, strict=True)}
    for c in range(sem.NUM_CLASSES):
        face = colours[render.class_label(c)].get_facecolor()[:3]
        np.testing.assert_allclose(np.asarray(face) * 255.0, sem.PALETTE[c], atol=0.5)
    np.testing.assert_allclose(np.asarray(colours[render.UNKNOWN_LABEL].get_facecolor()[:3]) * 255.0,
                               figures.UNKNOWN_RGB, atol=0.5)


def test_prediction_rows_without_ids_are_numbered():
    labels, _, x = _sample()
    fig = figures.prediction_plot([_row(x, labels), _row(x, labels)], scale=1)
    maps = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert [maps[0].get_ylabel(), maps[4].get_ylabel()] == ["sample 1", "sample 2"]
    with pytest.raises(ValueError, match="no rows"):
        figures.prediction_plot([])


def test_heatmap_over_time_plot_labels_rows_steps_and_pq():
    labels, _, x = _sample()
    frames = [{"x": x, "target_prob": (labels == 0).astype(np.float32), "step": s} for s in (10, 20, 30)]
    fig = figures.heatmap_over_time_plot(frames, labels, sem.BEDROOM, layout_id="procedural-000003")
    (bar,) = _colorbars(fig)
    assert bar.get_ylabel() == render.PQ_LABEL
    maps = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert [ax.get_title() for ax in maps[:4]] == ["step 10", "step 20", "step 30", "ground truth"]
    assert maps[0].get_ylabel() == "procedural-000003\nobserved map"
    assert maps[4].get_ylabel() == "P_q, q = bedroom"
    assert render.UNKNOWN_LABEL in _legend_texts(fig) and "robot (current position)" in _legend_texts(fig)
    img = figures.heatmap_over_time_figure(frames, labels, sem.BEDROOM, layout_id="procedural-000003")
    assert img.dtype == np.uint8 and img.ndim == 3


def test_outline_skips_small_holes_in_the_explored_mask():
    fig = render.new_figure(2, 2)
    ax = fig.subplots()
    explored = np.zeros((64, 64), bool)
    explored[8:40, 8:40] = True
    explored[20:22, 20:22] = False  # a 4-pixel unseen corner inside the explored room
    render.show_map(ax, np.zeros((64, 64, 3), np.uint8))
    assert len(render.outline(ax, explored, figures.BOUNDARY_RGB).allsegs[0]) == 1
    assert len(render.outline(ax, explored, figures.BOUNDARY_RGB, min_hole_px=1).allsegs[0]) == 2
    assert ax.get_xlim() == (-0.5, 63.5)  # the contour does not move the map's limits
    assert render.outline(ax, np.ones((8, 8), bool), figures.BOUNDARY_RGB) is None


def test_training_curves_show_metrics_in_percent_against_iterations(tmp_path):
    p = tmp_path / "metrics.csv"
    p.write_text("epoch,step,train/loss,val/inside/miou,val/inside/pq_ece\n"
                 "0,9,0.9,,\n0,19,0.5,,\n0,19,,0.25,0.125\n0,39,,0.5,0.0625\n")
    keys = ("train/loss", "val/inside/miou", "val/inside/pq_ece")
    fig = figures.training_curves_plot({"PSPNet": p}, keys=keys)
    loss, miou, ece = fig.axes
    assert all(ax.get_xlabel() == "training iteration" for ax in fig.axes)
    assert miou.get_ylabel() == "room mIoU (%)" and "inside the building" in miou.get_title()
    np.testing.assert_allclose(miou.lines[0].get_ydata(), [25.0, 50.0])  # fractions plotted in %
    assert loss.get_ylabel() == "loss" and "%" not in loss.get_ylabel()
    np.testing.assert_allclose(loss.lines[0].get_ydata(), [0.9, 0.5])  # losses as logged
    assert "%" not in ece.get_ylabel()  # a calibration error is not a percentage
    assert [t.get_text() for t in loss.get_legend().get_texts()] == ["PSPNet"]


def test_curve_labels():
    assert figures.curve_labels("val/inside/pa_relaxed") == (
        "validation PA relaxed\n(unexplored, inside the building)", "PA relaxed (%)", 100.0)
    assert figures.curve_labels("train/loss") == ("training loss", "loss", 1.0)
    assert figures.curve_labels("val/fwiou")[1:] == ("FWIoU (%)", 100.0)
    assert figures.curve_labels("val/canvas/pq_brier")[2] == 1.0


def test_opencv_legend_draws_extra_entries():
    extra = [(render.UNKNOWN_LABEL, figures.UNKNOWN_RGB), ("hatched", ((0, 0, 0), (255, 0, 0)))]
    img = render.legend(120, classes=(sem.BEDROOM,), width=180, extra=extra)
    row_h = 22  # rows are as tall as the height allows, at most 22 px
    assert tuple(img[4 + 5, 10]) == tuple(sem.PALETTE[sem.BEDROOM])
    assert tuple(img[4 + row_h + 5, 10]) == figures.UNKNOWN_RGB
    swatch = img[4 + 2 * row_h + 1: 4 + 3 * row_h - 5, 5:4 + row_h - 4].reshape(-1, 3)
    assert {(0, 0, 0), (255, 0, 0)} <= {tuple(v) for v in swatch}  # a striped swatch shows both colours


def test_supervision_figure_legend_names_the_hatch():
    labels, explored, _ = _sample()
    sup = figures.supervision_figure(labels, explored, scale=8)
    key = sup[:, -190:]
    row_h = max(12, min(22, (key.shape[0] - 4) // 11))
    # the row after the 10 classes holds the hatch swatch: both of its greys are there
    cell = key[4 + 10 * row_h + 1: 4 + 11 * row_h - 5, 5: row_h - 1].reshape(-1, 3)
    assert {(90, 90, 90), (160, 160, 160)} <= {tuple(v) for v in cell}


def test_trajectory_plot_legend_names_unknown_trajectory_robot_and_target():
    from semsight_bench.navigation import render as nav_render
    from semsight_bench.navigation.episodes import NavEpisode
    from semsight_bench.navigation.metrics import EpisodeResult
    from semsight_bench.navigation.runner import Trace

    labels, explored, _ = _sample()
    path = np.array([[10, 8], [10, 12], [14, 12]], np.float32)
    record = EpisodeResult(0, "frontier", sem.KITCHEN, 5, 7, True, 0.8, 8.0, 6.4, 0.5, 0.2, 0.6, True, 0,
                           "success")
    trace = Trace(path, explored, record)
    episode = NavEpisode(0, 0, "procedural-000005", (10, 8), sem.KITCHEN, 6.4)
    fig = nav_render.trajectory_plot(labels, [trace, trace], sem.KITCHEN, scale=1, caption="caption")
    texts = _legend_texts(fig)
    assert render.UNKNOWN_LABEL in texts
    overlays = {"trajectory", "robot at the start", "robot at the end (current)",
                "target (kitchen), not seen yet"}
    assert overlays <= set(texts)
    assert fig.axes[0].get_title() == "frontier: found, SPL 0.80\ntarget seen at step 5, reached at 7"
    # the legend's target swatch is the colour the panel paints unseen target cells
    (legend,) = fig.legends
    swatch = dict(zip(texts, legend.legend_handles, strict=True))["target (kitchen), not seen yet"]
    panel = nav_render.panel_image(labels, trace, sem.KITCHEN)
    np.testing.assert_allclose(np.asarray(swatch.get_facecolor()[:3]) * 255.0, panel[20, 20], atol=0.5)
    assert tuple(panel[20, 8]) == tuple(sem.PALETTE[sem.BEDROOM])  # explored cells: the true class
    img = nav_render.episode_figure(labels, episode, {"frontier": trace, "oracle": trace}, scale=1)
    assert img.dtype == np.uint8 and img.shape[1] > img.shape[0]


def test_training_curves_plot_the_headline_by_default():
    """The default curves show the headline (room mIoU over every unexplored pixel) beside the inside one."""
    assert figures.CURVE_KEYS.index("val/canvas/miou") < figures.CURVE_KEYS.index("val/inside/miou")
