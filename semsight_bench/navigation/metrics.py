"""Navigation metrics, protocol v2 (docs/navigation.md), per episode and summarised with 95% CIs.

Per episode i (failures count ``max_steps``):
- ``steps`` (the headline): first step at which a cell of class q is in the explored mask;
- ``steps_to_reach``: first step standing on a class-q cell (v1's Steps); discovery <= reach;
- ``success``: discovered and reached within ``max_steps``;
- ``spl`` = S_i * l_i / max(p_i, l_i), l_i = ``shortest_path_px`` (geodesic start -> nearest q cell,
  true map with clearance), p_i = ``path_length_px`` (positions visited until reached or the end);
- ``exploration_ratio``: explored pixels inside the building (labels != outside) / inside pixels,
  at discovery (at the end when never discovered); ``exploration_ratio_canvas``: explored pixels /
  canvas pixels at the same moment; ``exploration_ratio_end``: v1's explored traversable /
  traversable pixels when the episode ends.
Summaries: means overall and per target class, and paired differences against the baseline policy
(frontier) for every metric, each with a 95% interval by bootstrap over LAYOUTS
(`semsight_bench.metrics.bootstrap.cluster_mean_interval`): the episodes of one layout are resampled
together, since episodes drawn on one floorplan are not independent. These are the reported intervals
(method ``layout-bootstrap``; ``n`` = episodes); without a layout map each episode is its own cluster
(``episode-bootstrap``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from semsight_bench import semantics as sem
from semsight_bench.metrics import bootstrap

#: The summarised metrics, in summary order (each a mean over episodes; success's is the success rate).
METRIC_KEYS = ("steps", "steps_to_reach", "success", "spl", "exploration_ratio", "exploration_ratio_canvas",
               "exploration_ratio_end", "path_length_px")
#: Interval methods: clusters are layouts, or (without a layout map) single episodes.
LAYOUT_METHOD, EPISODE_METHOD = "layout-bootstrap", "episode-bootstrap"


@dataclass(frozen=True)
class Interval:
    """A point estimate with its two-sided confidence interval (bounds None when undefined)."""

    mean: float
    low: float | None
    high: float | None
    n: int
    method: str

    def to_json(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class EpisodeResult:
    """What one policy did on one episode: one JSON record (docs/navigation.md's keys, plus diagnostics)."""

    episode: int
    policy: str
    target: int
    steps: int
    steps_to_reach: int
    success: bool
    spl: float
    path_length_px: float
    shortest_path_px: float | None
    exploration_ratio: float
    exploration_ratio_canvas: float
    exploration_ratio_end: float
    discovered: bool
    predictions: int  # P_q maps this episode's policy received (semsight only)
    end_reason: str  # "success", "max_steps", "no_goal"

    def to_json(self) -> dict:
        d = asdict(self)
        d["target_name"] = sem.CLASS_NAMES[self.target]
        return d

    @classmethod
    def from_json(cls, d: dict) -> EpisodeResult:
        return cls(**{k: d[k] for k in cls.__dataclass_fields__})


def spl_value(success: bool, shortest_px: float | None, taken_px: float) -> float:
    """``S * l / max(p, l)``; 0 for a failure or when no shortest path exists."""
    if not success or shortest_px is None or not math.isfinite(shortest_px):
        return 0.0
    denom = max(float(taken_px), float(shortest_px))
    return 1.0 if denom <= 0.0 else float(shortest_px) / denom


def inside_ratio(explored: np.ndarray, inside: np.ndarray) -> float:
    """Explored cells inside the building / cells inside the building."""
    total = int(inside.sum())
    return float((explored & inside).sum()) / total if total else 0.0


def exploration_ratio(explored: np.ndarray, labels: np.ndarray) -> float:
    """v1 ratio: explored traversable cells / all traversable cells of the true map."""
    return inside_ratio(explored, sem.traversable_mask(labels))


def _interval(values: Sequence[float], episodes: Sequence[int], layout_of: Mapping[int, int] | None,
              draws: int, seed: int, paired: bool = False) -> Interval:
    """Mean of ``values`` with its 95% bootstrap interval over the layouts of ``episodes``."""
    clusters = bootstrap.clusters_of(list(episodes), layout_of)
    mean, low, high, _ = bootstrap.cluster_mean_interval(values, clusters, draws, seed)
    method = LAYOUT_METHOD if layout_of is not None else EPISODE_METHOD
    return Interval(mean, low, high, len(values), ("paired-" if paired else "") + method)


def summarize(results: Sequence[EpisodeResult], layout_of: Mapping[int, int] | None = None,
              draws: int = bootstrap.DRAWS, seed: int = bootstrap.SEED) -> dict[str, Interval]:
    """Mean and 95% CI of each metric over ``results``; ``layout_of`` maps an episode index to its layout
    (the episode list's ``layout_index``) so that a layout's episodes are resampled together."""
    eps = [r.episode for r in results]
    return {k: _interval([float(getattr(r, k)) for r in results], eps, layout_of, draws, seed)
            for k in METRIC_KEYS}


def group_by_policy(results: Iterable[EpisodeResult]) -> dict[str, list[EpisodeResult]]:
    """Results per policy, each sorted by episode index (so policies align episode by episode)."""
    out: dict[str, list[EpisodeResult]] = {}
    for r in results:
        out.setdefault(r.policy, []).append(r)
    return {k: sorted(v, key=lambda r: r.episode) for k, v in out.items()}


def paired_vs(rs: Sequence[EpisodeResult], base: Sequence[EpisodeResult],
              layout_of: Mapping[int, int] | None = None, draws: int = bootstrap.DRAWS,
              seed: int = bootstrap.SEED) -> dict[str, dict]:
    """``<metric>_difference``: paired mean of (policy - baseline) over the episodes both ran, with the
    interval by bootstrap over layouts (an episode's pair stays together, and so do a layout's episodes)."""
    base_by_ep = {r.episode: r for r in base}
    common = [r for r in rs if r.episode in base_by_ep]
    eps = [r.episode for r in common]
    out = {}
    for k in METRIC_KEYS:
        diffs = [float(getattr(r, k)) - float(getattr(base_by_ep[r.episode], k)) for r in common]
        out[f"{k}_difference"] = _interval(diffs, eps, layout_of, draws, seed, paired=True).to_json()
    return out


def summary_table(results: Iterable[EpisodeResult], baseline: str = "frontier",
                  layout_of: Mapping[int, int] | None = None, draws: int = bootstrap.DRAWS,
                  seed: int = bootstrap.SEED) -> dict:
    """JSON-ready summary: per policy overall and per target class, plus paired differences vs ``baseline``;
    intervals by bootstrap over layouts when ``layout_of`` (episode index -> layout index) is given."""
    by_policy = group_by_policy(results)
    episodes = {r.episode for rs in by_policy.values() for r in rs}
    layouts = None if layout_of is None else len(set(bootstrap.clusters_of(sorted(episodes), layout_of)))
    summary: dict = {"protocol": 2, "interval": {
        "method": LAYOUT_METHOD if layout_of is not None else EPISODE_METHOD, "draws": int(draws),
        "seed": int(seed), "confidence": bootstrap.CONFIDENCE, "layouts": layouts},
        "policies": {}, "paired_vs_" + baseline: {}}
    for policy, rs in by_policy.items():
        per_class = {}
        for cls in sorted({r.target for r in rs}):
            sub = [r for r in rs if r.target == cls]
            per_class[sem.CLASS_NAMES[cls]] = {k: v.to_json() for k, v in summarize(sub, layout_of, draws,
                                                                                     seed).items()}
        summary["policies"][policy] = {
            "overall": {k: v.to_json() for k, v in summarize(rs, layout_of, draws, seed).items()},
            "per_class": per_class,
        }
    base = by_policy.get(baseline)
    if base is not None:
        for policy, rs in by_policy.items():
            if policy != baseline:
                summary["paired_vs_" + baseline][policy] = paired_vs(rs, base, layout_of, draws, seed)
    return summary


def _fmt(iv: dict, pct: bool = False) -> str:
    """'mean [low,high]' (percent for proportions); just the mean when no interval exists."""
    scale = 100.0 if pct else 1.0
    mean = iv["mean"] * scale
    if iv["low"] is None:
        return f"{mean:.1f}"
    return f"{mean:.1f} [{iv['low'] * scale:.1f},{iv['high'] * scale:.1f}]"


COLUMNS = (("Steps", "steps", False), ("Reach", "steps_to_reach", False), ("Success %", "success", True),
           ("SPL %", "spl", True), ("ER in %", "exploration_ratio", True),
           ("ER canvas %", "exploration_ratio_canvas", True))


def format_table(summary: dict, per_class: bool = True, baseline: str = "frontier") -> str:
    """Plain-text table of a `summary_table` result: mean [95% CI low, high]."""
    head = f"{'policy':<10} {'class':<12} {'n':>4} " + " ".join(f"{c[0]:>18}" for c in COLUMNS)
    lines = [head, "-" * len(head)]
    for policy, entry in summary["policies"].items():
        rows = [("all", entry["overall"])]
        if per_class:
            rows += list(entry["per_class"].items())
        for name, m in rows:
            cells = " ".join(f"{_fmt(m[key], pct):>18}" for _, key, pct in COLUMNS)
            lines.append(f"{policy:<10} {name:<12} {m['steps']['n']:>4} {cells}")
    for policy, d in summary.get("paired_vs_" + baseline, {}).items():
        parts = []
        for label, key in (("Steps", "steps"), ("Reach", "steps_to_reach"), ("SPL", "spl")):
            s, digits = d[f"{key}_difference"], 3 if key == "spl" else 1
            ci = "" if s["low"] is None else f" [{s['low']:+.{digits}f},{s['high']:+.{digits}f}]"
            parts.append(f"{label} {s['mean']:+.{digits}f}{ci}")
        lines.append(f"{policy} - {baseline} (paired, {d['steps_difference']['n']} episodes): "
                     + "; ".join(parts))
    method = (summary.get("interval") or {}).get("method", LAYOUT_METHOD)
    over = "layouts (a layout's episodes together)" if method == LAYOUT_METHOD else "episodes"
    lines.append("Steps = steps to discover the target (headline), Reach = steps to stand on it; ER = "
                 "exploration ratio at discovery (inside the building / whole canvas). [95% CI]: bootstrap "
                 f"over {over}.")
    return "\n".join(lines)
