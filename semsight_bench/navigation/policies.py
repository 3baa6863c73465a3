"""Navigation policies: how an agent picks its next goal while the target is not yet seen.

- ``frontier``: the data policy (Yamauchi): goal = the nearest frontier cell by geodesic distance
  over known clear space; replanned on arrival, when the goal stops being a frontier, or every
  ``replan_every`` steps (the simulator's rule, from `SimConfig`).
- ``semsight``: frontier clusters ranked by the predicted target map P_q (rule in `scoring`);
  goal = the chosen cluster's nearest cell, locked until reached or no longer a frontier; the
  prediction is refreshed when a goal is chosen and the last one is ``repredict_every`` or more
  steps old.
- ``oracle``: the shortest path on the true map to the nearest class-q cell, fixed at the start.
Every agent switches to the target as soon as a seen target cell is reachable (see `agent`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from semsight_bench.errors import UserError
from semsight_bench.navigation import world
from semsight_bench.navigation.scoring import cluster_scores, counted_unknown, window_mean_unknown
from semsight_bench.sim import planning

if TYPE_CHECKING:
    from semsight_bench.navigation.agent import NavAgent

POLICY_NAMES = ("frontier", "semsight", "oracle")


class Policy:
    """Goal choice of one policy; stateless across episodes (per-episode state lives in the agent)."""

    name = "policy"
    uses_prediction = False
    follows_fixed_plan = False

    def reset(self, agent: NavAgent) -> None:
        """Called once after the initial sensing."""

    def needs_prediction(self, agent: NavAgent) -> bool:
        return False

    def goal_invalid(self, agent: NavAgent) -> bool:
        """Whether the current goal must be replaced before this step."""
        return not world.is_frontier_cell(agent.explored, agent.maps.traversable, agent.goal)

    def choose_goal(self, agent: NavAgent) -> bool:
        """Set the agent's plan to a new goal; False when there is none (the episode ends)."""
        raise NotImplementedError

    def config(self) -> dict[str, Any]:
        return {"name": self.name}


@dataclass
class FrontierPolicy(Policy):
    """Nearest frontier by geodesic distance (no prediction)."""

    replan_every: int = 10
    min_frontier_size: int = 8
    name = "frontier"

    def goal_invalid(self, agent: NavAgent) -> bool:
        return agent.t - agent.goal_step >= self.replan_every or super().goal_invalid(agent)

    def choose_goal(self, agent: NavAgent) -> bool:
        frontier = world.frontier_mask(agent.explored, agent.maps.traversable, self.min_frontier_size, agent.bbox)
        return agent.plan_to(frontier)

    def config(self) -> dict[str, Any]:
        return {"name": self.name, "replan_every": self.replan_every, "min_frontier_size": self.min_frontier_size}


@dataclass
class SemSightPolicy(Policy):
    """Frontier clusters scored by (max window-mean P_q over unknown cells + eps) * exp(-d_geo / lambda)."""

    lambda_px: float = 64.0
    repredict_every: int = 10
    window_px: int = 32
    min_frontier_size: int = 8
    margin_px: float = 0.0
    name = "semsight"
    uses_prediction = True

    def __post_init__(self) -> None:
        if not self.lambda_px > 0:
            raise UserError(f"--lambda-px: must be > 0, got {self.lambda_px}")
        if self.repredict_every < 1:
            raise UserError(f"--repredict-every: must be >= 1, got {self.repredict_every}")
        if self.window_px < 0:
            raise UserError(f"--window-px: must be >= 0, got {self.window_px}")
        if self.margin_px < 0:
            raise UserError(f"--margin-px: must be >= 0, got {self.margin_px}")

    def needs_prediction(self, agent: NavAgent) -> bool:
        return agent.prob is None or agent.t - agent.pred_step >= self.repredict_every

    def choose_goal(self, agent: NavAgent) -> bool:
        mask = agent.plan_mask()
        labels, n = world.frontier_clusters(agent.explored, agent.maps.traversable, self.min_frontier_size, agent.bbox)
        if n == 0:
            return False
        dist, _ = planning.geodesic_distance(mask, [agent.cell])
        prob = agent.prob if agent.prob is not None else np.zeros(agent.explored.shape, np.float32)
        wmean = window_mean_unknown(prob, counted_unknown(agent.unknown(), self.margin_px), self.window_px)
        score, _, _ = cluster_scores(labels, n, wmean, dist, self.lambda_px)
        best = int(np.argmax(score))
        if not np.isfinite(score[best]):
            return False
        in_cluster = (labels == best + 1) & np.isfinite(dist)
        flat = np.flatnonzero(in_cluster)
        goal_flat = flat[np.argmin(dist.ravel()[flat])]
        goal = (int(goal_flat // dist.shape[1]), int(goal_flat % dist.shape[1]))
        agent.set_plan(goal, planning.extract_path(mask, dist, goal))
        return True

    def config(self) -> dict[str, Any]:
        return {"name": self.name, "lambda_px": self.lambda_px, "repredict_every": self.repredict_every,
                "window_px": self.window_px, "margin_px": self.margin_px, "min_frontier_size": self.min_frontier_size,
                "score": "(max over cluster cells of window mean of P_q over unknown cells beyond margin_px + 1e-3)"
                         " * exp(-d_geo / lambda_px)"}


@dataclass
class OraclePolicy(Policy):
    """Shortest path on the true map to the nearest class-q cell (the upper bound)."""

    name = "oracle"
    follows_fixed_plan = True

    def reset(self, agent: NavAgent) -> None:
        if not agent.plan_to(agent.maps.target_mask(agent.q), mask=agent.maps.clear):
            agent.waypoints = np.zeros((0, 2), np.int32)

    def goal_invalid(self, agent: NavAgent) -> bool:
        return False

    def choose_goal(self, agent: NavAgent) -> bool:
        return False


def make_policy(name: str, sim_config, lambda_px: float = 64.0, repredict_every: int = 10, window_px: int = 32,
                margin_px: float = 0.0) -> Policy:
    """A policy by name with the simulator's frontier parameters."""
    if name == "frontier":
        return FrontierPolicy(int(sim_config.replan_every), int(sim_config.min_frontier_size))
    if name == "semsight":
        return SemSightPolicy(float(lambda_px), int(repredict_every), int(window_px), int(sim_config.min_frontier_size),
                              float(margin_px))
    if name == "oracle":
        return OraclePolicy()
    raise UserError(f"--policies: unknown policy {name!r}; expected one of {', '.join(POLICY_NAMES)}")


def parse_policies(text: str) -> list[str]:
    """Comma-separated policy names -> list (validated, duplicates removed, order kept)."""
    names = [p.strip() for p in text.split(",") if p.strip()]
    if not names:
        raise UserError("--policies: no policy given")
    for n in names:
        if n not in POLICY_NAMES:
            raise UserError(f"--policies: unknown policy {n!r}; expected one of {', '.join(POLICY_NAMES)}")
    return list(dict.fromkeys(names))
