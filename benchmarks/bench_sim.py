"""Speed and size of the exploration simulator against naive references on the same maps.

Prints one table: sensor update (the 360 deg / 0.7 deg / 125 px bar config, bar <= 0.15 ms, and the
64 px sensor of protocol v1, 360 deg / 1 deg), the full exploration step (sensor + frontier + planning,
amortised), layouts/s end to end and bytes per stored frame, each with a naive reference implemented
here and the ratio.

    python benchmarks/bench_sim.py [--layouts 20] [--positions 200] [--naive-layouts 2]

Timings are medians of wall-clock time on one core; on a shared machine they are noisy.
"""

from __future__ import annotations

import argparse
import heapq
import io
import math

import numpy as np
from harness import Table, Timing, fmt, header, time_call, time_items

from semsight_bench import semantics as sem
from semsight_bench.dataset.format import pack_explored
from semsight_bench.floorplans.procedural import generate_floorplan
from semsight_bench.sim import Explorer, RaySensor, SimConfig, blocking_u8, run_exploration
from semsight_bench.sim import frontier as fr
from semsight_bench.sim.sensor import num_rays

# ----------------------------------------------------------------------------- naive references


def python_cast(blocking: np.ndarray, explored: np.ndarray, pos, range_px: float,
                resolution_deg: float) -> None:
    """Reference 1: per-ray pure-Python grid traversal (same rays, same stopping rule)."""
    h, w = blocking.shape
    r0, c0 = math.floor(pos[0] + 0.5), math.floor(pos[1] + 0.5)
    explored[r0, c0] = True
    n = num_rays(resolution_deg)
    for k in range(n):
        a = 2 * math.pi * k / n
        dy, dx = math.sin(a), math.cos(a)
        t = 0.0
        last = (r0, c0)
        while t <= range_px:  # march in small steps: simple, slow
            t += 0.25
            r, c = math.floor(r0 + dy * t + 0.5), math.floor(c0 + dx * t + 0.5)
            if (r, c) == last:
                continue
            last = (r, c)
            if not (0 <= r < h and 0 <= c < w):
                break
            explored[r, c] = True
            if blocking[r, c]:
                break


def numpy_dense_cast(blocking: np.ndarray, explored: np.ndarray, pos, range_px: float,
                     resolution_deg: float) -> None:
    """Reference 2: dense NumPy cast: sample every ray to full range, cut each at its first wall."""
    h, w = blocking.shape
    n = num_rays(resolution_deg)
    a = 2 * np.pi * np.arange(n) / n
    t = np.arange(0.0, range_px + 1e-9, 0.5)
    rr = np.floor(pos[0] + 0.5 + np.sin(a)[:, None] * t[None, :] + 0.5).astype(np.int64)
    cc = np.floor(pos[1] + 0.5 + np.cos(a)[:, None] * t[None, :] + 0.5).astype(np.int64)
    inside = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
    hit = np.zeros(rr.shape, bool)
    hit[inside] = blocking[rr[inside], cc[inside]] != 0
    hit |= ~inside
    first = np.where(hit.any(1), hit.argmax(1), t.size)
    keep = (np.arange(t.size)[None, :] <= first[:, None]) & inside
    explored[rr[keep], cc[keep]] = True


def python_dijkstra(mask: np.ndarray, src, targets: np.ndarray):
    """Reference planner: heapq Dijkstra in pure Python to the nearest target, with parents."""
    h, w = mask.shape
    dist = {src: 0.0}
    parent = {src: None}
    pq = [(0.0, src)]
    while pq:
        d, u = heapq.heappop(pq)
        if d > dist[u]:
            continue
        if targets[u] and u != src:
            path = [u]
            while parent[path[-1]] is not None:
                path.append(parent[path[-1]])
            return path[::-1]
        r, c = u
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                v = (r + dr, c + dc)
                if (dr, dc) == (0, 0) or not (0 <= v[0] < h and 0 <= v[1] < w) or not mask[v]:
                    continue
                if dr and dc and not (mask[r, c + dc] and mask[r + dr, c]):
                    continue
                nd = d + (math.sqrt(2) if dr and dc else 1.0)
                if nd < dist.get(v, math.inf):
                    dist[v] = nd
                    parent[v] = u
                    heapq.heappush(pq, (nd, v))
    return None


class NaiveExplorer(Explorer):
    """The same frontier policy with naive pieces: dense NumPy sensor, full-map NumPy frontier
    detection + cv2 clustering, pure-Python Dijkstra, masks recomputed from scratch."""

    def _sense(self) -> None:
        st = self.state
        before = st.explored.copy()
        c = self.config
        numpy_dense_cast(self._blocking, st.explored, st.position, c.range_px, c.resolution_deg)
        new = np.flatnonzero(st.explored & ~before).astype(np.int32)
        from semsight_bench.sim.explorer import _absorb

        _absorb(new, self._nontrav, self._known_trav.view(np.uint8), self._near_block.view(np.uint8),
                *self._disk)

    def _replan(self) -> bool:
        st = self.state
        c = self.config
        for mask in (self._known_trav & ~self._near_block, self._known_trav):
            goals = fr.valid_frontier_mask(st.explored, st.traversable, c.min_frontier_size) & mask
            path = python_dijkstra(mask, st.cell, goals)
            if path is None or len(path) < 2:
                continue
            self._follow(tuple(path[-1]), np.asarray(path, np.float64))
            return True
        self._poly = None
        return False


# ----------------------------------------------------------------------------- measurements
def bench_sensor(table: Table, name: str, plans, range_px: float, res: float, n_pos: int, n_naive: int,
                 rng: np.random.Generator) -> None:
    """Rows of one sensor config: ms per update (median over positions, the output's allocation taken off)."""
    sensor = RaySensor(range_px, 360.0, res)
    cases = []
    for plan in plans:
        cand = np.argwhere(plan.traversable)
        for p in cand[rng.integers(len(cand), size=max(1, n_pos // len(plans)))]:
            cases.append((blocking_u8(plan.labels), (float(p[0]), float(p[1]))))
    tag = f"{range_px:g} px sensor"
    forms = {  # row -> (fn(blocking, explored, pos), cases); the first is ours
        name: (lambda b, e, p: sensor.sense(b, e, p), cases),
        f"{tag}, NumPy dense cast": (lambda b, e, p: numpy_dense_cast(b, e, p, range_px, res), cases),
        f"{tag}, pure-Python per-ray loop":
            (lambda b, e, p: python_cast(b, e, p, range_px, res), cases[:n_naive]),
    }
    for row, (fn, items) in forms.items():
        t = time_items(lambda case, fn=fn: fn(case[0], np.zeros(case[0].shape, bool), case[1]), items,
                       warmup=1)
        ours = row == name
        cpu = fmt(1e3 * t.cpu_median) if ours else ""  # every form allocates the same explored mask
        table.add(row, 1e3 * t.median, "ms/update", cells=(cpu,),
                  baseline=list(forms)[1:] if ours else None)


def episodes(explorer: Explorer, plans, warmup: int) -> Timing:
    """Seconds per exploration step of one episode per plan (the median over episodes is the figure)."""
    def episode(item: tuple) -> object:
        explorer.reset(item[1], item[0])
        return explorer.run()

    return time_items(episode, list(enumerate(plans)), warmup=warmup, units=lambda ep: max(1, ep.steps_taken))


def bench_step(table: Table, plans, cfg: SimConfig, n_naive: int) -> float:
    """Rows of the full exploration step (ms per step, median over episodes); returns the mean steps."""
    naive = "step: dense cast + NumPy frontiers + Python Dijkstra"
    ours, ref = episodes(Explorer(cfg), plans, 1), episodes(NaiveExplorer(cfg), plans[:n_naive], 0)
    table.add("exploration step (sensor+frontier+planning)", 1e3 * ours.median, "ms/step", baseline=naive,
              cells=(fmt(1e3 * ours.cpu_median),))
    table.add(naive, 1e3 * ref.median, "ms/step", cells=("",))
    return float(np.mean(ours.units))


def bench_layouts(table: Table, n: int, cfg: SimConfig, n_naive: int) -> None:
    """Rows of layouts/s end to end: generate a plan and explore it, with the fast and the naive explorer."""
    generate_floorplan(10_000)
    nx = NaiveExplorer(cfg)

    def naive(s: int) -> None:
        nx.reset(generate_floorplan(10_000 + s), s)
        nx.run()

    fast = time_call(lambda: [run_exploration(generate_floorplan(10_000 + s), cfg, s) for s in range(n)],
                     repeats=1, warmup=0)
    slow = time_call(lambda: [naive(s) for s in range(n_naive)], repeats=1, warmup=0)
    naive_name = "the same with the naive explorer"
    table.add_timing("generate plan + run_exploration", fast, rate="layouts/s", units=n, baseline=naive_name,
                     cells=(fmt(n / fast.cpu_median),))
    table.add_timing(naive_name, slow, rate="layouts/s", units=max(1, n_naive), cells=("",))


def bench_bytes(table: Table, plans, cfg: SimConfig) -> float:
    """Rows of bytes per stored explored frame; returns the mean bytes of one stored layout."""
    ours, raw, layout = [], [], []
    for i, plan in enumerate(plans):
        ep = run_exploration(plan, cfg, i)
        for out, save, frames in ((ours, np.savez_compressed, pack_explored(ep.explored)),
                                  (raw, np.savez, ep.explored)):
            bio = io.BytesIO()
            save(bio, explored=frames)
            out.append(len(bio.getvalue()) / ep.num_frames)
        bio = io.BytesIO()
        np.savez_compressed(bio, labels=plan.labels, path=ep.path, frame_steps=ep.frame_steps,
                            explored=pack_explored(ep.explored))
        layout.append(len(bio.getvalue()))
    table.add("stored explored frame (packbits + savez_compressed)", float(np.mean(ours)), "bytes/frame",
              baseline="frame as bool savez", cells=("",))
    table.add("frame as bool savez", float(np.mean(raw)), "bytes/frame", cells=("",))
    return float(np.mean(layout))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layouts", type=int, default=20,
                    help="procedural layouts for the step and layouts/s rows")
    ap.add_argument("--positions", type=int, default=200, help="sensor positions per config")
    ap.add_argument("--naive-positions", type=int, default=5, help="positions for the pure-Python caster")
    ap.add_argument("--naive-layouts", type=int, default=2, help="layouts for the naive explorer")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    plans = [generate_floorplan(s) for s in range(args.layouts)]
    cfg = SimConfig()
    print(header(f"exploration simulator, {args.layouts} procedural layouts, numpy {np.__version__}"),
          flush=True)
    table = Table("measure", ("ours cpu",))
    for name, rp, res in (("sensor update, 360deg/0.7deg/125px (bar)", 125.0, 0.7),
                          ("sensor update, 360deg/1deg/64px (protocol v1)", 64.0, 1.0)):
        bench_sensor(table, name, plans, rp, res, args.positions, args.naive_positions, rng)
    mean_steps = bench_step(table, plans, cfg, args.naive_layouts)
    bench_layouts(table, args.layouts, cfg, args.naive_layouts)
    layout_bytes = bench_bytes(table, plans[:5], cfg)
    table.print()
    print(f"# mean {mean_steps:.0f} steps/episode (early stop when fully explored); value = median wall time "
          "on one core, ours cpu = median process CPU time (less sensitive to a loaded machine); the ratio "
          "is from wall time")
    print(f"# one stored layout (labels + path + frame_steps + {cfg.num_frames} packed frames, compressed): "
          f"{layout_bytes / 1024:.1f} KiB; {sem.NUM_CLASSES} classes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
