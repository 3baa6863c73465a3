"""Frontier-driven exploration (Yamauchi) of a `Floorplan`, step by step, and `run_exploration`.

Each step: (re)plan if needed, move ``step_px`` of arc length along the planned path, sense.
Planning runs over known traversable cells kept ``robot_radius`` px clear of known obstacles
(falling back to all known traversable cells when no frontier is reachable with clearance). Goal
choice is `Explorer.choose_goal` (override it, or pass ``goal_chooser``); the default is the
frontier cell of a cluster of >= ``min_frontier_size`` cells nearest by geodesic distance.
Replanning happens on arrival, when a frontier goal stops being a frontier, and every
``replan_every`` steps. The episode ends at ``max_steps`` or when no reachable frontier is left.

Hooks for other drivers of the same movement model (navigation): a goal chooser may return a
`Route` (goal plus its own path from the robot cell) instead of a cell; `needs_replan` says
whether the next `step` will consult the chooser; `request_replan` forces that; `last_sense`
holds the cells newly seen by the latest sensing. Data generation uses none of them.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import cv2
import numpy as np
from numba import njit

from semsight_bench.floorplans.types import Floorplan
from semsight_bench.sim import frontier as fr
from semsight_bench.sim import planning as pl
from semsight_bench.sim.config import SimConfig
from semsight_bench.sim.episode import Episode
from semsight_bench.sim.sensor import RaySensor, blocking_u8
from semsight_bench.sim.state import ExplorationState


@dataclass
class PlanningContext:
    """What a goal chooser sees at a replan: the state, the planning mask and the frontier cluster size."""

    state: ExplorationState
    plan_mask: np.ndarray  # (H,W) bool cells the path may use
    min_frontier_size: int
    _dist: np.ndarray | None = field(default=None, repr=False)
    _full: bool = field(default=False, repr=False)

    def distance(self) -> np.ndarray:
        """Full geodesic distance (H,W) from the robot over ``plan_mask`` (inf where unreachable), cached."""
        if not self._full:
            self._dist, _ = pl.geodesic_distance(self.plan_mask, [self.state.cell])
            self._full = True
        return self._dist  # type: ignore[return-value]

    def nearest(self, targets: np.ndarray) -> tuple[int, int] | None:
        """Nearest cell of ``targets`` by geodesic distance (early-terminated search), or None."""
        if self._full:
            d = np.where(targets, self._dist, np.inf)
            i = int(np.argmin(d))
            return None if not np.isfinite(d.flat[i]) else divmod(i, d.shape[1])  # type: ignore[return-value]
        dist, hit = pl.geodesic_distance(self.plan_mask, [self.state.cell], targets=targets)
        self._dist = dist
        return hit

    def nearest_frontier(self) -> tuple[int, int] | None:
        """Nearest valid frontier cell (cluster >= min size) in ``plan_mask`` other than the robot cell, by
        geodesic distance, found without building the frontier mask."""
        st = self.state
        dist, hit = pl.nearest_frontier(self.plan_mask, [st.cell], st.explored, st.traversable,
                                        self.min_frontier_size)
        self._dist = dist
        return hit

    def path_to(self, goal: tuple[int, int]) -> np.ndarray | None:
        """Shortest path (K,2) cells from the robot cell to ``goal`` over ``plan_mask``, or None."""
        if self._dist is not None and np.isfinite(self._dist[goal]):
            return pl.extract_path(self.plan_mask, self._dist, goal)
        return pl.shortest_path(self.plan_mask, self.state.cell, goal)


@dataclass(frozen=True)
class Route:
    """A goal with the path to follow: (K,2) cells from the robot cell to ``goal`` (K >= 2)."""

    goal: tuple[int, int]
    cells: np.ndarray


GoalChooser = Callable[[PlanningContext], "tuple[int, int] | Route | None"]


class Explorer:
    """Runs one exploration episode at a time: ``reset(plan, seed)``, then ``step()`` until it is False."""

    def __init__(self, config: SimConfig | None = None, goal_chooser: GoalChooser | None = None):
        self.config = (config or SimConfig()).validate()
        self.goal_chooser = goal_chooser
        c = self.config
        self.sensor = RaySensor(c.range_px, c.fov_deg, c.resolution_deg, c.sensor_drop)
        self._frame_index = {s: k for k, s in enumerate(c.frame_steps)}
        self.state: ExplorationState | None = None

    def reset(self, plan: Floorplan, seed: int = 0, start: tuple[int, int] | None = None,
              heading: float | None = None) -> ExplorationState:
        """Start an episode on ``plan`` from ``start`` or a seeded random traversable cell with clearance."""
        c = self.config
        self.plan = plan
        self.seed = int(seed)
        self._rng = np.random.default_rng(self.seed)
        traversable = plan.traversable
        if not traversable.any():
            raise ValueError(f"floorplan {plan.id}: no traversable cell to start from")
        if start is None:
            start = draw_start(plan, c.robot_radius, self._rng)
        elif not traversable[int(start[0]), int(start[1])]:
            raise ValueError(f"floorplan {plan.id}: start {tuple(start)} is not traversable")
        if heading is None:
            heading = float(self._rng.uniform(-math.pi, math.pi))
        self._blocking = blocking_u8(plan.labels)
        self._known_trav = np.zeros(plan.shape, bool)  # seen traversable cells
        self._near_block = np.zeros(plan.shape, bool)  # within robot_radius of a seen non-traversable cell
        self._nontrav = np.ascontiguousarray(~traversable).view(np.uint8)
        disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * c.robot_radius + 1,) * 2)
        dr, dc = np.nonzero(disk)
        self._disk = (np.ascontiguousarray(dr - c.robot_radius), np.ascontiguousarray(dc - c.robot_radius))
        self.state = ExplorationState(
            labels=plan.labels, traversable=traversable, explored=np.zeros(plan.shape, bool),
            position=np.array([float(start[0]), float(start[1])]), heading=heading,
        )
        self._poly: np.ndarray | None = None
        self._cum: np.ndarray | None = None
        self._arc = 0.0
        self._goal_is_frontier = False
        self._since_plan = 0
        self._force_replan = False
        self.last_sense = None
        self._path = np.zeros((c.max_steps + 1, 2), np.float32)
        self._frames = np.zeros((c.num_frames, *plan.shape), bool)
        self._frames_done = 0
        self._sense()
        self._record()
        return self.state

    def step(self) -> bool:
        """Advance one step (plan, move, sense). Returns False, without moving, once the episode is over."""
        st = self._require_state()
        if st.done:
            return False
        if (self._force_replan or self._needs_replan()) and not self._replan():
            st.done = True
            return False
        self._advance()
        self._sense()
        st.step += 1
        self._since_plan += 1
        self._record()
        if st.step >= self.config.max_steps:
            st.done = True
        return True

    def needs_replan(self) -> bool:
        """Whether the next `step` will choose a new goal (lets a driver prepare what its chooser reads)."""
        st = self._require_state()
        return not st.done and (self._force_replan or self._needs_replan())

    def request_replan(self) -> None:
        """Make the next `step` choose a new goal (e.g. a driver's situation changed)."""
        self._force_replan = True

    def run(self) -> Episode:
        """Step until the episode ends and return it."""
        while self.step():
            pass
        return self.episode()

    def episode(self) -> Episode:
        """The recorded episode so far (complete once ``state.done``)."""
        st = self._require_state()
        c = self.config
        path = self._path.copy()
        path[st.step + 1:] = path[st.step]
        frames = self._frames.copy()
        frames[self._frames_done:] = st.explored
        return Episode(path=path, frame_steps=np.asarray(c.frame_steps, np.int16), explored=frames,
                       steps_taken=st.step, layout_id=self.plan.id, seed=self.seed)

    def planning_context(self, clearance: bool = True) -> PlanningContext:
        """Planning mask (known traversable, optionally kept clear of known obstacles) and frontier goals."""
        st = self._require_state()
        mask = self._known_trav & ~self._near_block if clearance else self._known_trav.copy()
        return PlanningContext(st, mask, self.config.min_frontier_size)

    def choose_goal(self, ctx: PlanningContext) -> tuple[int, int] | None:
        """Goal cell for the next plan, or None when there is none. Default: nearest frontier cell."""
        if self.goal_chooser is not None:
            return self.goal_chooser(ctx)
        return ctx.nearest_frontier()

    def _require_state(self) -> ExplorationState:
        if self.state is None:
            raise RuntimeError("Explorer.reset(plan, seed) must be called first")
        return self.state

    def _needs_replan(self) -> bool:
        st = self.state
        if self._poly is None or self._arc >= self._cum[-1] - 1e-9:  # type: ignore[index]
            return True
        if self._since_plan >= self.config.replan_every:
            return True
        return self._goal_is_frontier and not fr.is_frontier(st.explored, st.traversable, st.goal)

    def _replan(self) -> bool:
        st = self.state
        for clearance in ((True, False) if self.config.robot_radius > 0 else (False,)):
            ctx = self.planning_context(clearance)
            goal = self.choose_goal(ctx)
            if goal is None:
                continue
            route = goal if isinstance(goal, Route) else None
            goal = route.goal if route is not None else goal
            goal = (int(goal[0]), int(goal[1]))
            if goal == st.cell:
                continue
            cells = route.cells if route is not None else ctx.path_to(goal)
            if cells is None or len(cells) < 2:
                continue
            self._follow(goal, cells)
            return True
        st.goal = None
        self._poly = None
        return False

    def _follow(self, goal: tuple[int, int], cells: np.ndarray) -> None:
        """Adopt a new plan: the polyline from the current position through the path cells to ``goal``."""
        st = self.state
        self._force_replan = False
        st.goal = goal
        self._goal_is_frontier = bool(fr.is_frontier(st.explored, st.traversable, goal))
        poly = np.concatenate([st.position[None], np.asarray(cells, np.float64)], axis=0)
        self._poly = poly
        self._cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(poly, axis=0).T))])
        self._poly_list = poly.tolist()
        self._cum_list = self._cum.tolist()
        self._arc = 0.0
        self._since_plan = 0

    def _advance(self) -> None:
        """Move ``step_px`` of arc length along the polyline (plain floats: this runs every step)."""
        st = self.state
        cum = self._cum_list
        poly = self._poly_list
        a = min(self._arc + self.config.step_px, cum[-1])
        self._arc = a
        i = min(max(bisect.bisect_right(cum, a) - 1, 0), len(cum) - 2)
        seg = cum[i + 1] - cum[i]
        t = 0.0 if seg <= 0 else (a - cum[i]) / seg
        (r0, c0), (r1, c1) = poly[i], poly[i + 1]
        new = self._float32_step(st.position, (r0 + t * (r1 - r0), c0 + t * (c1 - c0)))
        dr, dc = new[0] - st.position[0], new[1] - st.position[1]
        if dr != 0.0 or dc != 0.0:
            st.heading = math.atan2(dr, dc)
        st.position = new

    def _float32_step(self, old: np.ndarray, new: tuple[float, float]) -> np.ndarray:
        """Round ``new`` to float32 (the stored precision) keeping |new - old| <= step_px exactly."""
        step = self.config.step_px
        f32 = np.float32
        r, c = float(f32(new[0])), float(f32(new[1]))
        shrink = 1.0
        while math.hypot(r - old[0], c - old[1]) > step:
            shrink *= 1.0 - 1e-6
            r = float(f32(old[0] + (new[0] - old[0]) * shrink))
            c = float(f32(old[1] + (new[1] - old[1]) * shrink))
        return np.array([r, c])

    def _sense(self) -> None:
        st = self.state
        res = self.sensor.sense_unchecked(self._blocking, st.explored, st.position, st.heading,
                                self._rng if self.config.sensor_drop > 0 else None)
        self.last_sense = res
        if res.count:
            _absorb(res.new_cells, self._nontrav, self._known_trav.view(np.uint8),
                    self._near_block.view(np.uint8), *self._disk)

    def _record(self) -> None:
        st = self.state
        self._path[st.step] = st.position
        st.trajectory.append((float(st.position[0]), float(st.position[1])))
        k = self._frame_index.get(st.step)
        if k is not None:
            self._frames[k] = st.explored
            self._frames_done = k + 1


@njit(cache=True, nogil=True)
def _absorb(new_cells, nontrav, known_trav, near_block, dr, dc):  # pragma: no cover - compiled
    """Add newly seen cells to the known-traversable mask and grow the obstacle clearance zone."""
    h, w = nontrav.shape
    for i in range(new_cells.shape[0]):
        u = new_cells[i]
        r = u // w
        c = u - r * w
        if nontrav[r, c] == 0:
            known_trav[r, c] = 1
        else:
            for k in range(dr.shape[0]):
                rr = r + dr[k]
                cc = c + dc[k]
                if 0 <= rr < h and 0 <= cc < w:
                    near_block[rr, cc] = 1


def draw_start(plan: Floorplan, robot_radius: int, rng: np.random.Generator) -> tuple[int, int]:
    """A uniform traversable cell with the robot's clearance (any traversable cell when none has it)."""
    traversable = plan.traversable
    cand = np.flatnonzero(pl.eroded_traversable(traversable, robot_radius))
    if cand.size == 0:
        cand = np.flatnonzero(traversable)
    r, c = divmod(int(cand[rng.integers(cand.size)]), plan.shape[1])
    return r, c


def run_exploration(plan: Floorplan, config: SimConfig | None = None, seed: int = 0,
                    start: tuple[int, int] | None = None, heading: float | None = None) -> Episode:
    """Explore ``plan`` with the default frontier policy from ``start`` (or one drawn with ``seed``)."""
    explorer = Explorer(config)
    explorer.reset(plan, seed, start=start, heading=heading)
    return explorer.run()


__all__ = ["Explorer", "GoalChooser", "PlanningContext", "Route", "draw_start", "run_exploration"]
