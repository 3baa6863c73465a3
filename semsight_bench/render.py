"""Rendering helpers shared by every image the project writes (plans, episodes, figures).

OpenCV helpers compose pixel-exact RGB arrays (plans, episode strips); the matplotlib helpers below
them build the labelled figures (colour bars, legends, axis labels) and return them as RGB arrays
too, so every figure is written by `write_png`. Matplotlib is driven through its object API on an
Agg canvas: no pyplot state, no backend switch.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from semsight_bench import semantics as sem

#: The label of every P_q colour bar (the target map is a probability per pixel).
PQ_LABEL = "P_q (probability of the queried class)"
#: Colormap of every P_q heatmap (matplotlib's; `heatmap` uses OpenCV's copy of it).
PQ_CMAP = "inferno"
#: Legend name of the grey the figures paint where the robot has not looked.
UNKNOWN_LABEL = "unknown (unexplored)"


def legend(height: int, classes: Sequence[int] = tuple(range(sem.NUM_CLASSES)), width: int = 150,
           extra: Sequence[tuple[str, Sequence[int]]] = ()) -> np.ndarray:
    """RGB legend column (height, width, 3): a colour swatch and name per class, then per ``extra`` entry.

    ``extra`` holds (name, RGB) pairs for what a picture shows besides the classes, e.g.
    ``(UNKNOWN_LABEL, (120, 120, 120))`` for unexplored space; a pair of RGB triples draws a striped
    swatch (for a hatched area).
    """
    img = np.full((height, width, 3), 255, np.uint8)
    entries = [(sem.CLASS_NAMES[c], [sem.PALETTE[c]]) for c in classes]
    entries += [(name, list(rgb) if np.ndim(rgb) == 2 else [rgb]) for name, rgb in extra]
    row_h = max(12, min(22, (height - 4) // max(1, len(entries))))  # 4 px top margin
    for i, (name, colours) in enumerate(entries):
        y = 4 + i * row_h
        if y + row_h > height:
            break
        side = row_h - 4
        yy, xx = np.mgrid[0:side, 0:side]
        stripe = ((yy + xx) // 3) % len(colours)
        img[y:y + side, 4:4 + side] = np.asarray(colours, np.uint8)[stripe]
        cv2.rectangle(img, (4, y), (4 + side, y + side), (0, 0, 0), 1)
        cv2.putText(img, name, (row_h + 6, y + row_h - 7), cv2.FONT_HERSHEY_SIMPLEX,
                    0.38, (0, 0, 0), 1, cv2.LINE_AA)
    return img


def upscale(img: np.ndarray, factor: int) -> np.ndarray:
    """Nearest-neighbour upscale so that single-pixel structures stay visible."""
    return img if factor == 1 else cv2.resize(
        img, None, fx=factor, fy=factor, interpolation=cv2.INTER_NEAREST)


def titled(img: np.ndarray, title: str, bar: int = 18) -> np.ndarray:
    """Put a white title bar above an RGB image."""
    top = np.full((bar, img.shape[1], 3), 255, np.uint8)
    cv2.putText(top, title, (3, bar - 5), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
    return np.concatenate([top, img], axis=0)


def _stack(images: Sequence[np.ndarray], gap: int, axis: int) -> np.ndarray:
    """Concatenate RGB images along ``axis``, padding the other side with white, ``gap`` white px apart."""
    other = 1 - axis
    size = max(im.shape[other] for im in images)
    parts = []
    for i, im in enumerate(images):
        if im.shape[other] < size:
            pad = [im.shape[0], im.shape[1], 3]
            pad[other] = size - im.shape[other]
            im = np.concatenate([im, np.full(pad, 255, np.uint8)], axis=other)
        parts.append(im)
        if i < len(images) - 1 and gap:
            parts.append(np.full((size, gap, 3) if axis == 1 else (gap, size, 3), 255, np.uint8))
    return np.concatenate(parts, axis=axis)


def hstack(images: Sequence[np.ndarray], gap: int = 4) -> np.ndarray:
    """Stack RGB images left to right (padding heights with white), separated by ``gap`` white pixels."""
    return _stack(images, gap, axis=1)


def vstack(images: Sequence[np.ndarray], gap: int = 4) -> np.ndarray:
    """Stack RGB images top to bottom (padding widths with white)."""
    return _stack(images, gap, axis=0)


def heatmap(prob: np.ndarray) -> np.ndarray:
    """RGB rendering of a [0,1] probability map with OpenCV's inferno colormap."""
    u8 = np.clip(np.nan_to_num(prob) * 255.0, 0, 255).astype(np.uint8)
    return cv2.cvtColor(cv2.applyColorMap(u8, cv2.COLORMAP_INFERNO), cv2.COLOR_BGR2RGB)


def write_png(path: str | Path, rgb: np.ndarray) -> Path:
    """Write an RGB uint8 image as PNG (creating parent directories); raises OSError if OpenCV fails."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR)):
        raise OSError(f"{path}: could not write PNG")
    return path


# --- matplotlib figures -------------------------------------------------------------------------


def class_label(cls: int) -> str:
    """A class name as a legend shows it ("living room", not "living_room")."""
    return sem.CLASS_NAMES[cls].replace("_", " ")


def new_figure(width_in: float, height_in: float, dpi: float = 100.0) -> Any:
    """A matplotlib Figure on its own Agg canvas, laid out by constrained layout."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # lazy: matplotlib costs ~1 s
    from matplotlib.figure import Figure  # lazy: ~1 s; plans and episode strips (OpenCV) do without it

    fig = Figure(figsize=(width_in, height_in), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def figure_rgb(fig: Any) -> np.ndarray:
    """Draw a Figure and return it as an (H,W,3) uint8 RGB array."""
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def map_axes(ax: Any, title: str | None = None, ylabel: str | None = None, fontsize: float = 9) -> None:
    """A map panel: no ticks (pixels carry no unit here), a thin frame, optional title and row label."""
    ax.set_xticks([])
    ax.set_yticks([])
    for spine in ax.spines.values():
        spine.set_linewidth(0.5)
    if title:
        ax.set_title(title, fontsize=fontsize)
    if ylabel:
        ax.set_ylabel(ylabel, fontsize=fontsize)


def show_map(ax: Any, rgb: np.ndarray) -> Any:
    """Draw an RGB map pixel for pixel (nearest neighbour, no smoothing of class borders)."""
    return ax.imshow(rgb, interpolation="nearest")


def show_pq(ax: Any, prob: np.ndarray) -> Any:
    """Draw a P_q map on the fixed [0, 1] scale every P_q colour bar shows; returns the image."""
    return ax.imshow(np.nan_to_num(prob), cmap=PQ_CMAP, vmin=0.0, vmax=1.0, interpolation="nearest")


def outline(ax: Any, mask: np.ndarray, rgb: Sequence[int], width: float = 1.0,
            min_hole_px: int | None = None) -> Any:
    """Draw the border of a boolean mask (e.g. explored space) as a line, keeping the axes' limits.

    Holes in the mask smaller than ``min_hole_px`` (default 1/1000 of the map, at least 16 px: the
    unseen wall corners inside explored rooms) get no ring of their own, so the line reads as one
    border. Returns the ContourSet, or None when the mask has no border.
    """
    if not mask.any() or mask.all():
        return None
    if min_hole_px is None:
        min_hole_px = max(16, mask.size // 1000)
    count, comp, stats, _ = cv2.connectedComponentsWithStats((~mask).astype(np.uint8), connectivity=4)
    small = np.flatnonzero(stats[:, cv2.CC_STAT_AREA] < min_hole_px)
    filled = mask | np.isin(comp, small[small > 0]) if count > 1 else mask
    xlim, ylim = ax.get_xlim(), ax.get_ylim()
    lines = ax.contour(filled.astype(np.float32), levels=[0.5], colors=[mpl_colour(rgb)], linewidths=width)
    ax.set_xlim(xlim)
    ax.set_ylim(ylim)
    return lines


def mpl_colour(rgb: Sequence[int]) -> tuple[float, float, float]:
    """An 8-bit RGB triple as matplotlib's 0-1 floats (so legends use the palette's exact colours)."""
    return tuple(float(v) / 255.0 for v in rgb)


def swatch(label: str, rgb: Sequence[int]) -> Any:
    """A legend entry for an area painted in ``rgb`` (a filled square with a thin black edge)."""
    from matplotlib.patches import Patch  # lazy: matplotlib costs ~1 s (see new_figure)

    return Patch(facecolor=mpl_colour(rgb), edgecolor="black", linewidth=0.5, label=label)


def line_entry(label: str, rgb: Sequence[int], width: float = 1.5) -> Any:
    """A legend entry for a drawn line (trajectory, outline)."""
    from matplotlib.lines import Line2D  # lazy: matplotlib costs ~1 s (see new_figure)

    return Line2D([], [], color=mpl_colour(rgb), linewidth=width, label=label)


def marker_entry(label: str, rgb: Sequence[int], edge: Sequence[int] = (0, 0, 0), size: float = 7) -> Any:
    """A legend entry for a round marker (a robot position)."""
    from matplotlib.lines import Line2D  # lazy: matplotlib costs ~1 s (see new_figure)

    return Line2D([], [], linestyle="none", marker="o", markersize=size, markerfacecolor=mpl_colour(rgb),
                  markeredgecolor=mpl_colour(edge), label=label)


def class_entries(classes: Sequence[int] = tuple(range(sem.NUM_CLASSES))) -> list[Any]:
    """One swatch per class, in the semantic palette every map uses."""
    return [swatch(class_label(c), sem.PALETTE[c]) for c in classes]


def figure_legend(fig: Any, entries: Sequence[Any], fontsize: float = 8, below: bool = False) -> Any:
    """The figure's one legend, outside the panels: on the right, or ``below`` them in rows of 8 entries."""
    if below:
        return fig.legend(handles=list(entries), loc="outside lower center", fontsize=fontsize, frameon=False,
                          ncols=min(8, len(entries)), handlelength=1.6, columnspacing=1.2)
    return fig.legend(handles=list(entries), loc="outside right upper", fontsize=fontsize, frameon=False,
                      handlelength=1.6)


def pq_colorbar(fig: Any, image: Any, axes: Any, rows: int = 1, fontsize: float = 8) -> Any:
    """The P_q colour bar beside ``axes`` (one axes or a list spanning ``rows`` rows), labelled `PQ_LABEL`."""
    bar = fig.colorbar(image, ax=axes, ticks=[0.0, 0.25, 0.5, 0.75, 1.0], shrink=0.9, fraction=0.04,
                       aspect=20 * max(1, rows), pad=0.02)
    bar.set_label(PQ_LABEL, fontsize=fontsize)
    bar.ax.tick_params(labelsize=fontsize)
    return bar
