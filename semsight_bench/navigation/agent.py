"""One navigation episode under one policy, advanced step by step (the lockstep runner drives many).

Per step: (1) ``prepare`` decides whether a new goal is needed and whether that needs a fresh
prediction (the runner then batches those and calls ``set_prediction``); (2) ``advance`` picks the
goal (target mode if a seen target cell is reachable over known space, else the policy's frontier
choice), moves ``step_px`` of arc length along the planned path, senses, and checks success
(the robot's cell, ``round(position)``, has class q). Episodes end on success, at ``max_steps``, or
when the policy has no reachable goal left (no frontier, unreachable target: a failure that ends
at once instead of idling).
"""

from __future__ import annotations

import numpy as np

from semsight_bench.navigation import world
from semsight_bench.navigation.episodes import NavEpisode
from semsight_bench.navigation.metrics import EpisodeResult, exploration_ratio, path_length, spl_value
from semsight_bench.navigation.policies import Policy
from semsight_bench.seeding import rng_for
from semsight_bench.sim import planning
from semsight_bench.sim.state import cell_of


def advance_along(pos: np.ndarray, waypoints: np.ndarray, start_idx: int, step_px: float) -> tuple[np.ndarray, int]:
    """Move up to ``step_px`` of arc length from ``pos`` along ``waypoints[start_idx:]``; returns (pos, next index)."""
    remaining = float(step_px)
    cur = pos.astype(np.float64)
    i = start_idx
    n = len(waypoints)
    while i < n and remaining > 1e-9:
        wp = waypoints[i].astype(np.float64)
        seg = float(np.hypot(wp[0] - cur[0], wp[1] - cur[1]))
        if seg <= remaining + 1e-9:
            cur = wp
            remaining -= seg
            i += 1
        else:
            cur = cur + (wp - cur) * (remaining / seg)
            remaining = 0.0
    return cur, i


class NavAgent:
    """State of one (episode, policy) pair; see the module docstring for the step cycle."""

    def __init__(self, maps: world.PlanMaps, episode: NavEpisode, policy: Policy, sim_config, max_steps: int,
                 seed: int = 0) -> None:
        self.maps = maps
        self.episode = episode
        self.policy = policy
        self.sim = sim_config
        self.max_steps = int(max_steps)
        self.step_px = float(sim_config.step_px)
        self.q = int(episode.target)
        self.labels = maps.labels
        self.target_cells = maps.labels == self.q
        self.sensor = world.make_sensor(sim_config)
        self.rng = rng_for(seed, "nav-sensor", episode.index) if sim_config.sensor_drop > 0 else None
        self.explored = np.zeros(maps.labels.shape, np.bool_)
        self.pos = np.array(episode.start, dtype=np.float64)
        self.heading = 0.0  # atan2(d_row, d_col) of the last move, as in the simulator
        self.path: list[np.ndarray] = [self.pos.copy()]
        self.t = 0
        self.done = False
        self.success = False
        self.end_reason = "max_steps"
        self.seen_step: int | None = None
        self.target_seen = False
        self.mode = "explore"  # "explore" | "target"
        self.goal: tuple[int, int] | None = None
        self.goal_step = 0
        self.waypoints = np.zeros((0, 2), np.int32)
        self.wp_idx = 0
        self.prob: np.ndarray | None = None
        self.pred_step = -(10**9)
        self.predictions = 0
        self._need_goal = False
        self.bbox: tuple[int, int, int, int] | None = None  # explored cells' bounding box (r0, c0, r1, c1)
        self._sense()
        policy.reset(self)

    # ----------------------------------------------------------------------------- geometry
    @property
    def cell(self) -> tuple[int, int]:
        return cell_of(self.pos)

    def plan_mask(self) -> np.ndarray:
        """Known cells the robot may plan over: explored and clear on the true map (see `world`)."""
        return self.explored & self.maps.clear

    def unknown(self) -> np.ndarray:
        return ~self.explored

    def _sense(self) -> None:
        res = self.sensor.sense(self.maps.blocking, self.explored, (float(self.pos[0]), float(self.pos[1])),
                                self.heading, rng=self.rng)
        if res.bbox is not None:
            b = res.bbox if self.bbox is None else self.bbox
            self.bbox = (min(b[0], res.bbox[0]), min(b[1], res.bbox[1]), max(b[2], res.bbox[2]), max(b[3], res.bbox[3]))
        if not self.target_seen and res.count and self.target_cells.ravel()[res.new_cells].any():
            self.target_seen = True
            self.seen_step = self.t

    def set_plan(self, goal: tuple[int, int], cells: np.ndarray) -> None:
        """Follow ``cells`` (a path from the robot's cell to ``goal``)."""
        self.goal = (int(goal[0]), int(goal[1]))
        self.goal_step = self.t
        self.waypoints = cells
        at_first = len(cells) > 0 and self.pos[0] == cells[0][0] and self.pos[1] == cells[0][1]
        self.wp_idx = 1 if at_first else 0

    def plan_to(self, goal_mask: np.ndarray, mask: np.ndarray | None = None) -> bool:
        """Plan to the nearest cell of ``goal_mask`` over ``mask`` (default: known clear space); False if none."""
        mask = self.plan_mask() if mask is None else mask
        dist, hit = planning.geodesic_distance(mask, [self.cell], targets=goal_mask & mask)
        if hit is None:
            return False
        self.set_plan(hit, planning.extract_path(mask, dist, hit))
        return True

    # ------------------------------------------------------------------------------- stepping
    def _try_target_mode(self) -> bool:
        if self.mode == "target":
            return True
        if self.target_seen and self.plan_to(self.target_cells & self.explored):
            self.mode = "target"
            return True
        return False

    def prepare(self) -> bool:
        """Decide whether this step needs a new goal; True when that choice needs a fresh prediction."""
        if self.done:
            return False
        if self.policy.follows_fixed_plan:
            self._need_goal = False
            return False
        if self.mode != "target" and self.target_seen and self._try_target_mode():
            self._need_goal = False
            return False
        if self.mode == "target":
            self._need_goal = False
            return False
        self._need_goal = self.goal is None or self.wp_idx >= len(self.waypoints) or self.policy.goal_invalid(self)
        return self._need_goal and self.policy.needs_prediction(self)

    def set_prediction(self, prob: np.ndarray) -> None:
        """Store a fresh P_q map (H,W float32 in [0,1]) for the goal choice of this step."""
        self.prob = prob
        self.pred_step = self.t
        self.predictions += 1

    def advance(self) -> None:
        """Choose the goal if needed, move one step, sense, check success and the step budget."""
        if self.done:
            return
        if self._need_goal:
            if not self.policy.choose_goal(self):
                self._finish("no_frontier")
                return
            self._need_goal = False
        if self.wp_idx >= len(self.waypoints):
            self._finish("stuck")
            return
        new, self.wp_idx = advance_along(self.pos, self.waypoints, self.wp_idx, self.step_px)
        if new[0] != self.pos[0] or new[1] != self.pos[1]:
            self.heading = float(np.arctan2(new[0] - self.pos[0], new[1] - self.pos[1]))
        self.pos = new
        self.t += 1
        self.path.append(self.pos.copy())
        self._sense()
        if self.target_cells[self.cell]:
            self.success = True
            self._finish("success")
        elif self.t >= self.max_steps:
            self._finish("max_steps")
        elif self.mode == "target" and self.wp_idx >= len(self.waypoints):
            self.mode = "explore"  # reached the planned target cell without standing on q (cannot happen on clean maps)

    def _finish(self, reason: str) -> None:
        self.done = True
        self.end_reason = reason

    def run(self) -> EpisodeResult:
        """Run to the end without a predictor (frontier and oracle, or tests); returns the record."""
        while not self.done:
            if self.prepare():
                raise RuntimeError(f"policy {self.policy.name} needs predictions: use the lockstep runner")
            self.advance()
        return self.result()

    def result(self) -> EpisodeResult:
        """The per-episode record (Steps count max_steps on failure)."""
        taken = path_length(np.asarray(self.path))
        l_i = self.episode.shortest_path_px
        return EpisodeResult(
            episode=self.episode.index,
            policy=self.policy.name,
            target=self.q,
            success=self.success,
            steps=self.t if self.success else self.max_steps,
            path_length_px=taken,
            shortest_path_px=l_i if np.isfinite(l_i) else None,
            spl=spl_value(self.success, l_i, taken),
            exploration_ratio=exploration_ratio(self.explored, self.labels),
            seen_step=self.seen_step,
            predictions=self.predictions,
            end_reason=self.end_reason,
        )

    def trajectory(self) -> np.ndarray:
        """(t+1, 2) float32 positions after steps 0..t."""
        return np.asarray(self.path, dtype=np.float32)
