"""Procedural floorplan generation speed (plans/s on one core), with naive baselines measured in the same run.

Rows:
  generate_floorplan vN  the full generator (layout, painting, validation), 256x256, the default first, then the others;
                              "per s" is the best wall-clock throughput of --repeats runs
                              (and, next row, per CPU-second of this process), median ms over all plans
  reachability: cv2.floodFill the generator's reachability check
  reachability: Python BFS    the same check as a pure-Python 4-neighbour BFS (naive baseline)
  painting: NumPy slicing     (v1) rooms, exterior wall (cv2.erode), interior walls, doors
  painting: per-pixel Python  the same rasterisation with per-pixel loops (naive baseline)

Usage: python benchmarks/bench_floorplans.py [--count 1000] [--seed 0] [--repeats 3] [--baseline-count 10] [--no-pin]
The process is pinned to one CPU (os.sched_setaffinity) and OpenCV to one thread, so the figures
are per core. Timings on a shared machine are noisy: rerun on a quiet one before quoting.
"""

from __future__ import annotations

import argparse
import copy
import os
import statistics
import time
from collections import deque

import cv2
import numpy as np

from semsight_bench import semantics as sem
from semsight_bench.floorplans import procedural as P


def bfs_reachable_count(labels: np.ndarray, start: tuple[int, int]) -> int:
    """Naive baseline: pure-Python BFS over traversable cells from ``start`` (4-neighbour)."""
    H, W = labels.shape
    trav = sem.traversable_mask(labels).tolist()
    seen = [[False] * W for _ in range(H)]
    q = deque([start])
    seen[start[0]][start[1]] = True
    n = 0
    while q:
        r, c = q.popleft()
        n += 1
        for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
            if 0 <= rr < H and 0 <= cc < W and trav[rr][cc] and not seen[rr][cc]:
                seen[rr][cc] = True
                q.append((rr, cc))
    return n


def flood_reachable_count(labels: np.ndarray, start: tuple[int, int]) -> int:
    trav = sem.traversable_mask(labels).view(np.uint8).copy()
    return int(cv2.floodFill(trav, None, (start[1], start[0]), 2, flags=4)[0])


def paint_naive(rooms, front, cfg: P.ProceduralConfig, shape, offset, door_positions):
    """Naive baseline: the painting step with per-pixel Python loops (same output as P._paint)."""
    H, W = shape
    dr, dc = offset
    lab = [[sem.OUTSIDE] * W for _ in range(H)]
    inst = [[0] * W for _ in range(H)]
    for r in rooms:
        r0, c0, r1, c1 = r.rect
        for y in range(r0 + dr, r1 + dr):
            for x in range(c0 + dc, c1 + dc):
                lab[y][x] = r.cls
                inst[y][x] = r.inst
    t_ext, t = cfg.exterior_wall, cfg.interior_wall
    wall = [[False] * W for _ in range(H)]
    for y in range(H):
        for x in range(W):
            if inst[y][x] == 0:
                continue
            # exterior wall: any outside cell within Chebyshev distance t_ext
            ext = False
            for yy in range(y - t_ext, y + t_ext + 1):
                for xx in range(x - t_ext, x + t_ext + 1):
                    if 0 <= yy < H and 0 <= xx < W and inst[yy][xx] == 0:
                        ext = True
                        break
                if ext:
                    break
            wall[y][x] = ext
    for y in range(H):
        for x in range(W):
            for a in range(1 - t // 2, 1 + t - t // 2):  # same offsets as P._paint
                i, j = y - a, x - a  # boundary between rows i, i+1 marks row i + a
                if 0 <= i < H - 1 and inst[i][x] and inst[i + 1][x] and inst[i][x] != inst[i + 1][x]:
                    wall[y][x] = True
                if 0 <= j < W - 1 and inst[y][j] and inst[y][j + 1] and inst[y][j] != inst[y][j + 1]:
                    wall[y][x] = True
    for y in range(H):
        for x in range(W):
            if wall[y][x]:
                lab[y][x], inst[y][x] = sem.WALL, 0
    for (y0, x0, y1, x1), cls in door_positions:
        for y in range(y0, y1):
            for x in range(x0, x1):
                lab[y][x] = cls
    return np.array(lab, np.uint8), np.array(inst, np.int32)


def _door_rects(labels: np.ndarray) -> list[tuple[tuple[int, int, int, int], int]]:
    out = []
    for cls in (sem.DOORWAY, sem.ENTRANCE_DOOR):
        n, _, st, _ = cv2.connectedComponentsWithStats((labels == cls).astype(np.uint8), connectivity=8)
        out += [((int(y), int(x), int(y + h), int(x + w)), cls) for x, y, w, h, _ in st[1:]]
    return out


def _candidate(seed: int, cfg: P.ProceduralConfig):
    """A painted candidate layout (canonical frame) with its inputs, for the painting benchmarks."""
    rng = P._Draws(np.random.default_rng(seed))
    while True:
        drawn = P._layout(rng, cfg, (cfg.height, cfg.width), (3, 2, 1, 1))
        if drawn is None:
            continue
        rooms, front = drawn
        r0, c0, r1, c1 = P.rooms_bbox(rooms)
        if r1 - r0 + 2 * cfg.margin <= cfg.height and c1 - c0 + 2 * cfg.margin <= cfg.width:
            offset = ((cfg.height - r1 - r0) // 2, (cfg.width - c1 - c0) // 2)
            return rooms, front, offset, rng


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--count", type=int, default=1000, help="plans for the generator row (default 1000)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--baseline-count", type=int, default=10, help="plans for the naive rows (default 10)")
    ap.add_argument("--repeats", type=int, default=3, help="repeats of the generator row; best throughput is shown")
    ap.add_argument("--no-pin", action="store_true", help="do not pin the process to one CPU")
    args = ap.parse_args()
    if not args.no_pin and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    cv2.setNumThreads(1)
    cfg = P.ProceduralConfig(generator="v1")  # the naive rows replay v1's painting step
    rows = []
    bar_rate = 0.0
    default = P.DEFAULT_CONFIG.generator
    for gen in [default] + [g for g in reversed(P.GENERATORS) if g != default]:  # the default first
        gcfg = P.ProceduralConfig(generator=gen)
        P.generate_floorplan(args.seed, gcfg)  # warm-up
        times: list[float] = []
        best_rate = best_cpu_rate = 0.0
        for _ in range(args.repeats):  # best of N repeats: other processes on a shared machine only slow runs down
            t_all, c_all = time.perf_counter(), time.process_time()
            for s in range(args.seed, args.seed + args.count):
                t0 = time.perf_counter()
                P.generate_floorplan(s, gcfg)  # not kept: holding 1000 plans would measure page faults
                times.append(time.perf_counter() - t0)
            best_rate = max(best_rate, args.count / (time.perf_counter() - t_all))
            best_cpu_rate = max(best_cpu_rate, args.count / (time.process_time() - c_all))
        rows.append((f"generate_floorplan {gen} (256x256)", args.count, statistics.median(times) * 1e3, best_rate, None))
        rows.append(("  same, per CPU-second", args.count, 1e3 / best_cpu_rate, best_cpu_rate, None))
        if gen == default:
            bar_rate, bar_wall = best_cpu_rate, best_rate

    sample = [P.generate_floorplan(s, cfg) for s in range(args.seed, args.seed + args.baseline_count)]
    starts = [tuple(int(v) for v in np.argwhere(p.labels == sem.ENTRANCE_DOOR)[0]) for p in sample]

    def timed(fn, items) -> list[float]:
        out = []
        for it in items:
            t0 = time.perf_counter()
            fn(*it)
            out.append(time.perf_counter() - t0)
        return out

    flood = timed(flood_reachable_count, [(p.labels, s) for p, s in zip(sample, starts, strict=True)] * 10)
    bfs = timed(bfs_reachable_count, list(zip([p.labels for p in sample], starts, strict=True)))
    for p, s in zip(sample, starts, strict=True):
        assert flood_reachable_count(p.labels, s) == bfs_reachable_count(p.labels, s)
    m_flood, m_bfs = statistics.median(flood), statistics.median(bfs)
    rows.append(("reachability: cv2.floodFill", len(flood), m_flood * 1e3, 1 / m_flood, None))
    rows.append(("reachability: Python BFS", len(bfs), m_bfs * 1e3, 1 / m_bfs, m_bfs / m_flood))

    cands = [_candidate(args.seed + i, cfg) for i in range(args.baseline_count)]
    fast, slow = [], []
    for rooms, front, offset, rng in cands:
        state = copy.deepcopy(rng)
        t0 = time.perf_counter()
        lab, inst = P._paint(rooms, front, rng, cfg, (cfg.height, cfg.width), offset)
        fast.append(time.perf_counter() - t0)
        rng = state
        doors = _door_rects(lab)
        t0 = time.perf_counter()
        lab2, inst2 = paint_naive(rooms, front, cfg, (cfg.height, cfg.width), offset, doors)
        slow.append(time.perf_counter() - t0)
        assert np.array_equal(lab, lab2) and np.array_equal(inst, inst2), "naive painting differs"
    m_fast, m_slow = statistics.median(fast), statistics.median(slow)
    rows.append(("painting: NumPy slicing + cv2", len(fast), m_fast * 1e3, 1 / m_fast, None))
    rows.append(("painting: per-pixel Python", len(slow), m_slow * 1e3, 1 / m_slow, m_slow / m_fast))

    cpu = "pinned to 1 CPU" if not args.no_pin else "unpinned"
    print(f"procedural floorplans, 256x256, single process ({cpu}, cv2 threads=1), {os.cpu_count()} CPUs visible")
    print(f"{'step':<32}{'n':>6}{'median ms':>12}{'per s':>12}{'naive/fast':>12}")
    for name, n, ms, rate, ratio in rows:
        print(f"{name:<32}{n:>6}{ms:>12.3f}{rate:>12.1f}{(f'{ratio:.0f}x' if ratio else ''):>12}")
    verdict = "PASS" if bar_rate >= 200 else "FAIL"
    print(f"bar: >= 200 plans/s on one core (default {default}) -> {verdict} ({bar_rate:.0f} plans per CPU-second; wall clock "
          f"{bar_wall:.0f} plans/s, lower when other processes share the core)")


if __name__ == "__main__":
    main()
