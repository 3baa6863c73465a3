"""Leak probe: how much the canvas placement alone tells about where the unexplored building lies.

When every plan is centred on the canvas, the part of the building a robot has seen also fixes the
part it has not: mirror the observed building's box through the canvas centre and the footprint
box follows. This module measures that leak on any episode dataset, with NumPy only:

* mirrored-box probe, per evaluated (layout, frame): the observed building (explored pixels whose
  label is not ``outside``), its bounding box B_obs, the true footprint box B_true (every
  non-outside pixel), and IoU(hull(B_obs u mirror(B_obs, p)), B_true) against IoU(B_obs, B_true)
  for p = the canvas centre and for the fixed point that maximises the mean gain on the train
  split (coarse-to-fine grid search over the whole canvas, so a constant offset of the placement
  moves the point rather than defeating it);
* the spread over layouts of the footprint's canvas share and of its box centre's offset from
  the canvas centre.

Boxes are float64 ``(top, left, bottom, right)`` in pixel-edge coordinates: pixel (i, j) spans
[i, i+1) x [j, j+1), so a box of pixels r0..r1-1 is ``(r0, c0, r1, c1)``; a box whose bottom <= top
or right <= left is empty (area 0, IoU 0). A frame whose observed building is empty gains nothing
(both IoUs are 0) but still counts in every mean.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from semsight_bench.dataset import format as fmt
from semsight_bench.errors import UserError
from semsight_bench.semantics import OUTSIDE

#: Frames evaluated unless told otherwise (the recorded frames that protocol v2 evaluates).
DEFAULT_FRAMES: tuple[int, ...] = tuple(range(10))
#: Points per axis of the coarse search grid (edges included), candidates refined, refinement stop (px).
COARSE_POINTS = 33
TOP_CANDIDATES = 3
FINE_SPACING_PX = 0.1
_REFINE_POINTS = 9


# ----------------------------------------------------------------------------------------- boxes
def bounding_box(mask: np.ndarray) -> np.ndarray:
    """(4,) float64 box of the True pixels of a (H,W) mask; all zeros (empty) when there is none."""
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return np.zeros(4, np.float64)
    cols = np.flatnonzero(mask.any(axis=0))
    return np.array([rows[0], cols[0], rows[-1] + 1, cols[-1] + 1], np.float64)


def box_area(boxes: np.ndarray) -> np.ndarray:
    """Area of (..., 4) boxes; 0 for empty ones."""
    b = np.asarray(boxes, np.float64)
    return np.maximum(b[..., 2] - b[..., 0], 0.0) * np.maximum(b[..., 3] - b[..., 1], 0.0)


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU of broadcastable (..., 4) boxes; 0 where the union is empty."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    ih = np.maximum(np.minimum(a[..., 2], b[..., 2]) - np.maximum(a[..., 0], b[..., 0]), 0.0)
    iw = np.maximum(np.minimum(a[..., 3], b[..., 3]) - np.maximum(a[..., 1], b[..., 1]), 0.0)
    inter = ih * iw
    union = box_area(a) + box_area(b) - inter
    return np.divide(inter, union, out=np.zeros_like(union), where=union > 0)


def mirror_hull(boxes: np.ndarray, point: Sequence[float], canvas: tuple[int, int]) -> np.ndarray:
    """Hull of each (N,4) box and its mirror image through ``point`` (row, col), clipped to the canvas.

    The mirror of [lo, hi] through c is [2c - hi, 2c - lo]; empty boxes stay empty.
    """
    b = np.asarray(boxes, np.float64).reshape(-1, 4)
    (pr, pc), (h, w) = point, canvas
    out = np.stack([
        np.clip(np.minimum(b[:, 0], 2 * pr - b[:, 2]), 0, h),
        np.clip(np.minimum(b[:, 1], 2 * pc - b[:, 3]), 0, w),
        np.clip(np.maximum(b[:, 2], 2 * pr - b[:, 0]), 0, h),
        np.clip(np.maximum(b[:, 3], 2 * pc - b[:, 1]), 0, w),
    ], axis=1)
    out[box_area(b) <= 0] = 0.0
    return out


def _axis_terms(lo: np.ndarray, hi: np.ndarray, true_lo: np.ndarray, true_hi: np.ndarray,
                centres: np.ndarray, length: float) -> tuple[np.ndarray, np.ndarray]:
    """(P,N) hull-interval length and its overlap with the true interval, for each mirror centre."""
    c = np.asarray(centres, np.float64)[:, None]
    h_lo = np.clip(np.minimum(lo, 2 * c - hi), 0, length)
    h_hi = np.clip(np.maximum(hi, 2 * c - lo), 0, length)
    size = np.maximum(h_hi - h_lo, 0.0)
    overlap = np.maximum(np.minimum(h_hi, true_hi) - np.maximum(h_lo, true_lo), 0.0)
    return size, overlap


def gain_grid(observed: np.ndarray, true: np.ndarray, rows: np.ndarray, cols: np.ndarray,
              canvas: tuple[int, int]) -> np.ndarray:
    """(len(rows), len(cols)) mean gain IoU(hull, true) - IoU(observed, true) per mirror point.

    The hull is separable (its rows depend on the point's row only), so each axis is computed once
    and the IoU assembled per grid row. Empty observed boxes count with gain 0.
    """
    observed, true = np.asarray(observed, np.float64), np.asarray(true, np.float64)
    n_total = observed.shape[0]
    if n_total == 0:
        raise ValueError("gain_grid: no boxes")
    keep = box_area(observed) > 0
    obs, tru = observed[keep], true[keep]
    base = box_iou(obs, tru)
    size_r, over_r = _axis_terms(obs[:, 0], obs[:, 2], tru[:, 0], tru[:, 2], rows, canvas[0])
    size_c, over_c = _axis_terms(obs[:, 1], obs[:, 3], tru[:, 1], tru[:, 3], cols, canvas[1])
    area_true = box_area(tru)
    out = np.empty((len(rows), len(cols)), np.float64)
    for i in range(len(rows)):
        inter = over_r[i] * over_c
        union = size_r[i] * size_c + area_true - inter
        iou = np.divide(inter, union, out=np.zeros_like(union), where=union > 0)
        out[i] = (iou - base).sum(axis=1) / n_total
    return out


def best_fixed_point(observed: np.ndarray, true: np.ndarray, canvas: tuple[int, int],
                     coarse: int = COARSE_POINTS, candidates: int = TOP_CANDIDATES,
                     spacing: float = FINE_SPACING_PX) -> tuple[tuple[float, float], float]:
    """The mirror point (row, col) with the largest mean gain, and that gain.

    A ``coarse`` x ``coarse`` grid over the whole canvas (edges included), then each of the best
    ``candidates`` grid points is refined by 9 x 9 grids, each spanning one previous step either
    side, until the grid spacing is below ``spacing`` px. Ties keep the first point in row-major
    order, so the answer is deterministic.
    """
    if coarse < 2 or candidates < 1 or not spacing > 0:
        raise ValueError("best_fixed_point: coarse must be >= 2, candidates >= 1, spacing > 0")
    h, w = canvas
    rows, cols = np.linspace(0.0, h, coarse), np.linspace(0.0, w, coarse)
    grid = gain_grid(observed, true, rows, cols, canvas)
    order = np.argsort(-grid, axis=None, kind="stable")[:candidates]
    best_point, best_gain = (float(rows[0]), float(cols[0])), -math.inf
    for flat in order:
        i, j = np.unravel_index(int(flat), grid.shape)
        r, c, gain = float(rows[i]), float(cols[j]), float(grid[i, j])
        span_r, span_c = h / (coarse - 1), w / (coarse - 1)
        while True:
            rr = np.clip(r + np.linspace(-span_r, span_r, _REFINE_POINTS), 0.0, h)
            cc = np.clip(c + np.linspace(-span_c, span_c, _REFINE_POINTS), 0.0, w)
            fine = gain_grid(observed, true, rr, cc, canvas)
            k, m = np.unravel_index(int(np.argmax(fine)), fine.shape)
            if fine[k, m] > gain:
                r, c, gain = float(rr[k]), float(cc[m]), float(fine[k, m])
            span_r, span_c = span_r * 2 / (_REFINE_POINTS - 1), span_c * 2 / (_REFINE_POINTS - 1)
            if max(span_r, span_c) < spacing:  # the grid just searched had this spacing
                break
        if gain > best_gain:
            best_point, best_gain = (r, c), gain
    return best_point, best_gain


def _integral(mask: np.ndarray) -> np.ndarray:
    """(H+1, W+1) int64 summed-area table of a (H,W) mask."""
    out = np.zeros((mask.shape[0] + 1, mask.shape[1] + 1), np.int64)
    np.cumsum(np.cumsum(mask, axis=0, dtype=np.int64), axis=1, out=out[1:, 1:])
    return out


def pixels_in_box(table: np.ndarray, box: np.ndarray) -> int:
    """Count of mask pixels whose centre lies in ``box`` (closed), from the mask's `_integral` table."""
    h, w = table.shape[0] - 1, table.shape[1] - 1
    if box_area(box) <= 0:
        return 0
    r0 = int(np.clip(math.ceil(box[0] - 0.5), 0, h))
    c0 = int(np.clip(math.ceil(box[1] - 0.5), 0, w))
    r1 = int(np.clip(math.floor(box[2] - 0.5) + 1, r0, h))
    c1 = int(np.clip(math.floor(box[3] - 0.5) + 1, c0, w))
    return int(table[r1, c1] - table[r0, c1] - table[r1, c0] + table[r0, c0])


# ----------------------------------------------------------------------------------------- reading
@dataclass
class LayoutFrames:
    """One stored layout with the explored masks of the selected frames."""

    labels: np.ndarray  # (H,W) uint8
    path: np.ndarray  # (S+1,2) float32
    steps: np.ndarray  # (F,) step of each selected frame
    explored: np.ndarray  # (F,H,W) bool


def split_shards(directory: str | Path, split: str) -> list[fmt.ShardInfo]:
    """The manifest's shards of ``split``; UserError when the split holds no layouts."""
    manifest = fmt.load_manifest(directory)
    shards = [s for s in manifest.shards_of(split) if s.layouts > 0]
    if not shards:
        raise UserError(f"{Path(directory) / fmt.MANIFEST_NAME}: shards: split {split!r} has no layouts")
    return shards


def iter_layouts(directory: str | Path, split: str, frames: Sequence[int],
                 canvas: tuple[int, int] | None = None) -> Iterator[LayoutFrames]:
    """Every layout of ``split`` with the explored masks of ``frames`` (checksums verified).

    UserError (naming the shard and field) when a frame is not recorded or a shard's canvas differs
    from ``canvas`` (or from the first shard's).
    """
    frames = list(frames)
    if not frames:
        raise UserError("frames: at least one frame index is needed")
    for shard_info in split_shards(directory, split):
        path = Path(directory) / shard_info.file
        shard = fmt.read_shard(path, sha256=shard_info.sha256)
        recorded = shard.frame_steps.shape[1]
        bad = [f for f in frames if not 0 <= f < recorded]
        if bad:
            raise UserError(f"{path}: frame_steps: frame {bad[0]} not recorded (frames 0-{recorded - 1})")
        shape = (int(shard.labels.shape[1]), int(shard.labels.shape[2]))
        if canvas is None:
            canvas = shape
        elif shape != canvas:
            raise UserError(f"{path}: labels: canvas {shape[0]}x{shape[1]}, expected {canvas[0]}x{canvas[1]} "
                            "like the other shards")
        for i in range(shard.num_layouts):
            yield LayoutFrames(labels=shard.labels[i], path=shard.path[i], steps=shard.frame_steps[i, frames],
                               explored=fmt.unpack_explored(shard.explored[i, frames], shard.width))


# ----------------------------------------------------------------------------------------- scan
@dataclass
class SplitScan:
    """Boxes of one split: one row per (layout, frame), layouts in manifest order, frames as selected."""

    split: str
    canvas: tuple[int, int]
    frames: tuple[int, ...]
    observed: np.ndarray  # (N,4) B_obs
    true: np.ndarray  # (N,4) B_true, repeated per frame
    frame: np.ndarray  # (N,) recorded frame index
    footprint_share: np.ndarray  # (L,) non-outside pixels / canvas pixels
    box_share: np.ndarray  # (L,) B_true area / canvas area
    centre_offset: np.ndarray  # (L,2) B_true centre - canvas centre (rows, cols), px
    unexplored_inside: np.ndarray  # (N,) unexplored non-outside pixels
    covered: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (N,) of those in the box

    @property
    def layouts(self) -> int:
        return int(self.footprint_share.shape[0])

    @property
    def centre(self) -> tuple[float, float]:
        return (self.canvas[0] / 2.0, self.canvas[1] / 2.0)


def scan_split(directory: str | Path, split: str, frames: Sequence[int] = DEFAULT_FRAMES,
               points: Mapping[str, Sequence[float]] | None = None,
               canvas: tuple[int, int] | None = None) -> SplitScan:
    """Boxes and footprint figures of ``split``; with ``points``, also the unexplored inside pixels
    that B_obs (key ``observed``) and each named point's mirrored hull cover."""
    frames = tuple(int(f) for f in frames)
    points = dict(points or {})
    observed, true, frame_idx, unexplored, shares, box_shares, offsets = [], [], [], [], [], [], []
    covered: dict[str, list[int]] = {name: [] for name in ["observed", *points]}
    for lay in iter_layouts(directory, split, frames, canvas):
        canvas = (int(lay.labels.shape[0]), int(lay.labels.shape[1]))
        inside = lay.labels != OUTSIDE
        t = bounding_box(inside)
        shares.append(inside.mean())
        box_shares.append(box_area(t) / (canvas[0] * canvas[1]))
        offsets.append(((t[0] + t[2]) / 2 - canvas[0] / 2, (t[1] + t[3]) / 2 - canvas[1] / 2)
                       if box_area(t) > 0 else (0.0, 0.0))
        for f, explored in zip(frames, lay.explored, strict=True):
            b = bounding_box(explored & inside)
            observed.append(b)
            true.append(t)
            frame_idx.append(f)
            hidden = inside & ~explored
            unexplored.append(int(hidden.sum()))
            if points:
                table = _integral(hidden)
                covered["observed"].append(pixels_in_box(table, b))
                for name, p in points.items():
                    covered[name].append(pixels_in_box(table, mirror_hull(b, p, canvas)[0]))
    assert canvas is not None  # iter_layouts yields at least one layout or raises
    return SplitScan(
        split=split, canvas=canvas, frames=frames,
        observed=np.asarray(observed, np.float64).reshape(-1, 4),
        true=np.asarray(true, np.float64).reshape(-1, 4),
        frame=np.asarray(frame_idx, np.int64), footprint_share=np.asarray(shares, np.float64),
        box_share=np.asarray(box_shares, np.float64),
        centre_offset=np.asarray(offsets, np.float64).reshape(-1, 2),
        unexplored_inside=np.asarray(unexplored, np.int64),
        covered={k: np.asarray(v, np.int64) for k, v in covered.items()} if points else {},
    )


# ----------------------------------------------------------------------------------------- summaries
def mean_sd(values: np.ndarray) -> dict[str, float]:
    """``{"mean", "sd"}`` (population sd) of a 1-D array; NaN for an empty one."""
    v = np.asarray(values, np.float64)
    if v.size == 0:
        return {"mean": float("nan"), "sd": float("nan")}
    return {"mean": float(v.mean()), "sd": float(v.std())}


def footprint_spread(scan: SplitScan) -> dict[str, dict[str, float]]:
    """Spread over layouts of the footprint's canvas share and of its box centre's offset (px)."""
    off = scan.centre_offset
    return {"area_share": mean_sd(scan.footprint_share), "box_area_share": mean_sd(scan.box_share),
            "centre_offset_rows_px": mean_sd(off[:, 0]), "centre_offset_cols_px": mean_sd(off[:, 1]),
            "centre_offset_px": mean_sd(np.hypot(off[:, 0], off[:, 1]))}


def _share(covered: np.ndarray, total: np.ndarray) -> float:
    s = int(total.sum())
    return float(covered.sum() / s) if s > 0 else float("nan")


def mirror_summary(scan: SplitScan, points: Mapping[str, Sequence[float]],
                   train_gains: Mapping[str, float] | None = None) -> dict[str, object]:
    """Mean IoUs, gains and covered shares of B_obs and of each point's mirrored hull on ``scan``.

    Covered shares pool pixels over frames: covered unexplored inside pixels / all of them.
    ``train_gains`` (point name -> mean gain on train) is copied in as each point's ``train_gain``.
    """
    base = box_iou(scan.observed, scan.true)
    observed_cov = _share(scan.covered["observed"], scan.unexplored_inside) if scan.covered else None
    out: dict[str, object] = {"evaluated_frames": int(base.size),
                              "frames_without_building": int((box_area(scan.observed) <= 0).sum()),
                              "observed_iou": float(base.mean()), "observed_coverage": observed_cov}
    per_frame: dict[str, list[float]] = {
        "frame": [int(f) for f in scan.frames],
        "observed_iou": [float(base[scan.frame == f].mean()) for f in scan.frames],
    }
    for name, p in points.items():
        iou = box_iou(mirror_hull(scan.observed, p, scan.canvas), scan.true)
        entry: dict[str, object] = {
            "point": [float(p[0]), float(p[1])],
            "offset_from_centre": [float(p[0] - scan.centre[0]), float(p[1] - scan.centre[1])],
            "iou": float(iou.mean()),
            "gain": float((iou - base).mean()),
            "coverage": _share(scan.covered[name], scan.unexplored_inside) if name in scan.covered else None,
        }
        if train_gains is not None and name in train_gains:
            entry["train_gain"] = float(train_gains[name])
        out[name] = entry
        per_frame[f"{name}_iou"] = [float(iou[scan.frame == f].mean()) for f in scan.frames]
    out["per_frame"] = per_frame
    return out


def run_probe(directory: str | Path, split: str = "val",
              frames: Sequence[int] = DEFAULT_FRAMES) -> dict[str, object]:
    """Parts computed from boxes alone: the mirrored-box probe (point searched on train, applied to
    ``split``) and the footprint spread of both splits, as a JSON-ready dict."""
    for name in ("train", split):  # both splits must hold layouts before any shard is read
        split_shards(directory, name)
    train = scan_split(directory, "train", frames)
    best, train_gain = best_fixed_point(train.observed, train.true, train.canvas)
    points = {"centre": train.centre, "best": best}
    evaluated = scan_split(directory, split, frames, points=points, canvas=train.canvas)
    centre_train = float(gain_grid(train.observed, train.true, np.array([train.centre[0]]),
                                   np.array([train.centre[1]]), train.canvas)[0, 0])
    mirror = mirror_summary(evaluated, points, {"centre": centre_train, "best": train_gain})
    return {"dataset": str(directory), "split": split, "frames": [int(f) for f in frames],
            "canvas": [int(train.canvas[0]), int(train.canvas[1])],
            "layouts": {"train": train.layouts, split: evaluated.layouts}, "mirror": mirror,
            "footprint": {split: footprint_spread(evaluated), "train": footprint_spread(train)}}
