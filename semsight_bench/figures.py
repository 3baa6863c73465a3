"""Paper-style figures as PNG, from plain NumPy arrays (no model code here).

- `prediction_figure`  (Fig. 5): input exploration map | predicted completed map | ground truth |
  target heatmap
- `heatmap_over_time_figure` (Fig. 4): the target heatmap over one episode's frames
- `supervision_figure` (Fig. 3): which pixels each supervision mode supervises
- `training_curves_figure`: loss and validation metrics from Lightning CSV logs
Trajectory figures (Fig. 6) live with navigation (`semsight_bench.navigation`).

Each `*_figure` returns an RGB array; Fig. 4, Fig. 5 and the curves are drawn by matplotlib, and their
`*_plot` twins return the Figure itself (colour bar, legend and labels can be inspected there).
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from semsight_bench import render
from semsight_bench import semantics as sem
from semsight_bench.metrics.functional import completed_map

UNKNOWN_RGB = (120, 120, 120)
TRAJECTORY_RGB = (220, 20, 60)
ROBOT_RGB = (0, 0, 255)


def observation_image(x: np.ndarray) -> np.ndarray:
    """RGB view of a 14-channel model input: observed labels, grey unknown, red trajectory, blue robot."""
    if x.ndim != 3 or x.shape[0] != 4 + sem.NUM_CLASSES:
        raise ValueError(f"expected a (14,H,W) input, got shape {x.shape}")
    explored = x[3] > 0.5
    observed = x[4:].argmax(axis=0).astype(np.uint8)
    rgb = sem.colorize(observed, unknown=~explored, unknown_rgb=UNKNOWN_RGB)
    rgb[x[1] > 0.5] = TRAJECTORY_RGB
    rgb[x[0] > 0.5] = ROBOT_RGB
    return rgb


#: Colour of the line between explored and unexplored space on the completed map and on P_q.
BOUNDARY_RGB = (0, 229, 255)
#: Width of one map panel in inches; the resolution (dpi) follows the map size and ``scale``.
PANEL_IN = 2.4
FONT = 9


def _dpi(size_px: int, scale: int) -> float:
    """Resolution that gives each map pixel about ``scale`` image pixels (within 100-200 dpi)."""
    return float(np.clip(size_px * max(1, scale) / PANEL_IN, 100.0, 200.0))


def _draw_observation(ax: Any, x: np.ndarray) -> None:
    """The model input as the robot knows it: observed classes, grey unknown, trajectory, robot marker."""
    render.show_map(ax, observation_image(x))
    rows, cols = np.nonzero(x[0] > 0.5)  # the robot channel; its marker sits at the channel's centre
    if rows.size:
        ax.plot(float(cols.mean()), float(rows.mean()), linestyle="none", marker="o", markersize=5,
                markerfacecolor=render.mpl_colour(ROBOT_RGB), markeredgecolor="white", markeredgewidth=0.8)


def _map_legend_entries() -> list[Any]:
    """Legend of the map panels: the classes, unknown space, trajectory, robot, explored border."""
    return [*render.class_entries(),
            render.swatch(render.UNKNOWN_LABEL, UNKNOWN_RGB),
            render.line_entry("trajectory so far", TRAJECTORY_RGB),
            render.marker_entry("robot (current position)", ROBOT_RGB, edge=(255, 255, 255)),
            render.line_entry("explored / unexplored border", BOUNDARY_RGB, width=1.0)]


def _row_label(r: Mapping[str, Any], index: int) -> str:
    """Row label of a Fig. 5 row: layout id and step when the row carries them."""
    head = str(r["layout_id"]) if r.get("layout_id") is not None else f"sample {index + 1}"
    return head + (f"\nstep {int(r['step'])}" if r.get("step") is not None else "")


def prediction_figure(
    rows: Sequence[Mapping[str, np.ndarray]], scale: int = 2, titles: bool = True, title: str | None = None
) -> np.ndarray:
    """Fig. 5 as an RGB array (`prediction_plot` drawn)."""
    return render.figure_rgb(prediction_plot(rows, scale, titles, title))


def prediction_plot(
    rows: Sequence[Mapping[str, np.ndarray]], scale: int = 2, titles: bool = True, title: str | None = None
) -> Any:
    """Fig. 5 as a matplotlib Figure, one row per sample.

    Row keys: x (14,H,W), labels (H,W), pred_labels (H,W), target_prob (H,W), query.
    Optional row keys ``layout_id`` and ``step`` label each row. Columns: the input map, the completed
    map (observed labels where explored, the prediction elsewhere), the ground truth and P_q with
    its colour bar; one legend names the classes, unknown space and the overlays.
    """
    if not rows:
        raise ValueError("prediction_figure: no rows")
    h, w = rows[0]["labels"].shape
    n = len(rows)
    panel_h = PANEL_IN * h / w
    fig = render.new_figure(4 * PANEL_IN + 3.4, n * panel_h + 0.5 + (0.3 if title else 0.0), _dpi(w, scale))
    axes = fig.subplots(n, 4, squeeze=False)
    heads = ("input: seen by the robot", "completed map: seen + predicted", "ground truth")
    image = None
    for i, r in enumerate(rows):
        explored = r["x"][3] > 0.5
        q = int(r["query"])
        ax_in, ax_pred, ax_gt, ax_pq = axes[i]
        _draw_observation(ax_in, r["x"])
        render.show_map(ax_pred, sem.colorize(completed_map(r["pred_labels"], r["labels"], explored)))
        render.outline(ax_pred, explored, BOUNDARY_RGB)
        render.show_map(ax_gt, sem.colorize(r["labels"].astype(np.uint8)))
        image = render.show_pq(ax_pq, r["target_prob"])
        render.outline(ax_pq, explored, BOUNDARY_RGB)
        for k, ax in enumerate(axes[i]):
            render.map_axes(ax, heads[k] if titles and i == 0 and k < 3 else None,
                            _row_label(r, i) if k == 0 else None, FONT)
        ax_pq.set_title(f"P_q, q = {render.class_label(q)}", fontsize=FONT)
    render.pq_colorbar(fig, image, list(axes[:, 3]), rows=n)
    render.figure_legend(fig, _map_legend_entries())
    if title:
        fig.suptitle(title, fontsize=FONT + 1)
    return fig


def heatmap_over_time_figure(
    frames: Sequence[Mapping[str, np.ndarray]], labels: np.ndarray, query: int, scale: int = 1,
    layout_id: str | None = None,
) -> np.ndarray:
    """Fig. 4 as an RGB array (`heatmap_over_time_plot` drawn)."""
    return render.figure_rgb(heatmap_over_time_plot(frames, labels, query, scale, layout_id))


def heatmap_over_time_plot(
    frames: Sequence[Mapping[str, np.ndarray]], labels: np.ndarray, query: int, scale: int = 1,
    layout_id: str | None = None,
) -> Any:
    """Fig. 4 as a matplotlib Figure: top row the observation at each frame, bottom row P_q.

    Frames have keys x, target_prob, step. The last column is the ground truth and the true mask of the
    queried class; the rows are labelled (with ``layout_id`` when given), P_q has its colour bar and one
    legend names the map colours.
    """
    if not frames:
        raise ValueError("heatmap_over_time_figure: no frames")
    h, w = labels.shape
    cols = len(frames) + 1
    qname = render.class_label(query)
    fig = render.new_figure(cols * PANEL_IN + 1.4, 2 * PANEL_IN * h / w + 1.4, _dpi(w, scale))
    axes = fig.subplots(2, cols, squeeze=False)
    image = None
    for k, f in enumerate(frames):
        explored = f["x"][3] > 0.5
        _draw_observation(axes[0, k], f["x"])
        image = render.show_pq(axes[1, k], f["target_prob"])
        render.outline(axes[1, k], explored, BOUNDARY_RGB)
        render.map_axes(axes[0, k], f"step {int(f['step'])}", None, FONT)
        render.map_axes(axes[1, k], None, None, FONT)
    render.show_map(axes[0, -1], sem.colorize(labels.astype(np.uint8)))
    render.show_pq(axes[1, -1], (labels == query).astype(np.float32))
    render.map_axes(axes[0, -1], "ground truth", None, FONT)
    render.map_axes(axes[1, -1], f"true {qname} cells", None, FONT)
    top = "observed map" if layout_id is None else f"{layout_id}\nobserved map"
    axes[0, 0].set_ylabel(top, fontsize=FONT)
    axes[1, 0].set_ylabel(f"P_q, q = {qname}", fontsize=FONT)
    render.pq_colorbar(fig, image, list(axes[1, :]))
    render.figure_legend(fig, _map_legend_entries(), below=True)
    where = "" if layout_id is None else f", {layout_id}"
    fig.suptitle(f"target heatmap over one episode{where}, q = {qname}", fontsize=FONT + 1)
    return fig


def supervision_figure(labels: np.ndarray, explored: np.ndarray, scale: int = 2) -> np.ndarray:
    """Fig. 3: the ground truth each supervision mode sees; unsupervised pixels are hatched grey."""
    gt = sem.colorize(labels.astype(np.uint8))
    h, w = labels.shape
    yy, xx = np.mgrid[0:h, 0:w]
    hatch = np.where(((yy + xx) // 3) % 2 == 0, 90, 160).astype(np.uint8)[..., None].repeat(3, axis=2)
    panels = []
    for name, mask in (("all", np.ones_like(explored, bool)), ("observed (copy)", explored),
                       ("unexplored (SemSight)", ~explored)):
        img = np.where(mask[..., None], gt, hatch)
        frac = 100.0 * mask.mean()
        panels.append(render.titled(render.upscale(img, scale), f"{name}: {frac:.0f}% px"))
    hatched = ("not supervised (hatched)", ((90,) * 3, (160,) * 3))
    return render.hstack(panels + [render.legend(panels[0].shape[0], width=190, extra=[hatched])])


def read_csv_log(path: str | Path) -> dict[str, list[tuple[int, float]]]:
    """Series {column: [(step, value), ...]} from a Lightning CSVLogger metrics.csv."""
    series: dict[str, list[tuple[int, float]]] = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            step = int(float(row.get("step") or 0))
            for k, v in row.items():
                if k in ("step", "epoch") or v in ("", None):
                    continue
                series.setdefault(k, []).append((step, float(v)))
    return series


#: Readable names of the metrics in log keys ("val/inside/miou" -> "room mIoU").
_METRIC_NAMES = {"loss": "loss", "pa": "PA", "pa_relaxed": "PA relaxed", "fwiou": "FWIoU",
                 "fwiou_relaxed": "FWIoU relaxed", "miou": "room mIoU", "sc": "SC", "pq_auc": "P_q AUC",
                 "pq_ap": "P_q AP", "pq_ece": "P_q ECE", "pq_brier": "P_q Brier score"}
_STAGES = {"train": "training", "val": "validation", "test": "test"}
_REGIONS = {"inside": "unexplored, inside the building", "canvas": "unexplored, whole canvas"}
#: Metrics that are fractions of 1 but are not shown in % (a calibration error, a squared error, a mean).
_NOT_PERCENT = ("loss", "pq_ece", "pq_brier", "explored_pq_mean")


def curve_labels(key: str) -> tuple[str, str, float]:
    """(title, y-axis label, factor) of one logged key: fractions are shown in % (factor 100)."""
    parts = key.split("/")
    stage = _STAGES.get(parts[0], parts[0]) if len(parts) > 1 else ""
    metric = parts[-1]
    name = _METRIC_NAMES.get(metric, metric.replace("_", " "))
    region = _REGIONS.get(parts[1]) if len(parts) > 2 else None
    title = f"{stage} {name}".strip() + (f"\n({region})" if region else "")
    percent = metric not in _NOT_PERCENT and not metric.endswith("loss")
    return title, (f"{name} (%)" if percent else name), (100.0 if percent else 1.0)


CURVE_KEYS = ("train/loss", "val/loss", "val/canvas/miou", "val/inside/miou", "val/inside/pq_auc")


def training_curves_figure(logs: Mapping[str, str | Path], keys: Sequence[str] = CURVE_KEYS) -> np.ndarray:
    """Training curves of several runs (name -> metrics.csv), one subplot per key, as an RGB array."""
    return render.figure_rgb(training_curves_plot(logs, keys))


def training_curves_plot(logs: Mapping[str, str | Path], keys: Sequence[str] = CURVE_KEYS) -> Any:
    """Training curves of several runs (name -> metrics.csv), one subplot per key, as a matplotlib Figure.

    The x axis is the training iteration (Lightning's global step); metrics that are fractions are
    plotted in %, losses as they are.
    """
    data = {name: read_csv_log(p) for name, p in logs.items()}
    present = [k for k in keys if any(k in d for d in data.values())]
    if not present:
        raise ValueError(f"none of {', '.join(keys)} found in the logs {', '.join(map(str, logs.values()))}")
    fig = render.new_figure(3.6 * len(present), 3.3, dpi=100)
    axes = fig.subplots(1, len(present), squeeze=False)[0]
    for ax, key in zip(axes, present, strict=True):
        title, ylabel, factor = curve_labels(key)
        for name, d in data.items():
            if key in d:
                s, v = zip(*d[key], strict=True)
                ax.plot(s, np.asarray(v) * factor, label=name, marker="." if len(s) < 30 else None)
        ax.set_title(title, fontsize=FONT + 1)
        ax.set_xlabel("training iteration", fontsize=FONT)
        ax.set_ylabel(ylabel, fontsize=FONT)
        ax.tick_params(labelsize=FONT - 1)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=FONT - 1, title="run", title_fontsize=FONT - 1)
    return fig
