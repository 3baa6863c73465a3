"""torch helpers and single-purpose torchmetrics classes for the unexplored-pixel metrics.

The protocol-v3 umbrella metric (both regions, layout-bootstrap intervals) is
``semsight_bench.lightning.foresight_metrics.ForesightMetrics``; it reuses the helpers here. The
component classes below score the pixels they are given (unexplored, optionally restricted by
``mask``: pass ``labels != outside`` for the ``inside`` region).

Every state of these classes is reduced by sum, so the metrics are correct under DDP (and mergeable
with ``Metric.merge_state``): confusion matrices (int64), SC sum/count, calibration bin sums. Torch
paths avoid weighted ``bincount``/``scatter_add`` on accelerators (non-deterministic there). SC
moves the argmax maps to CPU and uses :func:`semsight_bench.metrics.functional.structural_consistency`.
Final values are derived from the summed states with the functional NumPy forms. Sum states of
probabilities are float64 (not supported on Apple MPS).
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor
from torchmetrics import Metric

from semsight_bench.metrics import functional as fn
from semsight_bench.semantics import NUM_CLASSES, ROOM_CLASSES

__all__ = ["ConfusionMatrixMetric", "StructuralConsistencyMetric", "TargetCalibrationMetric",
           "boundary_mask_torch", "calibration_sums_torch", "confusion_matrix_torch",
           "per_sample_confusion_torch", "pq_histogram_torch"]


# ----------------------------------------------------------------------------- torch helpers
def _check_maps(labels: Tensor, explored: Tensor, mask: Tensor | None) -> None:
    if labels.ndim != 3:
        raise ValueError(f"labels must be (B,H,W), got shape {tuple(labels.shape)}")
    if explored.shape != labels.shape:
        raise ValueError(
            f"explored shape {tuple(explored.shape)} does not match labels {tuple(labels.shape)}"
        )
    if mask is not None and mask.shape != labels.shape:
        raise ValueError(f"mask shape {tuple(mask.shape)} does not match labels {tuple(labels.shape)}")


def _argmax_channels(logits: Tensor) -> Tensor:
    """argmax over dim 1 (first maximum wins, as ``torch.argmax``); a channel loop on CPU, where
    ``torch.argmax`` over a strided channel axis is several times slower."""
    if logits.device.type != "cpu":
        return logits.argmax(dim=1)
    best = logits[:, 0].clone()
    idx = torch.zeros(best.shape, dtype=torch.int64)
    for c in range(1, logits.shape[1]):
        better = logits[:, c] > best
        best = torch.where(better, logits[:, c], best)
        idx.masked_fill_(better, c)
    return idx


def _pred_labels(pred: Tensor, labels: Tensor, num_classes: int) -> Tensor:
    """Accept (B,C,H,W) logits (argmax over C) or (B,H,W) class maps; returns (B,H,W) int64."""
    if pred.ndim == 4:
        if pred.shape[1] != num_classes:
            raise ValueError(f"global logits must have {num_classes} channels, got {pred.shape[1]}")
        pred = _argmax_channels(pred)
    if pred.shape != labels.shape:
        raise ValueError(f"prediction shape {tuple(pred.shape)} does not match labels {tuple(labels.shape)}")
    return pred.long()


def _valid_mask(explored: Tensor, mask: Tensor | None) -> Tensor:
    valid = ~explored.bool()
    return valid & mask.bool() if mask is not None else valid


def _check_values(labels: Tensor, num_classes: int) -> None:
    if labels.numel() and (int(labels.min()) < 0 or int(labels.max()) >= num_classes):
        raise ValueError(f"labels must hold class codes 0-{num_classes - 1}")


def boundary_mask_torch(labels: Tensor, tolerance: int, use_pool: bool | None = None) -> Tensor:
    """Torch twin of :func:`functional.boundary_mask` for (B,H,W): max-pool != min-pool in the window.

    ``use_pool`` (default: on any non-CPU device) uses ``max_pool2d`` on the labels' device;
    otherwise the OpenCV filters of ``functional`` run (much faster than CPU ``max_pool2d``).
    """
    if tolerance <= 0:
        return torch.zeros_like(labels, dtype=torch.bool)
    if use_pool is None:
        use_pool = labels.device.type != "cpu"
    if not use_pool:
        return torch.from_numpy(fn.boundary_mask(labels.to(torch.uint8).numpy(), tolerance))
    x = labels.to(torch.float32).unsqueeze(1)
    k = 2 * tolerance + 1
    # max_pool2d pads with -inf, so out-of-image pixels never count as a different class.
    hi = F.max_pool2d(x, k, stride=1, padding=tolerance)
    lo = -F.max_pool2d(-x, k, stride=1, padding=tolerance)
    return (hi != lo).squeeze(1)


def confusion_matrix_torch(pred: Tensor, labels: Tensor, valid: Tensor, num_classes: int) -> Tensor:
    """(C,C) int64 ``cm[gt, pred]`` over ``valid`` pixels (unweighted bincount: deterministic)."""
    code = labels.long() * num_classes + pred.long()
    code = torch.where(valid, code, torch.full_like(code, num_classes * num_classes))
    counts = torch.bincount(code.reshape(-1), minlength=num_classes * num_classes + 1)
    return counts[: num_classes * num_classes].reshape(num_classes, num_classes)


def per_sample_confusion_torch(pred: Tensor, labels: Tensor, valid: Tensor, num_classes: int) -> Tensor:
    """(B,C,C) int64 ``cm[b, gt, pred]`` of each sample over its ``valid`` pixels (one plain bincount)."""
    b = labels.shape[0]
    cc = num_classes * num_classes
    sample = torch.arange(b, device=labels.device).view(-1, 1, 1) * cc
    code = sample + labels.long() * num_classes + pred.long()
    code = torch.where(valid, code, torch.full_like(code, b * cc))
    counts = torch.bincount(code.reshape(-1), minlength=b * cc + 1)
    return counts[: b * cc].reshape(b, num_classes, num_classes)


def calibration_sums_torch(
    prob: Tensor, target: Tensor, valid: Tensor, bins: int, per_bin_loop: bool | None = None
) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """Per-bin count (int64), sum p, sum y (float64) and the Brier sum (float64) over ``valid``.

    ``per_bin_loop`` (default: on any non-CPU device) sums each bin with a masked reduction
    instead of a weighted ``bincount``, which is non-deterministic on accelerators.
    """
    if per_bin_loop is None:
        per_bin_loop = prob.device.type != "cpu"
    if not per_bin_loop:  # CPU: drop the invalid pixels first (cheap there, saves most of the work)
        prob, target = prob[valid], target[valid]
        valid = torch.ones_like(prob, dtype=torch.bool)
    p = prob.to(torch.float32)
    y = target.to(torch.float32)
    idx = torch.clamp(torch.floor(p.double() * bins).long(), 0, bins - 1)  # as functional (float64)
    idx = torch.where(valid, idx, torch.full_like(idx, bins))  # bin ``bins`` collects invalid pixels
    flat = idx.reshape(-1)
    count = torch.bincount(flat, minlength=bins + 1)[:bins]
    if not per_bin_loop:
        sum_p = torch.bincount(flat, weights=p.reshape(-1).double(), minlength=bins + 1)[:bins]
        sum_y = torch.bincount(flat, weights=y.reshape(-1).double(), minlength=bins + 1)[:bins]
    else:
        sum_p = torch.stack([torch.where(idx == b, p, 0.0).sum(dtype=torch.float64) for b in range(bins)])
        sum_y = torch.stack([torch.where(idx == b, y, 0.0).sum(dtype=torch.float64) for b in range(bins)])
    brier = torch.where(valid, (p - y) ** 2, 0.0).sum(dtype=torch.float64)
    return count, sum_p, sum_y, brier


def pq_histogram_torch(
    target_logits: Tensor, target: Tensor, query: Tensor, valid: Tensor, bins: int, logit_range: float
) -> Tensor:
    """(6, 2, bins) int64 counts of the target-logit bin per query class and label over ``valid``
    (:func:`functional.pq_histogram`; an unweighted ``bincount``, deterministic on accelerators)."""
    x = torch.nan_to_num(target_logits.to(torch.float32).double(), nan=-logit_range)
    idx = torch.floor((x.clamp(-logit_range, logit_range) + logit_range)
                      * (bins / (2.0 * logit_range))).long()
    idx = idx.clamp(0, bins - 1)
    code = (query.long().view(-1, 1, 1) * 2 + target.long()) * bins + idx
    n = len(ROOM_CLASSES) * 2 * bins
    code = torch.where(valid, code, torch.full_like(code, n))
    return torch.bincount(code.reshape(-1), minlength=n + 1)[:n].reshape(len(ROOM_CLASSES), 2, bins)


def target_logits_2d(target_logits: Tensor, labels: Tensor) -> Tensor:
    """(B,H,W) target logits from (B,1,H,W) or (B,H,W), checked against the labels' shape."""
    if target_logits.ndim == 4:
        if target_logits.shape[1] != 1:
            raise ValueError(f"target logits must be (B,1,H,W) or (B,H,W), got {tuple(target_logits.shape)}")
        target_logits = target_logits[:, 0]
    if target_logits.shape != labels.shape:
        raise ValueError(
            f"target logits shape {tuple(target_logits.shape)} does not match labels {tuple(labels.shape)}"
        )
    return target_logits


def _target_inputs(target_logits: Tensor, labels: Tensor, query: Tensor) -> tuple[Tensor, Tensor]:
    target_logits = target_logits_2d(target_logits, labels)
    query = query.reshape(-1).to(labels.device)
    if query.numel() != labels.shape[0]:
        raise ValueError(f"query must have one entry per sample ({labels.shape[0]}), got {query.numel()}")
    prob = torch.sigmoid(target_logits.to(torch.float32))
    target = labels.long() == query.long().view(-1, 1, 1)
    return prob, target


def _sc_sum(pred: Tensor, labels: Tensor, explored: Tensor, min_area: int, adjacency_px: int) -> float:
    """Sum of per-sample SC over the batch (CPU NumPy, on the completed maps)."""
    p = pred.detach().to("cpu", torch.uint8).numpy()
    g = labels.detach().to("cpu", torch.uint8).numpy()
    e = explored.detach().to("cpu", torch.bool).numpy()
    return float(np.sum(fn.structural_consistency(p, g, e, min_area, adjacency_px)))


def _as_tensor(value: float, like: Tensor) -> Tensor:
    return torch.tensor(value, dtype=torch.float32, device=like.device)


def _pixel_results(cm: Tensor, cm_relaxed: Tensor | None, classes=ROOM_CLASSES) -> dict[str, Tensor]:
    cm_np = cm.detach().cpu().numpy()
    out = {"pa": fn.pixel_accuracy(cm_np), "fwiou": fn.fwiou(cm_np)}
    if cm_relaxed is not None:
        rel = cm_relaxed.detach().cpu().numpy()
        out["pa_relaxed"] = fn.pixel_accuracy(rel)
        out["fwiou_relaxed"] = fn.fwiou(rel)
    out.update(fn.per_class_scores(cm_np, classes))
    return {k: _as_tensor(v, cm) for k, v in out.items()}


# ----------------------------------------------------------------------------- metrics
class _FixedDtypeMetric(Metric):
    """Metric whose states keep the dtype they were declared with.

    torchmetrics already ignores ``.half()``/``.float()``, but ``module.to(torch.bfloat16)``
    (e.g. Lightning's "bf16-true"/"16-true" precision) would cast the float64 sum states and
    ruin the accumulation; this restores the declared dtypes (``set_dtype`` still works).
    """

    def add_state(self, name: str, default, *args, **kwargs) -> None:  # type: ignore[override]
        super().add_state(name, default, *args, **kwargs)
        if isinstance(default, Tensor):  # list states hold int64 tensors, which module casts leave alone
            self.__dict__.setdefault("_declared_dtypes", {})[name] = default.dtype

    def _apply(self, fn, exclude_state=""):  # type: ignore[override]
        this = super()._apply(fn, exclude_state)
        if not this._dtype_convert:
            for name, dtype in this.__dict__.get("_declared_dtypes", {}).items():
                if this._defaults[name].dtype != dtype:
                    this._defaults[name] = this._defaults[name].to(dtype)
                    setattr(this, name, getattr(this, name).to(dtype))
        return this


class ConfusionMatrixMetric(_FixedDtypeMetric):
    """Unexplored-pixel confusion matrices, strict and relaxed; computes PA, FWIoU and per-class P/R/F1."""

    is_differentiable = False
    higher_is_better = True
    full_state_update = False

    def __init__(
        self, num_classes: int = NUM_CLASSES, tolerance: int = 2, validate_args: bool = True, **kwargs
    ):
        super().__init__(**kwargs)
        if tolerance < 0:
            raise ValueError(f"tolerance must be >= 0, got {tolerance}")
        self.num_classes = num_classes
        self.tolerance = tolerance
        self.validate_args = validate_args
        zeros = torch.zeros(num_classes, num_classes, dtype=torch.int64)
        self.add_state("cm", default=zeros.clone(), dist_reduce_fx="sum")
        self.add_state("cm_relaxed", default=zeros.clone(), dist_reduce_fx="sum")

    def update(self, pred: Tensor, labels: Tensor, explored: Tensor, mask: Tensor | None = None) -> None:
        """pred: (B,C,H,W) logits or (B,H,W) classes; labels (B,H,W); explored (B,H,W); optional mask."""
        _check_maps(labels, explored, mask)
        labels = labels.to(self.cm.device).long()
        pred = _pred_labels(pred.to(self.cm.device), labels, self.num_classes)
        if self.validate_args:
            _check_values(labels, self.num_classes)
            _check_values(pred, self.num_classes)
        valid = _valid_mask(explored.to(labels.device), None if mask is None else mask.to(labels.device))
        self.cm += confusion_matrix_torch(pred, labels, valid, self.num_classes)
        relaxed = valid & ~boundary_mask_torch(labels, self.tolerance)
        self.cm_relaxed += confusion_matrix_torch(pred, labels, relaxed, self.num_classes)

    def compute(self) -> dict[str, Tensor]:
        """pa, fwiou, pa_relaxed, fwiou_relaxed, precision_/recall_/f1_<room class>."""
        return _pixel_results(self.cm, self.cm_relaxed)


class StructuralConsistencyMetric(_FixedDtypeMetric):
    """Mean per-sample SC (typed room-adjacency multiset Jaccard) of the completed maps."""

    is_differentiable = False
    higher_is_better = True
    full_state_update = False

    def __init__(self, min_area: int = 16, adjacency_px: int = 4, num_classes: int = NUM_CLASSES, **kwargs):
        super().__init__(**kwargs)
        if min_area < 1 or adjacency_px < 0:
            raise ValueError(f"need min_area >= 1 and adjacency_px >= 0, got {min_area}, {adjacency_px}")
        self.min_area = min_area
        self.adjacency_px = adjacency_px
        self.num_classes = num_classes
        self.add_state("sc_sum", default=torch.tensor(0.0, dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("sc_count", default=torch.tensor(0, dtype=torch.int64), dist_reduce_fx="sum")

    def update(self, pred: Tensor, labels: Tensor, explored: Tensor) -> None:
        """pred: (B,C,H,W) logits or (B,H,W) classes; labels (B,H,W); explored (B,H,W)."""
        _check_maps(labels, explored, None)
        pred = _pred_labels(pred, labels.to(pred.device), self.num_classes)
        self.sc_sum += _sc_sum(pred, labels, explored, self.min_area, self.adjacency_px)
        self.sc_count += labels.shape[0]

    def compute(self) -> Tensor:
        """Mean SC over all samples seen (NaN before any update)."""
        n = int(self.sc_count)
        return _as_tensor(float(self.sc_sum) / n if n else float("nan"), self.sc_sum)


class TargetCalibrationMetric(_FixedDtypeMetric):
    """Binary ECE (equal-width bins) and Brier score of sigmoid(target logits) on unexplored pixels."""

    is_differentiable = False
    higher_is_better = False
    full_state_update = False

    def __init__(self, bins: int = 15, **kwargs):
        super().__init__(**kwargs)
        if bins < 1:
            raise ValueError(f"bins must be >= 1, got {bins}")
        self.bins = bins
        self.add_state("bin_count", default=torch.zeros(bins, dtype=torch.int64), dist_reduce_fx="sum")
        self.add_state("bin_prob", default=torch.zeros(bins, dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("bin_target", default=torch.zeros(bins, dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("brier_sum", default=torch.tensor(0.0, dtype=torch.float64), dist_reduce_fx="sum")

    def update(self, target_logits: Tensor, labels: Tensor, explored: Tensor, query: Tensor,
               mask: Tensor | None = None) -> None:
        """target_logits (B,1,H,W) or (B,H,W); labels (B,H,W); explored (B,H,W); query (B,); optional mask."""
        _check_maps(labels, explored, mask)
        dev = self.bin_count.device
        labels = labels.to(dev)
        prob, target = _target_inputs(target_logits.to(dev), labels, query.to(dev))
        valid = _valid_mask(explored.to(dev), None if mask is None else mask.to(dev))
        count, sum_p, sum_y, brier = calibration_sums_torch(prob, target, valid, self.bins)
        self.bin_count += count
        self.bin_prob += sum_p
        self.bin_target += sum_y
        self.brier_sum += brier

    def compute(self) -> dict[str, Tensor]:
        """ece, brier (NaN before any evaluated pixel)."""
        count = self.bin_count.detach().cpu().numpy()
        ece = fn.calibration_from_bins(count, self.bin_prob.cpu().numpy(), self.bin_target.cpu().numpy())
        n = int(count.sum())
        brier = float(self.brier_sum) / n if n else float("nan")
        return {"ece": _as_tensor(ece, self.bin_prob), "brier": _as_tensor(brier, self.bin_prob)}
