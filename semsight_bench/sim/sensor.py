"""2-D ray-casting range sensor on the label grid (docs/simulator.md).

Coordinates: a position is (row, col) in pixels with cell centres at integers, so cell (i, j)
covers [i-0.5, i+0.5) x [j-0.5, j+0.5); the sensor sits at the centre of the robot's cell
(`ExplorationState.cell`, a discretisation of at most 0.71 px). A heading is ``atan2(d_row, d_col)``.

Rays are cast at the absolute angles ``k * 360/n`` deg, ``n = ceil(360 / resolution_deg)``; with a
FOV below 360 deg only the rays within ``heading +- fov/2`` are used. Each ray is traversed exactly
cell by cell (Amanatides-Woo) from the cell centre: it marks every cell whose entry distance is
within ``range_px`` and stops at the first blocking (wall) cell, which is itself marked seen. A ray
through an exact lattice corner touches both side cells first and stops if one blocks, so rays
never slip between diagonal wall cells. Doors, rooms and outside do not block.

Speed: the traversals do not depend on where the robot stands, so they are computed once per
(range, resolution) and merged into a prefix tree of cell offsets stored in depth-first order with
subtree-skip pointers. A sensor update is then one compiled pass over that array: visit a node,
mark its cell, and jump over the whole subtree when the cell blocks or leaves the grid. Cells shared
by many rays near the robot are visited once per distinct ray prefix instead of once per ray.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit

from semsight_bench import semantics as sem

_TIE_EPS = 1e-9


def num_rays(resolution_deg: float) -> int:
    """Rays in a full circle for an angular resolution (spacing 360/n <= resolution)."""
    return int(math.ceil(360.0 / resolution_deg - 1e-9))


def ray_cells(angle: float, range_px: float) -> list[tuple[int, int]]:
    """Cell offsets (d_row, d_col) visited by one ray from a cell centre, in order (origin excluded).

    At an exact lattice corner the two side cells come before the diagonal cell.
    """
    dy, dx = math.sin(angle), math.cos(angle)
    out: list[tuple[int, int]] = []
    ix = iy = 0

    def setup(d: float) -> tuple[int, float, float]:
        if d > 1e-12:
            return 1, 1.0 / d, 0.5 / d
        if d < -1e-12:
            return -1, -1.0 / d, -0.5 / d
        return 0, math.inf, math.inf

    sx, tdx, tmx = setup(dx)
    sy, tdy, tmy = setup(dy)
    while True:
        if tmx < tmy - _TIE_EPS:
            if tmx > range_px:
                break
            ix += sx
            tmx += tdx
        elif tmy < tmx - _TIE_EPS:
            if tmy > range_px:
                break
            iy += sy
            tmy += tdy
        else:
            if tmx > range_px:
                break
            out.append((iy, ix + sx))
            out.append((iy + sy, ix))
            ix += sx
            iy += sy
            tmx += tdx
            tmy += tdy
        out.append((iy, ix))
    return out


@dataclass(frozen=True)
class RayTree:
    """Prefix tree of all rays' cell offsets in depth-first order.

    Node i is cell offset (dr[i], dc[i]); its subtree is nodes i+1 .. skip[i]-1; the rays through it
    are the circular index range lo[i]..hi[i] (hi may exceed n_rays - 1, meaning wrap-around).
    """

    dr: np.ndarray  # int16
    dc: np.ndarray  # int16
    skip: np.ndarray  # int32
    lo: np.ndarray  # int32
    hi: np.ndarray  # int32
    n_rays: int

    @property
    def num_nodes(self) -> int:
        return int(self.dr.shape[0])


@lru_cache(maxsize=16)
def ray_tree(range_px: float, resolution_deg: float) -> RayTree:
    """Build (once per process and config) the prefix tree of every ray's traversal."""
    n = num_rays(resolution_deg)
    children: list[dict[tuple[int, int], int]] = [{}]
    cells: list[tuple[int, int]] = [(0, 0)]
    # rays through a node form one circular run of indices; as rays are added in increasing order
    # a second run can only start after a gap (the run that wraps around ray 0)
    lo = [0]
    hi = [n - 1]
    run2 = [-1]
    parent = [-1]
    for k in range(n):
        node = 0
        for cell in ray_cells(2.0 * math.pi * k / n, range_px):
            kids = children[node]
            nxt = kids.get(cell)
            if nxt is None:
                nxt = len(cells)
                kids[cell] = nxt
                children.append({})
                cells.append(cell)
                parent.append(node)
                lo.append(k)
                hi.append(k)
                run2.append(-1)
            elif hi[nxt] == k - 1:
                hi[nxt] = k
            elif run2[nxt] < 0:
                run2[nxt] = k  # gap: a run that must continue to ray n-1 and wrap to lo
            node = nxt
    m = len(cells)
    lo_a = np.asarray(lo, np.int32)
    hi_a = np.asarray(hi, np.int32)
    r2 = np.asarray(run2, np.int32)
    wrap = r2 >= 0
    hi_a[wrap] = hi_a[wrap] + n  # interval run2 .. hi + n
    lo_a[wrap] = r2[wrap]
    size = [1] * m  # subtree sizes (a node is created after its parent)
    for node in range(m - 1, 0, -1):
        size[parent[node]] += size[node]
    order: list[int] = []  # depth-first, children by creation
    stack = [0]
    while stack:
        node = stack.pop()
        order.append(node)
        stack.extend(sorted(children[node].values(), reverse=True))
    skip = np.arange(m, dtype=np.int32) + np.asarray(size, np.int32)[order]  # end of each node's subtree
    cells_arr = np.asarray(cells, np.int32)
    tree = RayTree(dr=cells_arr[order, 0].astype(np.int16), dc=cells_arr[order, 1].astype(np.int16),
                   skip=skip, lo=lo_a[order], hi=hi_a[order], n_rays=n)
    for a in (tree.dr, tree.dc, tree.skip, tree.lo, tree.hi):
        a.flags.writeable = False
    return tree


@njit(cache=True, nogil=True)
def _cast_tree(blocking, explored, r0, c0, dr, dc, skip, lo, hi, n_rays, f0,  # pragma: no cover
               f1, keep, out):
    """One sensor update: walk the ray tree from cell (r0, c0), marking ``explored`` (uint8 view).

    Rays outside the circular index window f0..f1 are skipped (``lo``, ``hi`` None: full circle).
    ``keep`` (uint8 per node, or None) drops a node's observation where 0. New flat indices go to
    ``out`` (which needs one slot more). Returns the number of new cells. numba compiles each
    combination of None arguments apart, so the common case (full circle, no noise) has neither test.
    """
    h, w = blocking.shape
    m = dr.shape[0]
    bf = blocking.ravel()
    ef = explored.ravel()
    uh = np.uint64(h)
    uw = np.uint64(w)
    n = 0
    i = 0
    while i < m:
        if lo is not None:
            a = lo[i]
            b = hi[i]
            if not ((a <= f1 and f0 <= b) or (a <= f1 - n_rays and f0 - n_rays <= b)
                    or (a <= f1 + n_rays and f0 + n_rays <= b)):
                i = skip[i]
                continue
        r = r0 + np.int64(dr[i])
        c = c0 + np.int64(dc[i])
        if np.uint64(r) >= uh or np.uint64(c) >= uw:  # one unsigned compare per axis (negative wraps)
            i = skip[i]
            continue
        x = r * w + c
        if keep is None:
            seen = ef[x]  # branchless marking: the seen/unseen test is unpredictable, the write is not
            ef[x] = 1
            out[n] = x
            n += 1 - np.int64(seen)
        elif ef[x] == 0 and keep[i] != 0:
            ef[x] = 1
            out[n] = x
            n += 1
        if bf[x] != 0:
            i = skip[i]
        else:
            i += 1
    return n


@dataclass(slots=True)
class SenseResult:
    """Newly seen cells of one sensor update: flat indices (row * W + col) on a grid of ``width`` columns."""

    new_cells: np.ndarray  # (N,) int32 flat indices
    width: int

    @property
    def count(self) -> int:
        return int(self.new_cells.shape[0])


class RaySensor:
    """A range sensor: ``sense`` marks the cells it sees in an explored mask, in place.

    ``drop`` is the probability that one ray-tree node's cell is not recorded on an update (noise,
    off by default; rays still continue and walls still block); draws come from the ``rng`` passed
    to ``sense``.
    """

    def __init__(self, range_px: float, fov_deg: float = 360.0, resolution_deg: float = 1.0,
                 drop: float = 0.0):
        if not 0 < range_px <= 4096:
            raise ValueError(f"sensor range_px must be in (0, 4096], got {range_px}")
        if not 0 < fov_deg <= 360:
            raise ValueError(f"sensor fov_deg must be in (0, 360], got {fov_deg}")
        if not 0 < resolution_deg <= min(fov_deg, 90.0):
            raise ValueError(f"sensor resolution_deg must be in (0, min(fov_deg, 90)], got {resolution_deg}")
        if not 0 <= drop < 1:
            raise ValueError(f"sensor drop must be in [0, 1), got {drop}")
        self.range_px = float(range_px)
        self.fov_deg = float(fov_deg)
        self.resolution_deg = float(resolution_deg)
        self.drop = float(drop)
        self.tree = ray_tree(self.range_px, self.resolution_deg)
        self._buf = np.empty(0, np.int32)

    def _window(self, heading: float) -> range:
        step = 2.0 * math.pi / self.tree.n_rays
        half = math.radians(self.fov_deg) / 2.0
        return range(math.ceil((heading - half) / step - 1e-9),
                     math.floor((heading + half) / step + 1e-9) + 1)

    def sense(self, blocking: np.ndarray, explored: np.ndarray, position: tuple[float, float] | np.ndarray,
              heading: float = 0.0, rng: np.random.Generator | None = None) -> SenseResult:
        """Sense from ``position`` facing ``heading``; mark seen cells True in ``explored`` (bool, in place).

        ``blocking`` is a C-contiguous uint8 (H,W) mask of ray-stopping cells (see `blocking_u8`).
        """
        if blocking.dtype != np.uint8 or blocking.ndim != 2 or not blocking.flags.c_contiguous:
            raise ValueError("sensor: blocking must be a C-contiguous 2-D uint8 array (use blocking_u8)")
        if explored.dtype != np.bool_ or explored.shape != blocking.shape or not explored.flags.c_contiguous:
            raise ValueError("sensor: explored must be a C-contiguous bool array shaped like blocking")
        return self.sense_unchecked(blocking, explored, position, heading, rng)

    def sense_unchecked(self, blocking: np.ndarray, explored: np.ndarray, position, heading: float = 0.0,
                        rng: np.random.Generator | None = None) -> SenseResult:
        """`sense` without the input checks (for callers that hold validated arrays, every step)."""
        if self._buf.shape[0] < explored.size + 1:  # +1: the branchless kernel writes one slot ahead
            self._buf = np.empty(explored.size + 1, np.int32)
        t = self.tree
        keep = None
        if self.drop > 0:
            if rng is None:
                raise ValueError("sensor: drop > 0 needs an rng")
            keep = (rng.random(t.num_nodes) >= self.drop).astype(np.uint8)
        lo = hi = None
        f0 = f1 = -1
        if self.fov_deg < 360:
            win = self._window(heading)
            lo, hi = t.lo, t.hi
            f0 = win.start % t.n_rays
            f1 = f0 + len(win) - 1
        r0 = int(math.floor(float(position[0]) + 0.5))
        c0 = int(math.floor(float(position[1]) + 0.5))
        if not (0 <= r0 < blocking.shape[0] and 0 <= c0 < blocking.shape[1]):
            raise ValueError(f"sensor: position {tuple(position)} outside the {blocking.shape} grid")
        n = _cast_tree(blocking, explored.view(np.uint8), r0, c0, t.dr, t.dc, t.skip, lo, hi, t.n_rays,
                       f0, f1, keep, self._buf)
        return SenseResult(self._buf[:n].copy(), int(blocking.shape[1]))


def blocking_u8(labels: np.ndarray) -> np.ndarray:
    """C-contiguous uint8 mask of the ray-blocking cells (semantics.BLOCKING_CLASSES) of a label map.

    Built by comparisons rather than a lookup table (fancy indexing of a 256x256 map costs ~0.5 ms).
    """
    labels = np.asarray(labels)
    out = np.zeros(labels.shape, np.bool_)
    for cls in sem.BLOCKING_CLASSES:
        out |= labels == cls
    return out.view(np.uint8)
