"""The Lightning layer inside ``semsight_bench``: the torchmetrics class that accumulates the metrics
over a split (`foresight_metrics`, its torch helpers in `torch_metrics`), the navigation callback
(`navigation_callback`) and checkpoint loading (`checkpoint`). Modules here may import Lightning,
torchmetrics, ``predictors`` and ``datamodules``; the engine below them may not (import-linter checks it)."""
