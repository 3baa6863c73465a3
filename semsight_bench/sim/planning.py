"""Geodesic distance and shortest paths on a traversable mask (8-connected), reusable by navigation.

Moves go to the 8 neighbours with cost 1 (axis) or sqrt(2) (diagonal); a diagonal move is allowed
only when both cells it passes between are traversable too (no corner cutting), so a straight
segment between consecutive path cells never touches a blocked cell. Distances are exact
Dijkstra distances (compiled with numba), so a path can be read back by descending the field.
"""

from __future__ import annotations

import math
import threading

import cv2
import numpy as np
from numba import njit

# neighbour offsets: the 4 axis moves first, then the 4 diagonals (compile-time constants for numba)
_DR = (-1, 1, 0, 0, -1, -1, 1, 1)
_DC = (0, 0, -1, 1, -1, 1, -1, 1)


@njit(cache=True, nogil=True)
def _is_front(explored, trav, r, c, h, w):  # pragma: no cover - compiled
    """Frontier test of one cell: explored, traversable, a 4-neighbour unexplored."""
    if explored[r, c] == 0 or trav[r, c] == 0:
        return False
    return ((r > 0 and explored[r - 1, c] == 0) or (r + 1 < h and explored[r + 1, c] == 0)
            or (c > 0 and explored[r, c - 1] == 0) or (c + 1 < w and explored[r, c + 1] == 0))


@njit(cache=True, nogil=True)
def _cluster_at_least(explored, trav, u, min_size, mark, token, stack):  # pragma: no cover - compiled
    """Whether the 8-connected frontier cluster of cell ``u`` has >= ``min_size`` cells.

    Flood-fills from ``u`` and stops as soon as ``min_size`` cells are found; a smaller cluster is
    exhausted and all its cells keep ``mark == token`` so later pops skip them.
    """
    h, w = explored.shape
    mark[u] = token
    count = 1
    top = 0
    stack[top] = u
    top += 1
    while top > 0 and count < min_size:
        top -= 1
        v = stack[top]
        vr = v // w
        vc = v - vr * w
        for ddr in range(-1, 2):
            r = vr + ddr
            if r < 0 or r >= h:
                continue
            for ddc in range(-1, 2):
                c = vc + ddc
                if c < 0 or c >= w:
                    continue
                x = r * w + c
                if mark[x] != token and _is_front(explored, trav, r, c, h, w):
                    mark[x] = token
                    count += 1
                    stack[top] = x
                    top += 1
    return count >= min_size


@njit(cache=True, nogil=True)
def _dijkstra(mask, sources, targets, max_dist, dist, ka, va, kb, vb,
              explored, trav, min_size, mark, token, stack):  # pragma: no cover - compiled
    """Fill ``dist`` (flat, pre-set to inf) from ``sources``; stop at the first settled target cell.

    Targets are the cells of the uint8 mask ``targets`` (shape (0, 0): none) or, when ``min_size``
    > 0, frontier cells of ``explored``/``trav`` whose 8-connected frontier cluster has at least
    ``min_size`` cells (sources excluded), tested lazily as cells are settled.

    Exact Dijkstra for the two edge costs {1, sqrt 2} with one FIFO queue per cost: cells are
    settled in non-decreasing distance, so each queue receives non-decreasing keys and the smaller
    of the two heads is always the global minimum (no heap, O(1) per operation). Each settled cell
    pushes at most 4 entries per queue, so queues of 4*H*W + len(sources) never overflow. Cells not
    settled when the search stops are reset to inf, so every finite value is exact. Returns the target
    hit or -1.
    """
    h, w = mask.shape
    sq2 = math.sqrt(2.0)
    mf = mask.ravel()
    tg = targets.ravel()
    ef = explored.ravel()
    tf = trav.ravel()
    uh = np.uint64(h)
    uw = np.uint64(w)
    fmode = min_size > 0
    ha = 0
    ta = 0
    hb = 0
    tb = 0
    use_t = targets.shape[0] == h and targets.shape[1] == w
    for i in range(sources.shape[0]):
        s = sources[i]
        if dist[s] != 0.0:
            dist[s] = 0.0
            ka[ta] = 0.0
            va[ta] = s
            ta += 1
    hit = -1
    while ha < ta or hb < tb:
        if hb == tb or (ha < ta and ka[ha] <= kb[hb]):
            d = ka[ha]
            u = va[ha]
            ha += 1
        else:
            d = kb[hb]
            u = vb[hb]
            hb += 1
        if d > dist[u]:
            continue
        if use_t and tg[u] != 0:
            hit = u
            break
        if d > max_dist:
            dist[u] = math.inf
            break
        ur = u // w
        uc = u - ur * w
        front = False
        for k in range(8):
            vr = ur + _DR[k]
            vc = uc + _DC[k]
            if np.uint64(vr) >= uh or np.uint64(vc) >= uw:
                continue
            v = vr * w + vc
            if k < 4:
                if fmode and ef[v] == 0:
                    front = True
                if mf[v] == 0:
                    continue
                nd = d + 1.0
                if nd < dist[v]:
                    dist[v] = nd
                    ka[ta] = nd
                    va[ta] = v
                    ta += 1
            else:
                if mf[v] == 0 or mf[ur * w + vc] == 0 or mf[vr * w + uc] == 0:
                    continue
                nd = d + sq2
                if nd < dist[v]:
                    dist[v] = nd
                    kb[tb] = nd
                    vb[tb] = v
                    tb += 1
        if front and d > 0.0 and mark[u] != token and ef[u] != 0 and tf[u] != 0:
            if _cluster_at_least(explored, trav, u, min_size, mark, token, stack):
                hit = u
                break
    # entries still queued with their current value are tentative: forget them
    for i in range(ha, ta):
        if ka[i] == dist[va[i]]:
            dist[va[i]] = math.inf
    for i in range(hb, tb):
        if kb[i] == dist[vb[i]]:
            dist[vb[i]] = math.inf
    return hit


class _Workspace(threading.local):
    """Per-thread buffers for `_dijkstra` (queues, frontier marks), reused across calls."""

    def __init__(self) -> None:
        self.size = -1
        self.bufs: tuple[np.ndarray, ...] = ()
        self.mark = np.zeros(0, np.int32)
        self.stack = np.zeros(0, np.int64)
        self.token = 0
        self.empty = np.zeros((0, 0), np.uint8)

    def get(self, n: int) -> tuple[np.ndarray, ...]:
        if n > self.size:
            self.size = max(n, 4 * 256 * 256 + 1024)
            self.bufs = (np.empty(self.size, np.float64), np.empty(self.size, np.int64),
                         np.empty(self.size, np.float64), np.empty(self.size, np.int64))
        return self.bufs

    def frontier_args(self, cells: int) -> tuple[np.ndarray, int, np.ndarray]:
        """Mark array, a fresh token and a flood stack for `cells` grid cells."""
        if self.mark.shape[0] < cells:
            self.mark = np.zeros(cells, np.int32)
            self.stack = np.zeros(cells, np.int64)
            self.token = 0
        self.token += 1
        if self.token >= 2**31 - 1:
            self.mark[:] = 0
            self.token = 1
        return self.mark, self.token, self.stack


_WS = _Workspace()


@njit(cache=True, nogil=True)
def _descend(mask, dist, goal, out):  # pragma: no cover - compiled
    """Follow the steepest exact predecessor from ``goal`` to a source (dist 0); returns length or -1."""
    h, w = mask.shape
    sq2 = math.sqrt(2.0)
    u = goal
    n = 0
    out[n] = u
    n += 1
    while dist[u] > 0.0:
        ur = u // w
        uc = u - ur * w
        best = -1
        best_d = math.inf
        for k in range(8):
            vr = ur + _DR[k]
            vc = uc + _DC[k]
            if vr < 0 or vr >= h or vc < 0 or vc >= w:
                continue
            v = vr * w + vc
            if k >= 4:
                if mask[ur, vc] == 0 or mask[vr, uc] == 0:
                    continue
                nd = dist[v] + sq2
            else:
                nd = dist[v] + 1.0
            if dist[v] < dist[u] and nd < best_d:
                best_d = nd
                best = v
        if best < 0 or n >= out.shape[0]:
            return -1
        u = best
        out[n] = u
        n += 1
    return n


def as_mask_u8(mask: np.ndarray) -> np.ndarray:
    """C-contiguous uint8 view/copy of a boolean mask (the compiled kernels' only input type)."""
    if mask.dtype == np.bool_ and mask.flags.c_contiguous:
        return mask.view(np.uint8)
    return np.ascontiguousarray(mask, dtype=np.uint8)


def _flat_sources(sources, shape: tuple[int, int]) -> np.ndarray:
    src = np.asarray(sources)
    if src.dtype == np.bool_ and src.shape == shape:
        return np.flatnonzero(src).astype(np.int64)
    src = np.atleast_2d(np.rint(src).astype(np.int64))
    if src.shape[-1] != 2:
        raise ValueError(f"sources must be a (H,W) bool mask or (N,2) cells, got shape {src.shape}")
    h, w = shape
    if src.size and (src[:, 0].min() < 0 or src[:, 0].max() >= h or src[:, 1].min() < 0
                     or src[:, 1].max() >= w):
        raise ValueError(f"source cells outside the {h}x{w} grid")
    return src[:, 0] * w + src[:, 1]


def _search(m: np.ndarray, sources, targets: np.ndarray, max_dist: float,
            *frontier) -> tuple[np.ndarray, tuple[int, int] | None]:
    """`_dijkstra` over the uint8 mask ``m``; ``frontier`` = its (explored, trav, min_size, mark, token,
    stack) arguments. Returns ((H,W) distances, the target hit or None)."""
    h, w = m.shape
    dist = np.full(h * w, np.inf)
    src = _flat_sources(sources, (h, w))
    hit = _dijkstra(m, src, targets, float(max_dist), dist, *_WS.get(4 * h * w + src.shape[0]), *frontier)
    return dist.reshape(h, w), (None if hit < 0 else (int(hit // w), int(hit % w)))


def geodesic_distance(mask: np.ndarray, sources, targets: np.ndarray | None = None,
                      max_dist: float = math.inf) -> tuple[np.ndarray, tuple[int, int] | None]:
    """Exact 8-connected geodesic distance over ``mask`` from a set of source cells.

    ``sources``: (H,W) bool mask or (N,2) (row, col) cells (a source need not be in ``mask``).
    With ``targets`` (bool (H,W)), the search stops at the nearest target cell and returns it;
    cells not settled by then (farther than that target, or beyond ``max_dist``) are inf.
    Returns ((H,W) float64 distances, inf where unreachable; nearest target (row, col) or None).
    """
    m = as_mask_u8(mask)
    e = _WS.empty
    t = as_mask_u8(targets) if targets is not None else e
    if targets is not None and t.shape != m.shape:
        raise ValueError(f"targets shape {t.shape} != mask shape {m.shape}")
    return _search(m, sources, t, max_dist, e, e, 0, _WS.mark, 0, _WS.stack)


def nearest_frontier(mask: np.ndarray, sources, explored: np.ndarray, traversable: np.ndarray, min_size: int,
                     max_dist: float = math.inf) -> tuple[np.ndarray, tuple[int, int] | None]:
    """Geodesic search over ``mask`` that stops at the nearest frontier cell of a large-enough cluster.

    Same result as ``geodesic_distance(mask, sources, targets=valid_frontier_mask(explored,
    traversable, min_size) & mask)`` with the source cells excluded from the targets, but only the
    cells nearer than the goal are touched: each settled frontier cell's cluster is flood-filled
    until ``min_size`` cells are found (small clusters are remembered and skipped).
    """
    m = as_mask_u8(mask)
    if explored.shape != m.shape or traversable.shape != m.shape:
        raise ValueError("explored and traversable must be shaped like mask")
    return _search(m, sources, _WS.empty, max_dist, as_mask_u8(explored), as_mask_u8(traversable),
                   max(1, int(min_size)), *_WS.frontier_args(m.size))


def extract_path(mask: np.ndarray, dist: np.ndarray, goal: tuple[int, int]) -> np.ndarray:
    """Shortest path (K,2) int32 cells from the nearest source to ``goal`` by descending ``dist``.

    ``dist`` must come from `geodesic_distance` on the same ``mask``; raises ValueError when
    ``goal`` is unreachable (inf).
    """
    h, w = dist.shape
    g = int(goal[0]) * w + int(goal[1])
    flat = np.ascontiguousarray(dist, dtype=np.float64).reshape(-1)
    if not np.isfinite(flat[g]):
        raise ValueError(f"goal {tuple(goal)} is not reachable")
    out = np.empty(int(flat[g]) + 2 + int(flat[g] * 0.5) + 2, np.int64)
    n = _descend(as_mask_u8(mask), flat, g, out)
    if n < 0:
        raise ValueError(f"could not descend the distance field from {tuple(goal)} (not from this mask?)")
    cells = out[:n][::-1]
    return np.stack(np.divmod(cells, w), axis=1).astype(np.int32)


def shortest_path(mask: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> np.ndarray | None:
    """Shortest 8-connected path (K,2) int32 from ``start`` to ``goal`` over ``mask``, or None."""
    tgt = np.zeros(mask.shape, np.bool_)
    tgt[int(goal[0]), int(goal[1])] = True
    dist, hit = geodesic_distance(mask, [start], targets=tgt)
    return None if hit is None else extract_path(mask, dist, hit)


def eroded_traversable(traversable: np.ndarray, radius: int) -> np.ndarray:
    """Cells whose whole ``radius`` disk is traversable (outside the grid counts as blocked)."""
    if radius <= 0:
        return traversable.astype(bool, copy=True)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    er = cv2.erode(traversable.astype(np.uint8), kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return er.astype(bool)


def path_length(points: np.ndarray) -> float:
    """Euclidean length of a polyline of (row, col) points."""
    p = np.asarray(points, dtype=np.float64)
    return float(np.hypot(*np.diff(p, axis=0).T).sum()) if len(p) > 1 else 0.0
