"""Navigation policies: read an `Observation`, return a goal (a cell, a `Route`, or None for none left).

A policy never moves the robot nor writes into the agent: the agent (`agent.NavAgent`) drives the
simulator's `Explorer` (same motion, sensing and replanning triggers as data generation) and calls
the policy from the explorer's goal-chooser hook. Before any policy is asked, the agent handles the
target: once a seen target cell is reachable over known space it goes straight there.

- ``frontier``: the data policy: nearest frontier cell by geodesic distance (the simulator's rule).
- ``semsight`` rule ``mass-per-cost`` (default): goal = the unknown cell u maximising
  mass(u) / (d(u) + cost_offset_px), mass(u) the P_q mass on the unknown cells of the window at u and
  d(u) a weighted optimistic geodesic cost (cell costs: `MassPerCostRule`; docs/navigation.md). The
  robot follows the path to the last known clear cell before it enters unknown space and re-decides
  every ``decide_every`` steps (or on arrival, or when that cell stops being a frontier).
- ``semsight`` rule ``frontier-rank`` (PEANUT-style, v1): frontier clusters ranked by `scoring`.
- ``oracle``: the shortest path on the true map to the nearest class-q cell, planned once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from numba import njit

from semsight_bench import semantics as sem
from semsight_bench.errors import UserError
from semsight_bench.navigation import world
from semsight_bench.navigation.config import (
    MAX_STEP_BUDGET,
    POLICY_NAMES,
    FrontierRankRule,
    MassPerCostRule,
    NavigationConfig,
    RuleConfig,
    parse_policies,
)
from semsight_bench.navigation.scoring import (
    cluster_scores,
    counted_unknown,
    mass_per_cost,
    window_mass_unknown,
    window_mean_unknown,
)
from semsight_bench.sim import planning
from semsight_bench.sim.explorer import PlanningContext, Route

NO_REPLAN = MAX_STEP_BUDGET  # a replan period no step budget exceeds: the plan is fixed
#: The one place navigation defaults live: the policies' parameters default to NavigationConfig's.
_DEFAULTS = NavigationConfig()

__all__ = ["POLICY_NAMES", "FrontierPolicy", "FrontierRankPolicy", "MassPerCostPolicy", "Observation",
           "OraclePolicy", "Policy", "make_policy", "parse_policies"]


@dataclass(frozen=True)
class Observation:
    """What a policy sees at a replan.

    ``ctx`` is the explorer's planning context (knowledge state, planning mask over known clear
    space, frontier helpers), ``prob`` the latest P_q (None before the first one), ``blocked`` the
    predicted probability that a cell is wall or outside, made with the same prediction (None when
    the predictor gives none). ``truth`` is the ground truth of the plan: only the oracle may read it.
    """

    ctx: PlanningContext
    step: int
    target: int
    prob: np.ndarray | None
    truth: world.PlanMaps
    blocked: np.ndarray | None = None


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


class _RulePolicy(Policy):
    """A `semsight` rule's policy: steered by P_q, configured by its ``rule`` (a `RuleConfig`)."""

    name = "semsight"
    uses_prediction = True
    rule: RuleConfig
    score = ""  # the rule's scoring formula, as recorded in the run config

    def config(self) -> dict[str, Any]:
        return {"name": self.name, "rule": self.rule.name, **self.rule.params(),
                "repredict_every": self.repredict_every, "score": self.score}


@dataclass
class FrontierRankPolicy(_RulePolicy):
    """Frontier clusters scored by (max window-mean P_q over unknown cells + eps) * exp(-d_geo / lambda)."""

    rule: FrontierRankRule = field(default_factory=FrontierRankRule)
    repredict_every: int = _DEFAULTS.repredict_every
    score = ("(max over cluster cells of window mean of P_q over unknown cells beyond margin_px + 1e-3) * "
             "exp(-d_geo / lambda_px)")

    def choose(self, obs: Observation) -> Any:
        ctx = obs.ctx
        st = ctx.state
        labels, n = world.frontier_clusters(st.explored, st.traversable, ctx.min_frontier_size)
        if n == 0:
            return None
        dist = ctx.distance().copy()
        dist[st.cell] = np.inf  # the robot's own cell is no goal
        prob = obs.prob if obs.prob is not None else np.zeros(st.explored.shape, np.float32)
        rule = self.rule
        wmean = window_mean_unknown(prob, counted_unknown(~st.explored, rule.margin_px), rule.window_px)
        score, _, _ = cluster_scores(labels, n, wmean, dist, rule.lambda_px)
        best = int(np.argmax(score))
        if not np.isfinite(score[best]):
            return None
        flat = np.flatnonzero((labels == best + 1) & np.isfinite(dist))
        goal_flat = int(flat[np.argmin(dist.ravel()[flat])])
        return divmod(goal_flat, dist.shape[1])


@njit(cache=True, nogil=True)
def _heap_push(keys, cells, n, d, u):  # pragma: no cover - compiled
    """Push (d, u) onto the binary min-heap in ``keys``/``cells`` of size ``n`` (ordered by (d, u), as
    ``heapq`` orders tuples); the arrays double when full. Returns (keys, cells, n + 1)."""
    if n == keys.shape[0]:
        keys = np.concatenate((keys, np.empty_like(keys)))
        cells = np.concatenate((cells, np.empty_like(cells)))
    i = n
    while i > 0:
        parent = (i - 1) >> 1
        pd = keys[parent]
        if pd < d or (pd == d and cells[parent] <= u):
            break
        keys[i] = pd
        cells[i] = cells[parent]
        i = parent
    keys[i] = d
    cells[i] = u
    return keys, cells, n + 1


@njit(cache=True, nogil=True)
def _heap_pop(keys, cells, n):  # pragma: no cover - compiled
    """Remove the heap's smallest (d, u) (``n`` > 0); returns (d, u, n - 1)."""
    d0 = keys[0]
    u0 = cells[0]
    n -= 1
    d = keys[n]
    u = cells[n]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= n:
            break
        if c + 1 < n and (keys[c + 1] < keys[c] or (keys[c + 1] == keys[c] and cells[c + 1] < cells[c])):
            c += 1
        if d < keys[c] or (d == keys[c] and u <= cells[c]):
            break
        keys[i] = keys[c]
        cells[i] = cells[c]
        i = c
    keys[i] = d
    cells[i] = u
    return d0, u0, n


@njit(cache=True, nogil=True)
def _weighted_geodesic(cost, src, mass, eligible, offset):  # pragma: no cover - compiled
    """Dijkstra from flat cell ``src`` over per-cell costs (inf = blocked), 8-connected, stopped as soon as
    no unsettled cell can beat the best ``mass / (dist + offset)`` of the settled ``eligible`` cells.

    An edge costs its length (1 or sqrt 2) times the mean of its two cells' costs; a diagonal needs
    both cells it passes between to be open (no corner cutting). The stop: a cell settled at d scores at
    most max(mass) / (d + offset), so once that bound is below the best score found every cell left has a
    lower score; cells not settled then are returned as inf. Settled cells are popped in (d, u) order like
    a full search, so their distances, and the best cell, are bit for bit those of the full search.
    Returns flat float64 distances.
    """
    h, w = cost.shape
    cf = cost.ravel()
    mf = mass.ravel()
    ef = eligible.ravel()
    top = -np.inf
    for i in range(mf.shape[0]):
        if ef[i] and mf[i] > top:
            top = mf[i]
    dist = np.full(h * w, np.inf)
    done = np.zeros(h * w, np.bool_)
    keys = np.empty(1024, np.float64)
    cells = np.empty(1024, np.int64)
    dist[src] = 0.0
    keys, cells, n = _heap_push(keys, cells, 0, 0.0, src)
    best = -np.inf
    sq2 = math.sqrt(2.0)
    while n > 0:
        d, u, n = _heap_pop(keys, cells, n)
        if d > dist[u]:
            continue
        if top / (d + offset + 1e-9) < best:
            break
        done[u] = True
        if ef[u]:
            score = mf[u] / (d + offset + 1e-9)
            if score > best:
                best = score
        r = u // w
        c = u - r * w
        for dr in range(-1, 2):
            rr = r + dr
            if rr < 0 or rr >= h:
                continue
            for dc in range(-1, 2):
                cc = c + dc
                if (dr == 0 and dc == 0) or cc < 0 or cc >= w:
                    continue
                v = rr * w + cc
                if not cf[v] < np.inf:
                    continue
                step = 1.0
                if dr != 0 and dc != 0:
                    if not (cf[r * w + cc] < np.inf and cf[rr * w + c] < np.inf):
                        continue
                    step = sq2
                nd = d + step * 0.5 * (cf[u] + cf[v])
                if nd < dist[v]:
                    dist[v] = nd
                    keys, cells, n = _heap_push(keys, cells, n, nd, v)
    for i in range(h * w):
        if not done[i]:
            dist[i] = np.inf
    return dist


@njit(cache=True, nogil=True)
def _descend_weighted(cost, dist, goal):  # pragma: no cover - compiled
    """Flat cells from the source (dist 0) to ``goal`` by steepest descent of ``dist``; empty if stuck."""
    h, w = cost.shape
    out = np.empty(h * w, np.int64)
    u = goal
    out[0] = u
    n = 1
    while dist[u] > 0.0:
        r = u // w
        c = u - r * w
        best = dist[u]
        bv = -1
        for dr in range(-1, 2):
            rr = r + dr
            if rr < 0 or rr >= h:
                continue
            for dc in range(-1, 2):
                cc = c + dc
                if (dr == 0 and dc == 0) or cc < 0 or cc >= w:
                    continue
                if dr != 0 and dc != 0 and not (cost[r, cc] < np.inf and cost[rr, c] < np.inf):
                    continue
                v = rr * w + cc
                if dist[v] < best:
                    best = dist[v]
                    bv = v
        if bv < 0 or n >= h * w:
            return out[:0]
        u = bv
        out[n] = u
        n += 1
    return out[:n][::-1].copy()


def _crop(active: np.ndarray, cell: tuple[int, int], margin: int) -> tuple[slice, slice]:
    """Bounding box of ``active`` and ``cell`` grown by ``margin`` (clipped to the grid)."""
    rows = np.flatnonzero(active.any(axis=1))
    cols = np.flatnonzero(active.any(axis=0))
    h, w = active.shape
    r0, r1 = min(int(rows[0]), cell[0]), max(int(rows[-1]), cell[0])
    c0, c1 = min(int(cols[0]), cell[1]), max(int(cols[-1]), cell[1])
    return (slice(max(r0 - margin, 0), min(r1 + margin + 1, h)),
            slice(max(c0 - margin, 0), min(c1 + margin + 1, w)))


@dataclass
class MassPerCostPolicy(_RulePolicy):
    """P_q mass per unit of a weighted optimistic cost (unknown, near-wall, side-room cells cost more)."""

    rule: MassPerCostRule = field(default_factory=MassPerCostRule)
    repredict_every: int = _DEFAULTS.repredict_every
    score = ("sum of P_q over unknown cells of the (2r+1)^2 window at u / (d_w(u) + cost_offset_px), d_w = "
             "weighted geodesic cost (known clear 1, side rooms room_cost, unknown unknown_cost, + wall_cost "
             "within wall_px of a seen wall + blocked_cost x clip((P(wall or outside) - blocked_threshold) / "
             "(1 - blocked_threshold), 0, 1)); goal = exit cell of the path to the best u")

    def __post_init__(self) -> None:
        self.replan_every = int(self.rule.decide_every)
        k = 2 * int(self.rule.wall_px) + 1
        self._wall_disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))

    def cost_map(self, explored: np.ndarray, traversable: np.ndarray, labels: np.ndarray,
                 plan_mask: np.ndarray, target: int, blocked: np.ndarray | None = None) -> np.ndarray:
        """(H,W) float64 per-cell cost: known clear 1 (``room_cost`` in side rooms), unknown ``unknown_cost``
        (+ ``wall_cost`` near seen walls, + ``blocked_cost`` x ``blocked`` beyond ``blocked_threshold``), inf
        for known cells outside ``plan_mask``."""
        rule = self.rule
        unknown = ~explored
        cost = np.full(explored.shape, np.inf)
        cu = np.full(explored.shape, float(rule.unknown_cost))
        if rule.wall_cost > 0 and rule.wall_px > 0:
            walls = (explored & ~traversable).view(np.uint8)
            cu += float(rule.wall_cost) * (cv2.dilate(walls, self._wall_disk) > 0)
        if blocked is not None and rule.blocked_cost > 0:
            t = float(rule.blocked_threshold)
            cu += float(rule.blocked_cost) * np.clip((blocked - t) / (1.0 - t), 0.0, 1.0)
        cost[unknown] = cu[unknown]
        cost[plan_mask] = 1.0
        if rule.room_cost != 1.0:
            side = (plan_mask & (labels < sem.NUM_ROOM_CLASSES) & (labels != sem.LIVING_ROOM)
                    & (labels != target))
            cost[side] = float(rule.room_cost)
        return cost

    def choose(self, obs: Observation) -> Any:
        ctx = obs.ctx
        st = ctx.state
        if obs.prob is None:
            return ctx.nearest_frontier()
        unknown_full = ~st.explored
        mass_full = obs.prob > 1e-6
        if not (mass_full & unknown_full).any():
            return ctx.nearest_frontier()
        rule = self.rule
        margin = int(rule.mass_window_px) + int(rule.wall_px) + 8
        rs, cs = _crop(st.explored | mass_full, st.cell, margin)
        explored = np.ascontiguousarray(st.explored[rs, cs])
        plan = ctx.plan_mask[rs, cs]
        labels = st.labels[rs, cs] * explored  # only the seen part of the semantic map
        blocked = obs.blocked[rs, cs] if obs.blocked is not None else None
        cost = self.cost_map(explored, st.traversable[rs, cs], labels, plan, obs.target, blocked)
        cell = (st.cell[0] - rs.start, st.cell[1] - cs.start)
        cost[cell] = 1.0
        h, w = cost.shape
        unknown = ~explored
        mass = window_mass_unknown(obs.prob[rs, cs], unknown, rule.mass_window_px)
        offset = float(rule.cost_offset_px)
        eligible = unknown & (mass > 1e-6)  # mass_per_cost's candidates, so the stop bound is exact
        dist = _weighted_geodesic(cost, cell[0] * w + cell[1], mass.astype(np.float64), eligible,
                                  offset).reshape(h, w)
        score = mass_per_cost(mass, dist, unknown, offset)
        best = int(np.argmax(score))
        if not np.isfinite(score.flat[best]):
            return ctx.nearest_frontier()
        flat = _descend_weighted(cost, dist.ravel(), best)
        if flat.size < 2:
            return ctx.nearest_frontier()
        path = np.stack(np.divmod(flat, w), axis=1)
        known = plan[path[:, 0], path[:, 1]]
        known[0] = True
        exit_at = int(np.argmin(known)) - 1 if not known.all() else len(path) - 1
        if exit_at < 1:
            return ctx.nearest_frontier()
        cells = (path[: exit_at + 1] + np.array([rs.start, cs.start])).astype(np.int32)
        return Route((int(cells[-1, 0]), int(cells[-1, 1])), cells)


class OraclePolicy(Policy):
    """Shortest path on the true map to the nearest class-q cell, planned once (the reference)."""

    name = "oracle"
    target_mode = False
    replan_every = NO_REPLAN

    def choose(self, obs: Observation) -> Any:
        mask = obs.truth.clear
        dist, hit = planning.geodesic_distance(mask, [obs.ctx.state.cell],
                                               targets=obs.truth.target_mask(obs.target))
        if hit is None:
            return None
        return Route(hit, planning.extract_path(mask, dist, hit))


#: The policy class each `semsight` rule config builds (a rule's subclasses build the same policy).
RULE_POLICIES: dict[type, type] = {MassPerCostRule: MassPerCostPolicy, FrontierRankRule: FrontierRankPolicy}


def rule_policy(rule: RuleConfig, repredict_every: int) -> Policy:
    """The `semsight` policy of a rule config: ``RULE_POLICIES[type(rule)](rule, repredict_every)``."""
    for cls in type(rule).__mro__:
        if cls in RULE_POLICIES:
            return RULE_POLICIES[cls](rule, repredict_every)
    raise UserError(f"--semsight-rule: no policy is registered for {type(rule).__name__}")


def make_policy(name: str, config: NavigationConfig | None = None) -> Policy:
    """A policy by name; ``semsight`` is the one ``config.rule`` builds (`rule_policy`)."""
    config = (config or NavigationConfig()).validate()
    if name == "frontier":
        return FrontierPolicy()
    if name == "oracle":
        return OraclePolicy()
    if name == "semsight":
        return rule_policy(config.rule, config.repredict_every)
    parse_policies(name)
    raise AssertionError(name)  # pragma: no cover - parse_policies refused it
