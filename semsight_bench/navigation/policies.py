"""Navigation policies: read an `Observation`, return a goal (a cell, a `Route`, or None for none left).

A policy never moves the robot nor writes into the agent: the agent (`agent.NavAgent`) drives the
simulator's `Explorer` (same motion, sensing and replanning triggers as data generation) and calls
the policy from the explorer's goal-chooser hook. Before any policy is asked, the agent handles the
target: once a seen target cell is reachable over known space it goes straight there.

- ``frontier``: the data policy: nearest frontier cell by geodesic distance (the simulator's rule).
- ``semsight`` rule ``mass-per-cost`` (default): plan optimistically over known clear space plus
  all unknown space; goal = the unknown cell u maximising mass(u) / (d(u) + cost_offset_px) with
  mass(u) the P_q mass on unknown cells of the (2r+1)^2 window at u (r = ``mass_window_px``) and
  d(u) the optimistic geodesic distance; the robot follows that path up to where it leaves known
  space (the exit frontier cell) and re-decides there, every ``replan_every`` steps, or when the
  exit stops being a frontier.
- ``semsight`` rule ``frontier-rank`` (PEANUT-style, v1): frontier clusters ranked by `scoring`.
- ``oracle``: the shortest path on the true map to the nearest class-q cell, planned once.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from semsight_bench.navigation import world
from semsight_bench.navigation.config import POLICY_NAMES, NavigationConfig, parse_policies
from semsight_bench.navigation.scoring import (
    cluster_scores,
    counted_unknown,
    mass_per_cost,
    window_mass_unknown,
    window_mean_unknown,
)
from semsight_bench.sim import planning
from semsight_bench.sim.explorer import PlanningContext, Route

Goal = "tuple[int, int] | Route | None"
NO_REPLAN = 32767  # a replan period beyond any step budget: the plan is fixed

__all__ = ["POLICY_NAMES", "FrontierPolicy", "FrontierRankPolicy", "MassPerCostPolicy", "Observation",
           "OraclePolicy", "Policy", "make_policy", "parse_policies"]


@dataclass(frozen=True)
class Observation:
    """What a policy sees at a replan.

    ``ctx`` is the explorer's planning context (knowledge state, planning mask over known clear
    space, frontier helpers), ``prob`` the latest P_q (None before the first one). ``truth`` is
    the ground truth of the plan: only the oracle may read it.
    """

    ctx: PlanningContext
    step: int
    target: int
    prob: np.ndarray | None
    truth: world.PlanMaps


class Policy:
    """Goal choice of one policy; stateless (per-episode state lives in the agent)."""

    name = "policy"
    uses_prediction = False
    target_mode = True  # the agent goes straight to a seen reachable target before asking the policy
    replan_every: int | None = None  # None: the simulator's replan period
    repredict_every = 1

    def choose(self, obs: Observation) -> Any:
        """The next goal: a cell (the explorer plans the path), a `Route`, or None (no goal left)."""
        raise NotImplementedError

    def config(self) -> dict[str, Any]:
        return {"name": self.name}


class FrontierPolicy(Policy):
    """Nearest frontier by geodesic distance over known space (no prediction): the simulator's rule."""

    name = "frontier"

    def choose(self, obs: Observation) -> Any:
        return obs.ctx.nearest_frontier()


@dataclass
class FrontierRankPolicy(Policy):
    """Frontier clusters scored by (max window-mean P_q over unknown cells + eps) * exp(-d_geo / lambda)."""

    lambda_px: float = 64.0
    repredict_every: int = 10
    window_px: int = 32
    margin_px: float = 0.0
    name = "semsight"
    uses_prediction = True

    def choose(self, obs: Observation) -> Any:
        ctx = obs.ctx
        st = ctx.state
        labels, n = world.frontier_clusters(st.explored, st.traversable, ctx.min_frontier_size)
        if n == 0:
            return None
        dist = ctx.distance().copy()
        dist[st.cell] = np.inf  # the robot's own cell is no goal
        prob = obs.prob if obs.prob is not None else np.zeros(st.explored.shape, np.float32)
        wmean = window_mean_unknown(prob, counted_unknown(~st.explored, self.margin_px), self.window_px)
        score, _, _ = cluster_scores(labels, n, wmean, dist, self.lambda_px)
        best = int(np.argmax(score))
        if not np.isfinite(score[best]):
            return None
        flat = np.flatnonzero((labels == best + 1) & np.isfinite(dist))
        goal_flat = int(flat[np.argmin(dist.ravel()[flat])])
        return divmod(goal_flat, dist.shape[1])

    def config(self) -> dict[str, Any]:
        return {"name": self.name, "rule": "frontier-rank", "lambda_px": self.lambda_px,
                "repredict_every": self.repredict_every, "window_px": self.window_px, "margin_px": self.margin_px,
                "score": "(max over cluster cells of window mean of P_q over unknown cells beyond margin_px + 1e-3)"
                         " * exp(-d_geo / lambda_px)"}


@dataclass
class MassPerCostPolicy(Policy):
    """Unknown cell with the most P_q mass per unit of optimistic geodesic cost; follow it to known space's edge."""

    mass_window_px: int = 16
    cost_offset_px: float = 16.0
    repredict_every: int = 10
    name = "semsight"
    uses_prediction = True

    def choose(self, obs: Observation) -> Any:
        ctx = obs.ctx
        if obs.prob is None:
            return ctx.nearest_frontier()
        st = ctx.state
        unknown = ~st.explored
        optimistic = ctx.plan_mask | unknown
        dist, _ = planning.geodesic_distance(optimistic, [st.cell])
        mass = window_mass_unknown(obs.prob, unknown, self.mass_window_px)
        score = mass_per_cost(mass, dist, unknown, self.cost_offset_px)
        best = int(np.argmax(score))
        if not np.isfinite(score.flat[best]):
            return ctx.nearest_frontier()
        path = planning.extract_path(optimistic, dist, divmod(best, dist.shape[1]))
        known = st.explored[path[:, 0], path[:, 1]]
        exit_at = int(np.argmin(known)) - 1  # the last known cell before the path enters unknown space
        if exit_at < 1:
            return ctx.nearest_frontier()
        cells = path[: exit_at + 1]
        return Route((int(cells[-1, 0]), int(cells[-1, 1])), cells)

    def config(self) -> dict[str, Any]:
        return {"name": self.name, "rule": "mass-per-cost", "mass_window_px": self.mass_window_px,
                "cost_offset_px": self.cost_offset_px, "repredict_every": self.repredict_every,
                "score": "sum of P_q over unknown cells of the (2r+1)^2 window at u / (d_opt(u) + cost_offset_px),"
                         " d_opt over known clear + unknown space; goal = exit frontier cell of the path to the best u"}


class OraclePolicy(Policy):
    """Shortest path on the true map to the nearest class-q cell, planned once (the reference)."""

    name = "oracle"
    target_mode = False
    replan_every = NO_REPLAN

    def choose(self, obs: Observation) -> Any:
        mask = obs.truth.clear
        dist, hit = planning.geodesic_distance(mask, [obs.ctx.state.cell], targets=obs.truth.target_mask(obs.target))
        if hit is None:
            return None
        return Route(hit, planning.extract_path(mask, dist, hit))


def make_policy(name: str, config: NavigationConfig | None = None) -> Policy:
    """A policy by name; ``semsight`` follows ``config.rule`` with its parameters."""
    config = (config or NavigationConfig()).validate()
    if name == "frontier":
        return FrontierPolicy()
    if name == "oracle":
        return OraclePolicy()
    if name == "semsight":
        if config.rule == "frontier-rank":
            return FrontierRankPolicy(config.lambda_px, config.repredict_every, config.window_px, config.margin_px)
        return MassPerCostPolicy(config.mass_window_px, config.cost_offset_px, config.repredict_every)
    parse_policies(name)
    raise AssertionError(name)  # pragma: no cover - parse_policies refused it
