"""Model input and targets from an episode state or a stored frame (docs/data.md).

Input x has 14 channels, float32 values in {0, 1}:

====  ==========================================================================
0     robot position: filled disk of radius 2 px (``cv2.circle``, 8-connected) at
      the rounded ``path[step]``
1     trajectory H_t: ``cv2.polylines`` of the rounded ``path[:step+1]``
      (thickness 1, 8-connected; a single pose is one pixel)
2     obstacles B_t = E_t & (labels == wall)
3     explored E_t
4-13  local semantic map = one_hot(labels) * E_t, channels in semantics order
====  ==========================================================================

Positions are (row, col) floats; "rounded" means ``floor(v + 0.5)`` (round half up, unlike
NumPy's round-half-even), so the same pose always lands on the same pixel.

This module is on the data-loading hot path: every input is written from a `pack_state` plane in one
compiled pass (numba) straight into the output buffer, which may be a slot of a preallocated batch.

Targets: ``labels`` (ground-truth channel codes), ``explored``, a query q (a room class 0-5) and
the target mask Y_q = 1[labels == q]. Query rules:

* training (`sample_query`): uniform over the room classes present in the layout that still
  have at least one unexplored pixel; if every present room class is fully explored, uniform
  over the present room classes; if the layout has no room pixel at all, living_room.
* evaluation (`eval_query`): deterministic per (layout id, frame): the same candidate set as
  training, sorted, indexed by ``(crc32(layout_id) + frame) % len(candidates)``, so successive
  frames of a layout cycle through its classes and every run evaluates the same queries.
"""

from __future__ import annotations

import zlib

import cv2
import numpy as np
from numba import njit

from semsight_bench import semantics as sem

NUM_CHANNELS = 4 + sem.NUM_CLASSES
_WALL, _NUM_CLASSES = sem.WALL, sem.NUM_CLASSES  # plain ints: the compiled kernels read them as constants
CH_ROBOT, CH_TRAJECTORY, CH_OBSTACLES, CH_EXPLORED, CH_SEMANTIC = 0, 1, 2, 3, 4
ROBOT_RADIUS_PX = 2
_ROOM_CLASSES = np.array(sem.ROOM_CLASSES, dtype=np.int64)


def round_px(v: np.ndarray) -> np.ndarray:
    """Round half up to int32 pixel coordinates (the rule used for every rasterised pose)."""
    return np.floor(np.asarray(v, dtype=np.float64) + 0.5).astype(np.int32)


def rasterise_pose(path: np.ndarray, step: int, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Channels 0 (robot disk at path[step]) and 1 (polyline of path[:step+1]) as (H,W) uint8 planes."""
    path = np.asarray(path)
    if path.ndim != 2 or path.shape[1] != 2:
        raise ValueError(f"path must be (S+1, 2) (row, col), got shape {path.shape}")
    if not 0 <= step < path.shape[0]:
        raise ValueError(f"step {step} outside 0..{path.shape[0] - 1} of the path")
    robot = np.zeros(shape, np.uint8)
    traj = np.zeros(shape, np.uint8)
    pts = round_px(path[: step + 1])[:, ::-1]  # (x=col, y=row) for OpenCV
    if pts.shape[0] == 1:
        pts = np.concatenate([pts, pts])  # cv2.polylines draws nothing for a single point
    cv2.polylines(traj, [np.ascontiguousarray(pts).reshape(-1, 1, 2)], False, 1, 1, cv2.LINE_8)
    cv2.circle(robot, (int(pts[-1, 0]), int(pts[-1, 1])), ROBOT_RADIUS_PX, 1, -1, cv2.LINE_8)
    return robot, traj


#: Bits of a packed sample byte: labels in bits 0-3, then explored, robot disk, trajectory.
LABEL_MASK, BIT_EXPLORED, BIT_ROBOT, BIT_TRAJECTORY = 0x0F, 0x10, 0x20, 0x40


def pack_state(labels: np.ndarray, explored: np.ndarray, robot: np.ndarray, traj: np.ndarray,
               out: np.ndarray | None = None) -> np.ndarray:
    """One uint8 per pixel holding everything the input and targets are derived from.

    ``labels | explored << 4 | robot << 5 | trajectory << 6`` (each mask 0/1 or bool). A packed
    plane is 1 byte/pixel against 56 for the float32 input, and warps as a single channel with
    nearest sampling (fill = outside, all bits clear).
    """
    _check_state(labels, explored)
    out = np.empty(labels.shape, np.uint8) if out is None else out
    np.left_shift(_u8(explored), 4, out=out)
    out |= labels
    out |= _u8(robot) << 5
    out |= _u8(traj) << 6
    return out


@njit(cache=True, nogil=True)
def _fill_from_packed(packed, out):  # pragma: no cover - compiled
    """All 14 channels of ``out`` (14,H,W) float32 from a packed (H,W) uint8 plane.

    Row by row, one output plane at a time: the 14 planes lie a power of two apart, and writing
    all of them per pixel thrashes the L1 cache sets.
    """
    h, w = packed.shape
    lab = np.empty(w, np.uint8)
    fe = np.empty(w, np.float32)
    for i in range(h):
        for j in range(w):
            lab[j] = packed[i, j] & 15
            fe[j] = np.float32((packed[i, j] >> 4) & 1)
        for j in range(w):
            out[0, i, j] = np.float32((packed[i, j] >> 5) & 1)
        for j in range(w):
            out[1, i, j] = np.float32((packed[i, j] >> 6) & 1)
        for j in range(w):
            out[2, i, j] = fe[j] * np.float32(lab[j] == 7)
        for j in range(w):
            out[3, i, j] = fe[j]
        for c in range(10):
            for j in range(w):
                out[4 + c, i, j] = fe[j] * np.float32(lab[j] == c)


def encode_packed(packed: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """The 14-channel input from a `pack_state` plane; equals `encode_input` of the same state."""
    if packed.ndim != 2 or packed.dtype != np.uint8:
        raise ValueError(f"packed must be (H,W) uint8, got {packed.dtype} {packed.shape}")
    if out is None:
        out = np.empty((NUM_CHANNELS, *packed.shape), np.float32)
    _fill_from_packed(packed, out)
    return out


@njit(cache=True, nogil=True)
def _fill_pooled_from_packed(packed, k, out):  # pragma: no cover - compiled
    """``out`` (14,H/k,W/k) float32: each channel's mean over the k x k blocks of ``packed`` (H,W) uint8.

    Counts per block, then ``count / k**2`` in float32: the value `F.avg_pool2d` gives for the
    encoded {0, 1} planes (a sum of at most k**2 ones is exact, then one division).
    """
    ho, wo = packed.shape[0] // k, packed.shape[1] // k
    counts = np.zeros((NUM_CHANNELS, wo), np.int32)
    area = np.float32(k * k)
    for bi in range(ho):
        counts[:] = 0
        for i in range(bi * k, bi * k + k):
            for j in range(wo * k):
                v = packed[i, j]
                bj = j // k
                counts[0, bj] += (v >> 5) & 1
                counts[1, bj] += (v >> 6) & 1
                if (v >> 4) & 1:
                    lab = v & 15
                    counts[3, bj] += 1
                    if lab == _WALL:
                        counts[2, bj] += 1
                    if lab < _NUM_CLASSES:
                        counts[4 + lab, bj] += 1
        for c in range(NUM_CHANNELS):
            for bj in range(wo):
                out[c, bi, bj] = np.float32(counts[c, bj]) / area


def _check_blocks(packed: np.ndarray, k: int, what: str) -> tuple[int, int]:
    """(H, W) of a packed (H,W) uint8 plane whose sides ``k`` divides (``what`` names k in the error)."""
    if packed.ndim != 2 or packed.dtype != np.uint8:
        raise ValueError(f"packed must be (H,W) uint8, got {packed.dtype} {packed.shape}")
    h, w = packed.shape
    if k < 1 or h % k or w % k:
        raise ValueError(f"{what} {k} must be >= 1 and divide the plane's {h}x{w}")
    return h, w


def encode_packed_pooled(packed: np.ndarray, k: int, out: np.ndarray | None = None) -> np.ndarray:
    """The 14-channel input of a `pack_state` plane average-pooled by ``k`` (``F.avg_pool2d(x, k)`` of
    `encode_packed`, bit for bit), without writing the full-resolution planes: the input of a network
    that pools its input first, for 1/k**2 of the memory traffic."""
    h, w = _check_blocks(packed, k, "pooling")
    shape = (NUM_CHANNELS, h // k, w // k)
    if out is None:
        out = np.empty(shape, np.float32)
    elif out.shape != shape or out.dtype != np.float32 or not out.flags.c_contiguous:
        raise ValueError(f"out must be a C-contiguous {shape} float32 array, got {out.dtype} {out.shape}")
    _fill_pooled_from_packed(packed, int(k), out)
    return out


@njit(cache=True, nogil=True)
def _class_counts(labels, explored):  # pragma: no cover - compiled
    counts = np.zeros((2, 10), np.int64)
    h, w = labels.shape
    for i in range(h):
        for j in range(w):
            lab = labels[i, j]
            counts[0, lab] += 1
            counts[1, lab] += np.int64(explored[i, j] == 0)
    return counts


def _u8(mask: np.ndarray) -> np.ndarray:
    return mask.view(np.uint8) if mask.dtype == np.bool_ else mask


def _check_state(labels: np.ndarray, explored: np.ndarray) -> None:
    if labels.ndim != 2 or labels.dtype != np.uint8:
        raise ValueError(f"labels must be (H,W) uint8 channel codes, got {labels.dtype} {labels.shape}")
    if explored.shape != labels.shape:
        raise ValueError(f"explored shape {explored.shape} != labels shape {labels.shape}")
    if explored.dtype not in (np.bool_, np.uint8):
        raise ValueError(f"explored must be bool or 0/1 uint8, got {explored.dtype}")


@njit(cache=True, nogil=True)
def _fill_cell_counts(packed, s, out):  # pragma: no cover - compiled
    """``out`` (2,C,H/s,W/s) float32 (zeroed): per s x s cell, its pixels counted by explored bit and label
    (labels outside 0..C-1 are not counted)."""
    h, w = packed.shape
    classes = out.shape[1]
    for i in range(h):
        ci = i // s
        for j in range(w):
            v = packed[i, j]
            label = v & 15
            if label < classes:
                out[(v >> 4) & 1, label, ci, j // s] += 1.0


def cell_class_counts(packed: np.ndarray, s: int, out: np.ndarray | None = None) -> np.ndarray:
    """(2, NUM_CLASSES, H/s, W/s) float32 pixel counts of a `pack_state` plane per s x s cell: row 0 the
    unexplored pixels of each label, row 1 the explored ones. What a loss read on cells needs of the labels
    and the explored mask (every supervision mask and target of `predictors.loss` is a sum of these
    counts), without writing either at full resolution. Counts are small integers: exact in float32."""
    h, w = _check_blocks(packed, s, "cell size")
    shape = (2, sem.NUM_CLASSES, h // s, w // s)
    if out is None:
        out = np.zeros(shape, np.float32)
    elif out.shape != shape or out.dtype != np.float32:
        raise ValueError(f"out must be a {shape} float32 array, got {out.dtype} {out.shape}")
    else:
        out[...] = 0.0
    _fill_cell_counts(packed, int(s), out)
    return out


def encode_input(labels: np.ndarray, path: np.ndarray, step: int, explored: np.ndarray,
                 out: np.ndarray | None = None, pool: int = 1) -> np.ndarray:
    """The (14,H,W) float32 input of one episode state (channel table in the module docstring).

    ``labels`` (H,W) uint8 ground truth, ``path`` (S+1,2) float32 (row, col) poses, ``step`` the
    current step, ``explored`` (H,W) bool E_t. ``out`` may be a preallocated (14,H,W) float32 buffer.
    ``pool`` k > 1: the input average-pooled by k, (14,H/k,W/k) (`encode_packed_pooled`, bit for bit
    ``F.avg_pool2d`` of the full input), for a network that pools its input first.
    """
    labels = np.asarray(labels)
    explored = np.asarray(explored)
    _check_state(labels, explored)
    h, w = labels.shape
    robot, traj = rasterise_pose(path, int(step), (h, w))
    packed = pack_state(labels, explored, robot, traj)
    if pool > 1:
        return encode_packed_pooled(packed, int(pool), out)
    if out is None:
        out = np.empty((NUM_CHANNELS, h, w), np.float32)
    elif out.shape != (NUM_CHANNELS, h, w) or out.dtype != np.float32 or not out.flags.c_contiguous:
        raise ValueError(
            f"out must be a C-contiguous (14,{h},{w}) float32 array, got {out.dtype} {out.shape}")
    _fill_from_packed(packed, out)
    return out


def class_counts(labels: np.ndarray, explored: np.ndarray) -> np.ndarray:
    """(2,10) int64 pixel counts per class: row 0 all pixels, row 1 unexplored pixels.

    A pass of its own: a histogram inside the plane-writing loop would stop it from vectorising.
    """
    _check_state(labels, explored)
    return _class_counts(labels, _u8(explored))


def candidates_from_counts(counts: np.ndarray) -> np.ndarray:
    """Candidates of `class_counts`: present rooms with unexplored area, else present, else living_room."""
    present, unexplored = counts[0], counts[1]
    cand = _ROOM_CLASSES[unexplored[_ROOM_CLASSES] > 0]
    if cand.size == 0:
        cand = _ROOM_CLASSES[present[_ROOM_CLASSES] > 0]
    if cand.size == 0:
        cand = np.array([sem.LIVING_ROOM], dtype=np.int64)
    return cand


def query_candidates(labels: np.ndarray, explored: np.ndarray) -> np.ndarray:
    """Room classes (sorted) a query is drawn from (rule in the module docstring)."""
    return candidates_from_counts(class_counts(labels, explored))


def pick_train_query(cand: np.ndarray, rng: np.random.Generator) -> int:
    """Uniform choice among the candidates."""
    return int(cand[rng.integers(cand.size)])


def pick_eval_query(cand: np.ndarray, layout_id: str, frame: int) -> int:
    """Deterministic choice among the candidates for (layout id, frame)."""
    return int(cand[(zlib.crc32(str(layout_id).encode()) + int(frame)) % cand.size])


def sample_query(labels: np.ndarray, explored: np.ndarray, rng: np.random.Generator) -> int:
    """Training query: uniform over `query_candidates` (room classes with unexplored area preferred)."""
    return pick_train_query(query_candidates(labels, explored), rng)


def eval_query(labels: np.ndarray, explored: np.ndarray, layout_id: str, frame: int) -> int:
    """Evaluation query, deterministic per (layout id, frame): cycles through `query_candidates`."""
    return pick_eval_query(query_candidates(labels, explored), layout_id, frame)

