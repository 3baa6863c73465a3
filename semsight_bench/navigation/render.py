"""Trajectory figures in the style of the paper's Fig. 6: the policies side by side on one episode.

Each panel shows the true map where it was explored when the episode ended (grey elsewhere, the
unexplored target cells tinted so the goal is visible), the trajectory (black polyline), the start
(white disk) and the final position (red disk), titled with the policy, steps and outcome.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import cv2
import numpy as np

from semsight_bench import render
from semsight_bench import semantics as sem
from semsight_bench.navigation.episodes import NavEpisode
from semsight_bench.navigation.runner import Trace

SCALE = 2


def panel(labels: np.ndarray, trace: Trace, target: int, scale: int = SCALE) -> np.ndarray:
    """One policy's panel (RGB uint8)."""
    rgb = sem.colorize(labels, unknown=~trace.explored).astype(np.float32)
    hidden_target = (labels == target) & ~trace.explored
    rgb[hidden_target] = 0.5 * rgb[hidden_target] + 0.5 * sem.PALETTE[target]
    img = render.upscale(rgb.astype(np.uint8), scale)
    pts = (trace.path[:, ::-1] * scale + scale / 2.0).round().astype(np.int32)  # (col, row) for OpenCV
    cv2.polylines(img, [pts.reshape(-1, 1, 2)], False, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.circle(img, tuple(int(v) for v in pts[0]), 3 * scale // 2 + 1, (255, 255, 255), -1)
    cv2.circle(img, tuple(int(v) for v in pts[0]), 3 * scale // 2 + 1, (0, 0, 0), 1)
    cv2.circle(img, tuple(int(v) for v in pts[-1]), 3 * scale // 2 + 1, (220, 0, 0), -1)
    r = trace.record
    outcome = "found" if r.success else f"failed ({r.end_reason})"
    return render.titled(img, f"{r.policy}: seen {r.steps}, reached {r.steps_to_reach}, {outcome}, SPL {r.spl:.2f}")


def episode_figure(labels: np.ndarray, episode: NavEpisode, traces: Mapping[str, Trace], scale: int = SCALE) -> np.ndarray:
    """All policies' panels of one episode side by side with a legend and a caption."""
    panels = [panel(labels, t, episode.target, scale) for t in traces.values()]
    row = render.hstack([*panels, render.legend(panels[0].shape[0], sem.ROOM_CLASSES + (sem.DOORWAY, sem.WALL))])
    caption = f"episode {episode.index}: {episode.layout_id}, target {sem.CLASS_NAMES[episode.target]}, l = {episode.shortest_path_px:.0f} px"
    return render.titled(row, caption)


def write_figures(out_dir: str | Path, labels_of, episodes: list[NavEpisode],
                  traces: Mapping[str, Mapping[int, Trace]], prefix: str = "nav") -> list[Path]:
    """Write one PNG per episode that every policy in ``traces`` kept; ``labels_of(layout_index)`` gives its map."""
    paths = []
    for ep in episodes:
        per_policy = {name: t[ep.index] for name, t in traces.items() if ep.index in t}
        if not per_policy:
            continue
        img = episode_figure(labels_of(ep.layout_index), ep, per_policy)
        paths.append(render.write_png(Path(out_dir) / f"{prefix}_episode{ep.index:04d}.png", img))
    return paths
