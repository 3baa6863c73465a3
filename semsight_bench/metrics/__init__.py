"""Evaluation metrics, protocol version 2 (DESIGN.md section 8): functional NumPy forms, torchmetrics
classes, and the key names (``inside/<metric>``, ``canvas/<metric>``, ``explored_pq_mean``)."""

from semsight_bench.metrics import functional
from semsight_bench.metrics.foresight import ForesightMetrics
from semsight_bench.metrics.keys import (
    PROTOCOL_VERSION,
    REGION_METRICS,
    REGIONS,
    flat_metric_name,
    metric_keys,
)
from semsight_bench.metrics.torch_metrics import (
    ConfusionMatrixMetric,
    StructuralConsistencyMetric,
    TargetCalibrationMetric,
)

__all__ = [
    "PROTOCOL_VERSION",
    "REGIONS",
    "REGION_METRICS",
    "ConfusionMatrixMetric",
    "ForesightMetrics",
    "StructuralConsistencyMetric",
    "TargetCalibrationMetric",
    "flat_metric_name",
    "functional",
    "metric_keys",
]
