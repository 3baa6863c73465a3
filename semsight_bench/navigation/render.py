"""Trajectory figures in the style of the paper's Fig. 6: the policies side by side on one episode.

Each panel shows the true map where it was explored when the episode ended (grey elsewhere, the
unexplored target cells tinted so the goal is visible), the trajectory (black line), the start
(white disk) and the final position (red disk), titled with the policy, steps and outcome; one
legend names the classes, unknown space and each overlay.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from semsight_bench import render
from semsight_bench import semantics as sem
from semsight_bench.navigation.episodes import NavEpisode
from semsight_bench.navigation.runner import Trace

SCALE = 2
UNKNOWN_RGB = (120, 120, 120)
TRAJECTORY_RGB = (0, 0, 0)
START_RGB = (255, 255, 255)
END_RGB = (220, 0, 0)
PANEL_IN = 3.2
FONT = 9


def panel_image(labels: np.ndarray, trace: Trace, target: int) -> np.ndarray:
    """A panel's map (RGB uint8): explored truth, grey unknown, the unseen target cells tinted."""
    rgb = sem.colorize(labels, unknown=~trace.explored, unknown_rgb=UNKNOWN_RGB).astype(np.float32)
    hidden_target = (labels == target) & ~trace.explored
    rgb[hidden_target] = 0.5 * rgb[hidden_target] + 0.5 * sem.PALETTE[target]
    return rgb.astype(np.uint8)


def _hidden_target_rgb(target: int) -> tuple[int, ...]:
    mix = 0.5 * np.asarray(UNKNOWN_RGB, np.float32) + 0.5 * sem.PALETTE[target].astype(np.float32)
    return tuple(int(v) for v in mix.astype(np.uint8))


def _title(trace: Trace) -> str:
    r = trace.record
    outcome = "found" if r.success else f"failed ({r.end_reason})"
    seen = f"target seen at step {r.steps}, reached at {r.steps_to_reach}"
    return f"{r.policy}: {outcome}, SPL {r.spl:.2f}\n{seen}"


def draw_panel(ax: Any, labels: np.ndarray, trace: Trace, target: int) -> None:
    """One policy's panel on a matplotlib axes: map, trajectory, start and end markers, title."""
    render.show_map(ax, panel_image(labels, trace, target))
    path = np.asarray(trace.path, np.float64)
    ax.plot(path[:, 1], path[:, 0], color=render.mpl_colour(TRAJECTORY_RGB), linewidth=1.0)
    for (row, col), rgb in ((path[0], START_RGB), (path[-1], END_RGB)):
        ax.plot(col, row, linestyle="none", marker="o", markersize=6, markerfacecolor=render.mpl_colour(rgb),
                markeredgecolor="black")
    render.map_axes(ax, _title(trace), None, FONT)


def legend_entries(target: int) -> list[Any]:
    """The trajectory figure's legend: classes, unknown space, the unseen target, path and robot."""
    return [*render.class_entries(),
            render.swatch(render.UNKNOWN_LABEL, UNKNOWN_RGB),
            render.swatch(f"target ({render.class_label(target)}), not seen yet", _hidden_target_rgb(target)),
            render.line_entry("trajectory", TRAJECTORY_RGB, width=1.0),
            render.marker_entry("robot at the start", START_RGB),
            render.marker_entry("robot at the end (current)", END_RGB)]


def trajectory_plot(labels: np.ndarray, traces: list[Trace], target: int, scale: int = SCALE,
                    caption: str | None = None) -> Any:
    """A matplotlib Figure: one panel per trace, the legend on the right, ``caption`` on top."""
    h, w = labels.shape
    dpi = float(np.clip(w * max(1, scale) / PANEL_IN, 100.0, 200.0))
    fig = render.new_figure(len(traces) * PANEL_IN + 2.6, PANEL_IN * h / w + 0.9, dpi)
    axes = fig.subplots(1, len(traces), squeeze=False)[0]
    for ax, trace in zip(axes, traces, strict=True):
        draw_panel(ax, labels, trace, target)
    render.figure_legend(fig, legend_entries(target))
    if caption:
        fig.suptitle(caption, fontsize=FONT + 1)
    return fig


def episode_figure(labels: np.ndarray, episode: NavEpisode, traces: Mapping[str, Trace],
                   scale: int = SCALE) -> np.ndarray:
    """All policies' panels of one episode side by side with a legend and a caption."""
    caption = (f"episode {episode.index}: {episode.layout_id}, target {render.class_label(episode.target)}, "
               f"shortest path l = {episode.shortest_path_px:.0f} px")
    return render.figure_rgb(trajectory_plot(labels, list(traces.values()), episode.target, scale,
                                             caption))


def write_figures(out_dir: str | Path, labels_of, episodes: list[NavEpisode],
                  traces: Mapping[str, Mapping[int, Trace]], prefix: str = "nav") -> list[Path]:
    """Write one PNG per episode that every policy in ``traces`` kept; ``labels_of(episode)`` is its map."""
    paths = []
    for ep in episodes:
        per_policy = {name: t[ep.index] for name, t in traces.items() if ep.index in t}
        if not per_policy:
            continue
        img = episode_figure(labels_of(ep), ep, per_policy)
        paths.append(render.write_png(Path(out_dir) / f"{prefix}_episode{ep.index:04d}.png", img))
    return paths
