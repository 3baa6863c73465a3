"""Evaluation metrics (docs/metrics.md): the functional NumPy forms, the layout bootstrap and the key names
(``canvas/<metric>``, ``inside/<metric>``, ``explored_pq_mean``, ``<region>/<metric>_ci_low``). The
torchmetrics class that accumulates them over a split is in the Lightning layer,
`semsight_bench.lightning.foresight_metrics.ForesightMetrics`."""

from semsight_bench.metrics import bootstrap, functional
from semsight_bench.metrics.keys import (
    CI_METRICS,
    HEADLINE,
    PROTOCOL_VERSION,
    REGION_METRICS,
    REGIONS,
    ci_keys,
    flat_metric_name,
    metric_keys,
)

__all__ = ["CI_METRICS", "HEADLINE", "PROTOCOL_VERSION", "REGIONS", "REGION_METRICS", "bootstrap", "ci_keys",
           "flat_metric_name", "functional", "metric_keys"]
