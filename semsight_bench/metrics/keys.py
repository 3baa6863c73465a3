"""Names of the evaluation protocol version 3 (docs/metrics.md): regions, metric keys, CI keys, flat names.

``ForesightMetrics.compute()`` returns ``"<region>/<metric>"`` keys (plus ``explored_pq_mean`` and the
layout-bootstrap bounds ``"<region>/<metric>_ci_low"`` / ``_ci_high``), which Lightning logs as
``test/<region>/<metric>``; result files use the flat form ``<region>_<metric>`` (:func:`flat_metric_name`).
One list, so every consumer agrees on the names.
"""

from __future__ import annotations

from semsight_bench.errors import UserError
from semsight_bench.semantics import CLASS_NAMES, ROOM_CLASSES

__all__ = ["CI_METRICS", "CI_SUFFIXES", "EXPLORED_PQ_MEAN", "HEADLINE", "PROTOCOL_VERSION",
           "REGIONS", "REGION_METRICS", "ci_keys", "flat_metric_name", "metric_keys"]

#: Version of the evaluation protocol these names belong to (3: canvas headline, relaxed_dropped, layout CIs).
PROTOCOL_VERSION = 3

#: Evaluation regions, in the order of the metric's state axis: ``inside`` (unexplored and ground truth !=
#: outside, diagnostics) and ``canvas`` (every unexplored pixel, where the headline is scored).
REGIONS: tuple[str, ...] = ("inside", "canvas")

#: The headline key: room mIoU over every unexplored pixel (a room predicted on true outside counts against
#: a model there).
HEADLINE = "canvas/miou"

#: Metric names reported for every region, in this order.
REGION_METRICS: tuple[str, ...] = (
    "pa", "pa_relaxed", "relaxed_dropped", "fwiou", "fwiou_relaxed", "miou", "sc",
    *(f"{m}_{CLASS_NAMES[c]}" for c in ROOM_CLASSES for m in ("precision", "recall", "f1")),
    "pq_auc", "pq_ap", "pq_ece", "pq_brier",
)

#: Metrics of every region that get a 95% interval by bootstrap over layouts (computed from confusions).
CI_METRICS: tuple[str, ...] = ("pa", "pa_relaxed", "miou", *(f"f1_{CLASS_NAMES[c]}" for c in ROOM_CLASSES))
#: Suffixes of the lower and upper bound keys (``canvas/miou_ci_low``).
CI_SUFFIXES: tuple[str, str] = ("ci_low", "ci_high")

#: Region-free key: mean P_q over explored pixels (the target map should fade to 0 there).
EXPLORED_PQ_MEAN = "explored_pq_mean"


def ci_keys() -> list[str]:
    """The interval keys: ``<region>/<metric>_ci_low`` and ``_ci_high`` for each region and CI metric."""
    return [f"{r}/{m}_{s}" for r in REGIONS for m in CI_METRICS for s in CI_SUFFIXES]


def metric_keys() -> list[str]:
    """Every key of ``ForesightMetrics.compute()``: region metrics, ``explored_pq_mean``, CI bounds."""
    return [f"{r}/{m}" for r in REGIONS for m in REGION_METRICS] + [EXPLORED_PQ_MEAN] + ci_keys()


def flat_metric_name(key: str) -> str:
    """``"inside/pa"`` -> ``"inside_pa"`` (the result.json / results.csv column); flat keys pass through."""
    if not isinstance(key, str) or not key or key.startswith("/") or key.endswith("/") or "//" in key:
        raise UserError(f"metric key: expected '<region>/<metric>' or a flat name, got {key!r}")
    return key.replace("/", "_")
