"""Run an episode list under several policies on in-memory plans; prediction-guided episodes advance in
lockstep.

Policies without a predictor run episode by episode. For ``semsight`` up to ``lockstep`` episodes
advance together, one step at a time: the episodes whose goal choice needs a fresh P_q this step
are encoded (`semsight_bench.encoding.encode_input`; already pooled for a model that pools its input
first, `BatchedPredictor.input_pooling`) and sent through the predictor in one forward pass (chunks of
``batch_size``) on the predictor's device under ``torch.inference_mode``.
Results do not depend on ``lockstep`` or ``batch_size`` beyond floating-point batching effects.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from semsight_bench import semantics as sem
from semsight_bench.encoding import encode_input
from semsight_bench.navigation import world
from semsight_bench.navigation.agent import NavAgent
from semsight_bench.navigation.config import PRECISIONS, NavigationConfig
from semsight_bench.navigation.episodes import EpisodeList
from semsight_bench.navigation.metrics import EpisodeResult
from semsight_bench.navigation.policies import Policy
from semsight_bench.precision import resolve_for_device


@dataclass
class RunStats:
    """Wall-clock split of a run (seconds): prediction = encoding + forward pass, simulation = the rest."""

    predict_s: float = 0.0
    simulate_s: float = 0.0
    forward_passes: int = 0
    predicted_maps: int = 0
    per_policy_s: dict[str, float] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return dict(vars(self))


@dataclass(frozen=True)
class Trace:
    """What an episode looked like at its end, kept for rendering: positions, explored mask, record."""

    path: np.ndarray  # (t+1, 2) float32
    explored: np.ndarray  # (H,W) bool
    record: EpisodeResult


MODEL_PQ_SOURCES = ("target", "global")
#: The defaults of batch size, P_q source, precision and lockstep are the config's (one place).
_DEFAULTS = NavigationConfig()
#: One agent's prediction: P_q (H,W float32 in [0,1]), or the pair (P_q, P_blocked or None).
Prediction = np.ndarray | tuple[np.ndarray, np.ndarray | None]


def model_device(model: Any) -> Any:
    """The device of a model's first parameter or buffer (cpu for a model without any)."""
    import torch  # lazy: torch costs ~4 s; `semsight-bench --help` imports the navigation package

    for t in (*model.parameters(), *model.buffers()):
        return t.device
    return torch.device("cpu")


class BatchedPredictor:
    """Turns agents into model inputs and P_q maps: one forward pass per chunk of ``batch_size``.

    ``pq_source`` picks the map that steers the policy: ``"target"`` = sigmoid of the query-conditioned
    target head (the paper's P_q), ``"global"`` = sigmoid of channel q of the global head. Each item
    is the pair (P_q, P_blocked), P_blocked = min(1, sigmoid(wall) + sigmoid(outside)) of the global
    head: where the model expects no way through.
    """

    def __init__(self, model: Any, batch_size: int = _DEFAULTS.batch_size,
                 pq_source: str = _DEFAULTS.pq_source, precision: str = _DEFAULTS.precision) -> None:
        if pq_source not in MODEL_PQ_SOURCES:
            raise ValueError(f"pq_source: expected one of {', '.join(MODEL_PQ_SOURCES)}, got {pq_source!r}")
        if precision not in PRECISIONS:
            raise ValueError(f"precision: expected one of {', '.join(PRECISIONS)}, got {precision!r}")
        self.model = model
        self.pq_source = pq_source
        self.batch_size = max(1, int(batch_size))
        self.device = model_device(model)
        #: the resolved choice for the model's device (``auto``: bf16 only where it is native)
        self.precision_choice = resolve_for_device(precision, self.device.type)
        self.precision = self.precision_choice.value

    def _autocast(self) -> Any:
        """bfloat16 autocast for ``bf16-mixed`` (as Lightning's bf16-mixed at inference), else nothing."""
        import torch  # lazy: torch costs ~4 s (see model_device)

        if self.precision_choice.bf16:
            return torch.autocast(self.device.type, dtype=torch.bfloat16)
        return contextlib.nullcontext()

    def input_pooling(self) -> int:
        """k > 1 where the model takes its input average-pooled by k (its `input_pooling`: a net with
        ``input_downsample``, no test-time augmentation); the agents' states are then encoded pooled
        (the same logits, bit for bit, for 1/k**2 of the input's memory traffic); else 1."""
        return int(self.model.input_pooling()) if hasattr(self.model, "input_pooling") else 1

    def __call__(self, agents: Sequence[NavAgent]) -> list[Prediction]:
        import torch  # lazy: torch costs ~4 s (see model_device)

        out: list[Prediction] = []
        pool = self.input_pooling()
        for k in range(0, len(agents), self.batch_size):
            chunk = agents[k : k + self.batch_size]
            x = np.stack([encode_input(a.labels, a.trajectory(), a.t, a.explored, pool=pool)
                          for a in chunk])
            q = np.array([a.q for a in chunk], dtype=np.int64)
            with torch.inference_mode():
                xt = torch.from_numpy(x).to(self.device, non_blocking=True)
                qt = torch.from_numpy(q).to(self.device)
                with self._autocast():
                    global_logits, target_logits = (self.model(xt, qt) if pool == 1 else
                                                    self.model.forward_pooled(xt, qt, pool))
                if self.pq_source == "global":
                    target_logits = global_logits[torch.arange(len(chunk), device=qt.device), qt]
                prob = torch.sigmoid(target_logits.float()).reshape(len(chunk), *chunk[0].labels.shape)
                prob = prob.cpu().numpy()
                walls = (torch.sigmoid(global_logits[:, [sem.WALL, sem.OUTSIDE]].float())
                         .sum(1).clamp_(max=1.0))
                blocked = walls.cpu().numpy()
            out.extend((prob[i], blocked[i]) for i in range(len(chunk)))
        return out


class TruthPredictor:
    """``pq_source = "truth"``: what a perfect predictor gives: P_q = the true mask of q on unknown cells,
    P_blocked = the true wall / outside cells."""

    batch_size = 1 << 30

    def __call__(self, agents: Sequence[NavAgent]) -> list[Prediction]:
        return [((a.target_cells & ~a.explored).astype(np.float32), (~a.maps.traversable).astype(np.float32))
                for a in agents]


AgentPredictor = Callable[[Sequence[NavAgent]], list[Prediction]]


def make_predictor(pq_source: str, model: Any = None, batch_size: int = _DEFAULTS.batch_size,
                   precision: str = _DEFAULTS.precision) -> AgentPredictor | None:
    """The agent-level P_q source: `TruthPredictor` for ``truth``, else ``model`` batched (None without a
    model); ``precision`` (auto, 32-true, bf16-mixed) is resolved per device (`semsight_bench.precision`)."""
    if pq_source == "truth":
        return TruthPredictor()
    if model is None:
        return None
    if not hasattr(model, "parameters") and callable(model) and hasattr(model, "batch_size"):
        return model  # already agent-level
    return BatchedPredictor(model, batch_size, pq_source, precision)


def run_policy(
    plans: Sequence, episodes: EpisodeList, policy: Policy, sim_config,
    predictor: AgentPredictor | None = None, lockstep: int = _DEFAULTS.lockstep, keep: set[int] | None = None,
    stats: RunStats | None = None, maps_cache: dict[tuple, world.PlanMaps] | None = None,
) -> tuple[list[EpisodeResult], dict[int, Trace]]:
    """Run every episode under ``policy``; returns records and the trajectories of episodes in ``keep``."""
    stats = stats if stats is not None else RunStats()
    cache = maps_cache if maps_cache is not None else {}
    keep = keep or set()
    if policy.uses_prediction and predictor is None:
        raise ValueError(f"policy {policy.name} needs a predictor")
    group = max(1, int(lockstep)) if policy.uses_prediction else 1
    records: list[EpisodeResult] = []
    trajectories: dict[int, Trace] = {}
    t_start = time.perf_counter()
    eps = episodes.episodes
    for g in range(0, len(eps), group):
        agents = []
        for e in eps[g : g + group]:
            plan = e.plan(plans)
            key = (e.layout_index, e.offset)  # the episodes of one placement share its maps
            if key not in cache:
                cache[key] = world.PlanMaps.build(plan.labels, sim_config)
            agents.append(NavAgent(plan, cache[key], e, policy, sim_config, episodes.max_steps,
                                   seed=episodes.seed))
        active = list(agents)
        while active:
            want = [a for a in active if a.prepare()]
            if want:
                t0 = time.perf_counter()
                for a, pred in zip(want, predictor(want), strict=True):  # type: ignore[misc]
                    a.set_prediction(*pred) if isinstance(pred, tuple) else a.set_prediction(pred)
                stats.predict_s += time.perf_counter() - t0
                stats.forward_passes += -(-len(want) // getattr(predictor, "batch_size", len(want)))
                stats.predicted_maps += len(want)
            for a in active:
                a.advance()
            active = [a for a in active if not a.done]
        for a in agents:
            records.append(a.result())
            if a.episode.index in keep:
                trajectories[a.episode.index] = Trace(a.trajectory(), a.explored.copy(), a.result())
    elapsed = time.perf_counter() - t_start
    stats.per_policy_s[policy.name] = stats.per_policy_s.get(policy.name, 0.0) + elapsed
    return records, trajectories


def run_policies(
    plans: Sequence, episodes: EpisodeList, policies: Sequence[Policy], sim_config,
    predictor: AgentPredictor | None = None, lockstep: int = _DEFAULTS.lockstep, keep: set[int] | None = None,
) -> tuple[list[EpisodeResult], dict[str, dict[int, Trace]], RunStats]:
    """Run all ``policies`` on the same ``episodes``; ``predictor`` (see `make_predictor`) steers semsight."""
    episodes.check_plans(plans)
    stats = RunStats()
    cache: dict[tuple, world.PlanMaps] = {}
    records: list[EpisodeResult] = []
    trajectories: dict[str, dict[int, Trace]] = {}
    for policy in policies:
        recs, trajs = run_policy(plans, episodes, policy, sim_config, predictor, lockstep, keep, stats, cache)
        records.extend(recs)
        trajectories[policy.name] = trajs
    total = sum(stats.per_policy_s.values())
    stats.simulate_s = total - stats.predict_s
    return records, trajectories, stats
