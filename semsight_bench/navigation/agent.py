"""One navigation episode under one policy, driven through the simulator's own `Explorer`.

Motion, sensing, planning masks and replanning triggers are the explorer's (the data policy's
movement model); this module adds only the task around it, in the explorer's goal-chooser hook:
once a seen target cell is reachable over known space the robot plans straight to the nearest one
(target mode, for every policy except the oracle, whose fixed path already goes there), otherwise
the policy picks the goal from an `Observation`. Per step the lockstep runner calls ``prepare``
(True when the coming goal choice needs a fresh P_q; the runner batches those and calls
``set_prediction``) and then ``advance``. The episode ends on standing on a target cell
(success), at ``max_steps``, or when no goal is left.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from semsight_bench.floorplans.types import Floorplan
from semsight_bench.navigation import world
from semsight_bench.navigation.episodes import NavEpisode
from semsight_bench.navigation.metrics import (
    EpisodeResult,
    exploration_ratio,
    inside_ratio,
    spl_value,
)
from semsight_bench.navigation.policies import Observation, Policy
from semsight_bench.seeding import rng_for
from semsight_bench.sim.explorer import Explorer, PlanningContext
from semsight_bench.sim.planning import path_length


class NavAgent:
    """State of one (episode, policy) pair; see the module docstring for the step cycle."""

    def __init__(self, plan: Floorplan, maps: world.PlanMaps, episode: NavEpisode, policy: Policy, sim_config,
                 max_steps: int, seed: int = 0) -> None:
        self.maps = maps
        self.episode = episode
        self.policy = policy
        self.max_steps = int(max_steps)
        self.q = int(episode.target)
        self.labels = maps.labels
        self.target_cells = maps.labels == self.q
        self._target_flat = self.target_cells.ravel()
        cfg = replace(sim_config, max_steps=self.max_steps, frame_every=1, num_frames=1,
                      replan_every=int(policy.replan_every or sim_config.replan_every))
        self.explorer = Explorer(cfg, goal_chooser=self._choose)
        sensor_seed = int(rng_for(seed, "nav-sensor", episode.index).integers(2**31))
        self.explorer.reset(plan, sensor_seed, start=episode.start, heading=0.0)
        self.state = self.explorer.state
        self.prob: np.ndarray | None = None
        self.blocked: np.ndarray | None = None
        self.pred_step = -(10**9)
        self.predictions = 0
        self.done = False
        self.success = False
        self.end_reason = "max_steps"
        self.seen_step: int | None = None
        self._ratios: tuple[float, float] | None = None
        self._check_seen()

    @property
    def t(self) -> int:
        return self.state.step

    @property
    def explored(self) -> np.ndarray:
        return self.state.explored

    @property
    def target_seen(self) -> bool:
        return self.seen_step is not None

    def trajectory(self) -> np.ndarray:
        """(t+1, 2) float32 positions after steps 0..t."""
        return self.state.path

    def _choose(self, ctx: PlanningContext):
        if self.policy.target_mode and self.target_seen:
            hit = ctx.nearest(self.target_cells & ctx.state.explored & ctx.plan_mask)
            if hit is not None:
                return hit
        return self.policy.choose(Observation(ctx, self.t, self.q, self.prob, self.maps, self.blocked))

    def _check_seen(self) -> None:
        if self.seen_step is not None:
            return
        res = self.explorer.last_sense
        if res is not None and res.count and self._target_flat[res.new_cells].any():
            self._mark_seen()

    def _mark_seen(self) -> None:
        self.seen_step = self.t
        self._ratios = (inside_ratio(self.explored, self.maps.inside), float(self.explored.mean()))
        if self.policy.target_mode:
            self.explorer.request_replan()

    def prepare(self) -> bool:
        """True when the coming step chooses a goal with the policy and its P_q is missing or stale."""
        if self.done or not self.policy.uses_prediction or self.target_seen:
            return False
        if not self.explorer.needs_replan():
            return False
        return self.prob is None or self.t - self.pred_step >= self.policy.repredict_every

    def set_prediction(self, prob: np.ndarray, blocked: np.ndarray | None = None) -> None:
        """Store a fresh P_q map (H,W float32 in [0,1]), optionally P(wall or outside), for the next goal."""
        self.prob = prob
        self.blocked = blocked
        self.pred_step = self.t
        self.predictions += 1

    def advance(self) -> None:
        """One explorer step (goal choice if due, move, sense), then discovery, success and budget checks."""
        if self.done:
            return
        if not self.explorer.step():
            self._finish("no_goal")
            return
        self._check_seen()
        if self.target_cells[self.state.cell]:
            if self.seen_step is None:  # standing on it means it is seen
                self._mark_seen()
            self.success = True
            self._finish("success")
        elif self.state.done:
            self._finish("max_steps")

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
        """The per-episode record (steps count max_steps on failure)."""
        taken = path_length(self.trajectory())
        l_i = self.episode.shortest_path_px
        ratios = self._ratios or (inside_ratio(self.explored, self.maps.inside), float(self.explored.mean()))
        return EpisodeResult(episode=self.episode.index, policy=self.policy.name, target=self.q,
                             steps=self.seen_step if self.seen_step is not None else self.max_steps,
                             steps_to_reach=self.t if self.success else self.max_steps, success=self.success,
                             spl=spl_value(self.success, l_i, taken), path_length_px=taken,
                             shortest_path_px=l_i if np.isfinite(l_i) else None, exploration_ratio=ratios[0],
                             exploration_ratio_canvas=ratios[1],
                             exploration_ratio_end=exploration_ratio(self.explored, self.labels),
                             discovered=self.seen_step is not None, predictions=self.predictions,
                             end_reason=self.end_reason)

