"""Navigation metrics (DESIGN.md section 9): Steps, Success rate, SPL, Exploration Ratio, with 95% CIs.

Per episode i: ``steps_i`` = steps until the robot stands on a target cell (``max_steps`` on failure),
``S_i`` = success, ``spl_i = S_i * l_i / max(p_i, l_i)`` with ``l_i`` the geodesic shortest path (px)
from the start to the nearest target cell on the true map and ``p_i`` the length (px) of the path
taken, ``er_i`` = explored traversable cells / all traversable cells of the plan when the episode ends.
Summaries average over episodes (overall and per target class) with the intervals of `stats`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from semsight_bench import semantics as sem
from semsight_bench.navigation.stats import Interval, paired_difference, t_interval, wilson_interval

METRIC_KEYS = ("steps", "success", "spl", "exploration_ratio")


@dataclass(frozen=True)
class EpisodeResult:
    """What one policy did on one episode (one JSON record)."""

    episode: int
    policy: str
    target: int
    success: bool
    steps: int
    path_length_px: float
    shortest_path_px: float | None
    spl: float
    exploration_ratio: float
    seen_step: int | None  # first step at which a target cell was in the explored mask (None: never)
    predictions: int  # forward passes that produced this episode's P_q (semsight only)
    end_reason: str  # "success", "max_steps", "no_frontier", "stuck"

    def to_json(self) -> dict:
        d = asdict(self)
        d["target_name"] = sem.CLASS_NAMES[self.target]
        return d

    @classmethod
    def from_json(cls, d: dict) -> EpisodeResult:
        fields = {k: d[k] for k in cls.__dataclass_fields__}
        return cls(**fields)


def spl_value(success: bool, shortest_px: float | None, taken_px: float) -> float:
    """``S * l / max(p, l)``; 0 for a failure or when no shortest path exists."""
    if not success or shortest_px is None or not math.isfinite(shortest_px):
        return 0.0
    denom = max(float(taken_px), float(shortest_px))
    return 1.0 if denom <= 0.0 else float(shortest_px) / denom


def path_length(path: np.ndarray) -> float:
    """Euclidean length (px) of a (N,2) polyline of positions."""
    p = np.asarray(path, dtype=np.float64)
    if len(p) < 2:
        return 0.0
    return float(np.hypot(*np.diff(p, axis=0).T).sum())


def exploration_ratio(explored: np.ndarray, labels: np.ndarray) -> float:
    """Explored traversable cells / all traversable cells of the true map."""
    trav = sem.traversable_mask(labels)
    total = int(trav.sum())
    return float((explored & trav).sum()) / total if total else 0.0


def summarize(results: Sequence[EpisodeResult]) -> dict[str, Interval]:
    """Mean and 95% CI of each metric over ``results`` (t-interval clipped to the value range; Wilson for success)."""
    return {
        "steps": t_interval([r.steps for r in results], bounds=(0.0, math.inf)),
        "success": wilson_interval([r.success for r in results]),
        "spl": t_interval([r.spl for r in results], bounds=(0.0, 1.0)),
        "exploration_ratio": t_interval([r.exploration_ratio for r in results], bounds=(0.0, 1.0)),
    }


def group_by_policy(results: Iterable[EpisodeResult]) -> dict[str, list[EpisodeResult]]:
    """Results per policy, each sorted by episode index (so policies align episode by episode)."""
    out: dict[str, list[EpisodeResult]] = {}
    for r in results:
        out.setdefault(r.policy, []).append(r)
    return {k: sorted(v, key=lambda r: r.episode) for k, v in out.items()}


def summary_table(results: Iterable[EpisodeResult], baseline: str = "frontier") -> dict:
    """JSON-ready summary: per policy overall and per target class, plus paired Steps/SPL differences vs ``baseline``."""
    by_policy = group_by_policy(results)
    summary: dict = {"policies": {}, "paired_vs_" + baseline: {}}
    for policy, rs in by_policy.items():
        per_class = {}
        for cls in sorted({r.target for r in rs}):
            sub = [r for r in rs if r.target == cls]
            per_class[sem.CLASS_NAMES[cls]] = {k: v.to_json() for k, v in summarize(sub).items()}
        summary["policies"][policy] = {
            "overall": {k: v.to_json() for k, v in summarize(rs).items()},
            "per_class": per_class,
        }
    base = by_policy.get(baseline)
    if base is not None:
        base_by_ep = {r.episode: r for r in base}
        for policy, rs in by_policy.items():
            if policy == baseline:
                continue
            common = [r for r in rs if r.episode in base_by_ep]
            summary["paired_vs_" + baseline][policy] = {
                "steps_difference": paired_difference([r.steps for r in common], [base_by_ep[r.episode].steps for r in common]).to_json(),
                "spl_difference": paired_difference([r.spl for r in common], [base_by_ep[r.episode].spl for r in common]).to_json(),
            }
    return summary


def _fmt(iv: dict, pct: bool = False) -> str:
    """'mean [low, high]' (percent for proportions); just the mean when no interval exists."""
    scale = 100.0 if pct else 1.0
    mean = iv["mean"] * scale
    if iv["low"] is None:
        return f"{mean:.1f}"
    return f"{mean:.1f} [{iv['low'] * scale:.1f},{iv['high'] * scale:.1f}]"


def format_table(summary: dict, per_class: bool = True, baseline: str = "frontier") -> str:
    """Plain-text table of a `summary_table` result: mean [95% CI low, high]."""
    head = f"{'policy':<10} {'class':<12} {'n':>4} {'Steps':>19} {'Success %':>19} {'SPL %':>19} {'ExplRatio %':>19}"
    lines = [head, "-" * len(head)]
    for policy, entry in summary["policies"].items():
        rows = [("all", entry["overall"])]
        if per_class:
            rows += list(entry["per_class"].items())
        for name, m in rows:
            lines.append(
                f"{policy:<10} {name:<12} {m['steps']['n']:>4} {_fmt(m['steps']):>19} {_fmt(m['success'], True):>19} "
                f"{_fmt(m['spl'], True):>19} {_fmt(m['exploration_ratio'], True):>19}"
            )
    paired = summary.get("paired_vs_" + baseline, {})
    for policy, d in paired.items():
        s = d["steps_difference"]
        ci = "" if s["low"] is None else f" (95% CI {s['low']:.1f} .. {s['high']:.1f})"
        lines.append(f"{policy} - {baseline}: mean Steps difference {s['mean']:+.1f}{ci} over {s['n']} paired episodes")
    lines.append("[95% CI]: t-interval of the mean, clipped to the value range (Steps, SPL, ExplRatio, paired "
                 "differences); Wilson score (Success).")
    return "\n".join(lines)
