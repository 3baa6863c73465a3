"""Unexplored-region metrics (DESIGN.md section 8): functional NumPy forms and torchmetrics classes."""

from semsight_bench.metrics import functional
from semsight_bench.metrics.torch_metrics import (
    ConfusionMatrixMetric,
    ForesightMetrics,
    StructuralConsistencyMetric,
    TargetCalibrationMetric,
)

__all__ = [
    "ConfusionMatrixMetric",
    "ForesightMetrics",
    "StructuralConsistencyMetric",
    "TargetCalibrationMetric",
    "functional",
]
