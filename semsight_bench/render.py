"""Small OpenCV rendering helpers shared by every image the project writes (plans, episodes, figures)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from semsight_bench import semantics as sem


def legend(height: int, classes: Sequence[int] = tuple(range(sem.NUM_CLASSES)), width: int = 150) -> np.ndarray:
    """RGB legend column (height, width, 3): one colour swatch and class name per class."""
    img = np.full((height, width, 3), 255, np.uint8)
    row_h = max(12, min(22, height // max(1, len(classes))))
    for i, cls in enumerate(classes):
        y = 4 + i * row_h
        if y + row_h > height:
            break
        cv2.rectangle(img, (4, y), (4 + row_h - 4, y + row_h - 4), tuple(int(v) for v in sem.PALETTE[cls]), -1)
        cv2.rectangle(img, (4, y), (4 + row_h - 4, y + row_h - 4), (0, 0, 0), 1)
        cv2.putText(img, sem.CLASS_NAMES[cls], (row_h + 6, y + row_h - 7), cv2.FONT_HERSHEY_SIMPLEX,
                    0.38, (0, 0, 0), 1, cv2.LINE_AA)
    return img


def upscale(img: np.ndarray, factor: int) -> np.ndarray:
    """Nearest-neighbour upscale so that single-pixel structures stay visible."""
    return img if factor == 1 else cv2.resize(img, None, fx=factor, fy=factor, interpolation=cv2.INTER_NEAREST)


def titled(img: np.ndarray, title: str, bar: int = 18) -> np.ndarray:
    """Put a white title bar above an RGB image."""
    top = np.full((bar, img.shape[1], 3), 255, np.uint8)
    cv2.putText(top, title, (3, bar - 5), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
    return np.concatenate([top, img], axis=0)


def hstack(images: Sequence[np.ndarray], gap: int = 4) -> np.ndarray:
    """Stack RGB images left to right (padding heights with white), separated by ``gap`` white pixels."""
    h = max(im.shape[0] for im in images)
    parts = []
    for i, im in enumerate(images):
        if im.shape[0] < h:
            im = np.concatenate([im, np.full((h - im.shape[0], im.shape[1], 3), 255, np.uint8)], axis=0)
        parts.append(im)
        if i < len(images) - 1 and gap:
            parts.append(np.full((h, gap, 3), 255, np.uint8))
    return np.concatenate(parts, axis=1)


def vstack(images: Sequence[np.ndarray], gap: int = 4) -> np.ndarray:
    """Stack RGB images top to bottom (padding widths with white)."""
    w = max(im.shape[1] for im in images)
    parts = []
    for i, im in enumerate(images):
        if im.shape[1] < w:
            im = np.concatenate([im, np.full((im.shape[0], w - im.shape[1], 3), 255, np.uint8)], axis=1)
        parts.append(im)
        if i < len(images) - 1 and gap:
            parts.append(np.full((gap, w, 3), 255, np.uint8))
    return np.concatenate(parts, axis=0)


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
