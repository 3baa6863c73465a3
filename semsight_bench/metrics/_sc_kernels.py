"""Compiled kernels behind SC: same-class 8-connected room labelling and room adjacency.

Both work on horizontal runs (maximal same-class row segments) instead of pixels, which makes
them linear in the number of runs (a few thousand on a 256x256 floorplan): run-based union-find
labelling, then a two-pointer sweep over pairs of rows at most ``radius`` apart. Compiled with
numba (``cache=True``). The semantics are documented in ``functional``.
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True)
def _find(parent: np.ndarray, i: int) -> int:
    root = i
    while parent[root] != root:
        root = parent[root]
    while parent[i] != root:  # path compression
        nxt = parent[i]
        parent[i] = root
        i = nxt
    return root


@nb.njit(cache=True)
def _runs(label_map: np.ndarray, num_room_classes: int):
    """Runs of room-class pixels: start col, end col (inclusive), class, and per-row offsets."""
    h, w = label_map.shape
    cap = h * w
    start = np.empty(cap, dtype=np.int64)
    end = np.empty(cap, dtype=np.int64)
    cls = np.empty(cap, dtype=np.int64)
    row_ptr = np.zeros(h + 1, dtype=np.int64)
    n = 0
    for r in range(h):
        c = 0
        while c < w:
            v = label_map[r, c]
            if v >= num_room_classes:
                c += 1
                continue
            s = c
            while c + 1 < w and label_map[r, c + 1] == v:
                c += 1
            start[n] = s
            end[n] = c
            cls[n] = v
            n += 1
            c += 1
        row_ptr[r + 1] = n
    return start[:n], end[:n], cls[:n], row_ptr


@nb.njit(cache=True)
def _room_of_runs(start, end, cls, row_ptr, min_area: int):
    """Room id (1..R, 0 = dropped) of every run and the class of every room."""
    n = start.shape[0]
    h = row_ptr.shape[0] - 1
    parent = np.arange(n, dtype=np.int64)
    for r in range(1, h):
        j = row_ptr[r - 1]
        j_end = row_ptr[r]
        for i in range(row_ptr[r], row_ptr[r + 1]):
            # runs of the row above touching run i (8-connectivity): start <= end_i+1, end >= start_i-1
            while j < j_end and end[j] < start[i] - 1:
                j += 1
            k = j
            while k < j_end and start[k] <= end[i] + 1:
                if cls[k] == cls[i]:
                    a = _find(parent, i)
                    b = _find(parent, k)
                    if a != b:
                        if a < b:
                            parent[b] = a
                        else:
                            parent[a] = b
                k += 1
    area = np.zeros(n, dtype=np.int64)
    for i in range(n):
        area[_find(parent, i)] += end[i] - start[i] + 1
    room_of_root = np.zeros(n, dtype=np.int64)
    room = np.zeros(n, dtype=np.int64)
    room_cls = np.empty(n, dtype=np.int64)
    count = 0
    for i in range(n):
        root = _find(parent, i)
        if area[root] < min_area:
            continue
        if room_of_root[root] == 0:
            count += 1
            room_of_root[root] = count
            room_cls[count - 1] = cls[i]
        room[i] = room_of_root[root]
    return room, room_cls[:count].copy()


@nb.njit(cache=True)
def room_adjacency(label_map: np.ndarray, num_room_classes: int, min_area: int, radius: int):
    """(classes (R,), adj (R,R) bool upper-triangular): rooms are the 8-connected same-class components of
    classes 0..num_room_classes-1 with >= min_area pixels, numbered 1..R in raster order of first pixel;
    adj[a, b] (a < b) when some pixel of room a and some pixel of room b are within Chebyshev ``radius``."""
    start, end, cls, row_ptr = _runs(label_map, num_room_classes)
    room, room_cls = _room_of_runs(start, end, cls, row_ptr, min_area)
    n_rooms = room_cls.shape[0]
    adj = np.zeros((n_rooms, n_rooms), dtype=np.bool_)
    h = row_ptr.shape[0] - 1
    for r in range(h):
        for dr in range(0, radius + 1):
            r2 = r + dr
            if r2 >= h:
                break
            j = row_ptr[r2]
            j_end = row_ptr[r2 + 1]
            for i in range(row_ptr[r], row_ptr[r + 1]):
                a = room[i]
                if a == 0:
                    continue
                # runs of row r2 with horizontal gap <= radius: end >= start_i - radius,
                # start <= end_i + radius
                while j < j_end and end[j] < start[i] - radius:
                    j += 1
                k = j
                while k < j_end and start[k] <= end[i] + radius:
                    b = room[k]
                    if b != 0 and b != a:
                        if a < b:
                            adj[a - 1, b - 1] = True
                        else:
                            adj[b - 1, a - 1] = True
                    k += 1
    return room_cls, adj
