"""Paper-style figures as PNG, from plain NumPy arrays (no model code here).

- `prediction_figure`  (Fig. 5): input exploration map | predicted completed map | ground truth | target heatmap
- `heatmap_over_time_figure` (Fig. 4): the target heatmap over one episode's frames
- `supervision_figure` (Fig. 3): which pixels each supervision mode supervises
- `training_curves_figure`: loss and validation metrics from Lightning CSV logs
Trajectory figures (Fig. 6) live with navigation (`semsight_bench.navigation`).
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path

import cv2
import numpy as np

from semsight_bench import render
from semsight_bench import semantics as sem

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


def completed_map(pred_labels: np.ndarray, labels: np.ndarray, explored: np.ndarray) -> np.ndarray:
    """Observed ground truth where explored, prediction elsewhere (the map SC is computed on)."""
    return np.where(explored, labels, pred_labels).astype(np.uint8)


def _boundary(img: np.ndarray, explored: np.ndarray) -> np.ndarray:
    """Draw the explored/unexplored boundary in black so the predicted part is visible."""
    edge = cv2.morphologyEx(explored.astype(np.uint8), cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)) > 0
    out = img.copy()
    out[edge] = (0, 0, 0)
    return out


def prediction_figure(
    rows: Sequence[Mapping[str, np.ndarray]], scale: int = 2, titles: bool = True
) -> np.ndarray:
    """Fig. 5: one row per sample with keys x (14,H,W), labels (H,W), pred_labels (H,W), target_prob (H,W), query."""
    out_rows = []
    for i, r in enumerate(rows):
        explored = r["x"][3] > 0.5
        q = int(r["query"])
        panels = [
            ("input exploration map", observation_image(r["x"])),
            ("predicted completed map", _boundary(sem.colorize(completed_map(r["pred_labels"], r["labels"], explored)), explored)),
            ("ground truth", sem.colorize(r["labels"].astype(np.uint8))),
            (f"P(q={sem.CLASS_NAMES[q]})", _boundary(render.heatmap(r["target_prob"]), explored)),
        ]
        imgs = [render.upscale(p, scale) for _, p in panels]
        if titles and i == 0:
            imgs = [render.titled(im, t) for im, (t, _) in zip(imgs, panels, strict=True)]
        out_rows.append(render.hstack(imgs))
    body = render.vstack(out_rows)
    return render.hstack([body, render.legend(min(body.shape[0], 260))])


def heatmap_over_time_figure(
    frames: Sequence[Mapping[str, np.ndarray]], labels: np.ndarray, query: int, scale: int = 1
) -> np.ndarray:
    """Fig. 4: top row the observation at each frame, bottom row P_q; frames have keys x, target_prob, step."""
    top, bottom = [], []
    for f in frames:
        explored = f["x"][3] > 0.5
        top.append(render.titled(render.upscale(observation_image(f["x"]), scale), f"step {int(f['step'])}"))
        bottom.append(render.upscale(_boundary(render.heatmap(f["target_prob"]), explored), scale))
    gt = render.titled(render.upscale(sem.colorize(labels.astype(np.uint8)), scale), "ground truth")
    mask = render.upscale(render.heatmap((labels == query).astype(np.float32)), scale)
    grid = render.vstack([render.hstack(top + [gt]), render.hstack(bottom + [mask])])
    return render.titled(grid, f"target heatmap over time, q = {sem.CLASS_NAMES[query]}")


def supervision_figure(labels: np.ndarray, explored: np.ndarray, scale: int = 2) -> np.ndarray:
    """Fig. 3: the ground truth each supervision mode sees; unsupervised pixels are hatched grey."""
    gt = sem.colorize(labels.astype(np.uint8))
    h, w = labels.shape
    yy, xx = np.mgrid[0:h, 0:w]
    hatch = np.where(((yy + xx) // 3) % 2 == 0, 90, 160).astype(np.uint8)[..., None].repeat(3, axis=2)
    panels = []
    for name, mask in (("all", np.ones_like(explored, bool)), ("observed (copy)", explored), ("unexplored (SemSight)", ~explored)):
        img = np.where(mask[..., None], gt, hatch)
        frac = 100.0 * mask.mean()
        panels.append(render.titled(render.upscale(img, scale), f"{name}: {frac:.0f}% px"))
    return render.hstack(panels + [render.legend(panels[0].shape[0])])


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


def training_curves_figure(logs: Mapping[str, str | Path], keys: Sequence[str] = ("train/loss", "val/loss", "val/inside/miou", "val/inside/pa", "val/inside/pq_auc")) -> np.ndarray:
    """Training curves of several runs (name -> metrics.csv), one subplot per key, as an RGB array."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = {name: read_csv_log(p) for name, p in logs.items()}
    present = [k for k in keys if any(k in d for d in data.values())]
    if not present:
        raise ValueError(f"none of {', '.join(keys)} found in the logs {', '.join(map(str, logs.values()))}")
    fig, axes = plt.subplots(1, len(present), figsize=(3.6 * len(present), 3.0), dpi=100, squeeze=False)
    for ax, key in zip(axes[0], present, strict=True):
        for name, d in data.items():
            if key in d:
                s, v = zip(*d[key], strict=True)
                ax.plot(s, v, label=name, marker="." if len(s) < 30 else None)
        ax.set_title(key)
        ax.set_xlabel("step")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.canvas.draw()
    rgb = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return rgb
