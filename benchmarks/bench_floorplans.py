"""Procedural floorplan generation speed (plans/s on one core), with naive baselines measured in the same run.

Rows (plans/s, with the median ms per plan; the ratio column is the speed-up over the naive row):
  generate_floorplan PRESET   the full generator (layout, painting, validation), 256x256, the default
                              preset first, then the others: the best of --repeats rounds of --count
                              plans (other processes only slow a round down), wall clock and, next
                              row, per CPU-second of this process
  reachability: cv2.floodFill the generator's reachability check
  reachability: Python BFS    the same check as a pure-Python 4-neighbour BFS (naive baseline)
  painting: NumPy slicing     rooms, exterior wall (cv2.erode), interior walls, doors (default preset)
  painting: per-pixel Python  the same rasterisation with per-pixel loops (naive baseline)

Usage: python benchmarks/bench_floorplans.py [--count 1000] [--seed 0] [--repeats 3] [--baseline-count 10]
                                             [--no-pin]
The process is pinned to one CPU (os.sched_setaffinity) and OpenCV to one thread, so the figures
are per core. Timings on a shared machine are noisy: rerun on a quiet one before quoting.
"""

from __future__ import annotations

import argparse
import copy
import itertools
import os
from collections import deque

import cv2
import numpy as np
from harness import Table, Timing, header, time_call, time_items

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


def paint_naive(plan: P._Plan, cfg: P.ProceduralConfig, board: tuple[int, int], offset: tuple[int, int],
                doors: list[tuple[int, int, int]]) -> tuple[np.ndarray, np.ndarray]:
    """Naive baseline: the painting step with per-pixel Python loops (the output of ``P._paint``).

    Rooms, the exterior wall and the interior walls are rasterised pixel by pixel; the door pixels
    ``(row, col, class)`` are replayed from the fast result, their positions being random draws.
    """
    H, W = board
    dr, dc = offset
    inst = [[0] * W for _ in range(H)]
    for (r0, c0, r1, c1), i in plan.paint:
        for y in range(r0 + dr, r1 + dr):
            for x in range(c0 + dc, c1 + dc):
                inst[y][x] = i
    lab = [[plan.cls[i] if i else sem.OUTSIDE for i in row] for row in inst]
    e, t = cfg.exterior_wall, cfg.interior_wall
    wall = [[False] * W for _ in range(H)]
    for y in range(H):
        for x in range(W):
            if inst[y][x] == 0:
                continue
            # exterior wall: outside (or off the board) within Chebyshev distance e
            wall[y][x] = any(not (0 <= yy < H and 0 <= xx < W) or inst[yy][xx] == 0
                             for yy in range(y - e, y + e + 1) for xx in range(x - e, x + e + 1))
    for y in range(H):
        for x in range(W):
            for a in range(1 - t // 2, 1 + t - t // 2):  # the offsets of P._walls
                i, j = y - a, x - a  # the boundary between rows i, i+1 marks row i + a
                if 0 <= i < H - 1 and inst[i][x] and inst[i + 1][x] and inst[i][x] != inst[i + 1][x]:
                    wall[y][x] = True
                if 0 <= j < W - 1 and inst[y][j] and inst[y][j + 1] and inst[y][j] != inst[y][j + 1]:
                    wall[y][x] = True
    for y in range(H):
        for x in range(W):
            if wall[y][x]:
                lab[y][x], inst[y][x] = sem.WALL, 0
    for y, x, cls in doors:
        lab[y][x] = cls
    return np.array(lab, np.uint8), np.array(inst, np.int32)


def door_pixels(labels: np.ndarray) -> list[tuple[int, int, int]]:
    """(row, col, class) of every doorway and entrance-door pixel."""
    return [(int(y), int(x), int(labels[y, x]))
            for y, x in np.argwhere((labels == sem.DOORWAY) | (labels == sem.ENTRANCE_DOOR))]


def candidate(seed: int, cfg: P.ProceduralConfig) -> tuple[P._Plan, tuple[int, int], P._Draws, tuple]:
    """A candidate layout that paints (canonical frame): the plan, its offset on the board, the random
    draws as they were before painting, and the painted (labels, instances, front door)."""
    rng = P._Draws(np.random.default_rng(seed))
    ref, m, board = P.REFERENCE_SIDE, cfg.margin, (cfg.height, cfg.width)
    for _ in range(1000):
        plan = P._layout(rng, cfg, (2, 2, 1, 1), 1.0, P.PRESETS[cfg.preset])
        if plan is None:
            continue
        r0, c0, r1, c1 = P._bbox(plan)
        if r1 - r0 + 2 * m > ref or c1 - c0 + 2 * m > ref:
            continue
        offset = ((board[0] - r1 - r0) // 2, (board[1] - c1 - c0) // 2)
        state = copy.deepcopy(rng)
        painted = P._paint(plan, rng, cfg, board, offset)
        if painted is not None:
            return plan, offset, state, painted
    raise SystemExit(f"no candidate layout for seed {seed} in 1000 draws")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--count", type=int, default=1000, help="plans for the generator row (default 1000)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--baseline-count", type=int, default=10, help="plans for the naive rows (default 10)")
    ap.add_argument("--repeats", type=int, default=3, help="rounds of the generator rows; the best is shown")
    ap.add_argument("--no-pin", action="store_true", help="do not pin the process to one CPU")
    args = ap.parse_args(argv)
    if not args.no_pin and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    cv2.setNumThreads(1)
    pinned = "unpinned" if args.no_pin else "pinned to 1 CPU"
    print(header(f"procedural floorplans, 256x256, single process ({pinned}, cv2 threads=1)"), flush=True)
    table = Table("step", ("n", "median ms"))
    default = P.DEFAULT_PRESET
    for preset in [default] + [p for p in P.PRESETS if p != default]:  # the default first
        pcfg = P.ProceduralConfig(preset=preset)
        seeds = itertools.cycle(range(args.seed, args.seed + args.count))
        # plans are not kept: holding 1000 of them would measure page faults; best of the rounds, as other
        # processes on a shared machine only slow a round down
        timing = time_call(lambda pcfg=pcfg, seeds=seeds: P.generate_floorplan(next(seeds), pcfg),
                           repeats=args.repeats, number=args.count)
        cells = (args.count, f"{timing.median * 1e3:.3f}")
        table.add_timing(f"generate_floorplan {preset} (256x256)", timing, rate="plans/s", best=True,
                         cells=cells)
        cpu = table.add_timing(f"  {preset} per CPU-second", Timing(timing.cpu), rate="plans/s", best=True,
                               cells=(args.count, f"{timing.cpu_median * 1e3:.3f}"))
        if preset == default:
            bar_rate, bar_wall = cpu.value, 1 / timing.best

    cfg = P.DEFAULT_CONFIG  # the naive rows replay the default preset's steps
    sample = [P.generate_floorplan(s, cfg) for s in range(args.seed, args.seed + args.baseline_count)]
    cases = [(p.labels, tuple(int(v) for v in np.argwhere(p.labels == sem.ENTRANCE_DOOR)[0])) for p in sample]
    for labels, start in cases:
        assert flood_reachable_count(labels, start) == bfs_reachable_count(labels, start), "BFS differs"
    board = (cfg.height, cfg.width)
    cands = [candidate(args.seed + i, cfg) for i in range(args.baseline_count)]
    naive_cases = [(plan, cfg, board, offset, door_pixels(painted[0])) for plan, offset, _, painted in cands]
    for case, (*_, (lab, inst, _)) in zip(naive_cases, cands, strict=True):
        lab2, inst2 = paint_naive(*case)
        assert np.array_equal(lab, lab2) and np.array_equal(inst, inst2), "naive painting differs"
    fast_cases = [(plan, copy.deepcopy(state), cfg, board, offset) for plan, offset, state, _ in cands]
    for name, fn, items, base in (
        ("reachability: cv2.floodFill", flood_reachable_count, cases * 10, "reachability: Python BFS"),
        ("reachability: Python BFS", bfs_reachable_count, cases, None),
        ("painting: NumPy slicing + cv2", P._paint, fast_cases, "painting: per-pixel Python"),
        ("painting: per-pixel Python", paint_naive, naive_cases, None),
    ):
        timing = time_items(lambda item, fn=fn: fn(*item), items)
        table.add_timing(name, timing, rate="plans/s", baseline=base,
                         cells=(len(items), f"{timing.median * 1e3:.3f}"))
    table.print()
    print(f"bar: >= 200 plans/s on one core (default preset {default}) -> "
          f"{'PASS' if bar_rate >= 200 else 'FAIL'} ({bar_rate:.0f} plans per CPU-second; wall clock "
          f"{bar_wall:.0f} plans/s, lower when other processes share the core)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
