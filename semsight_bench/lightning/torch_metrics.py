"""torch helpers of `ForesightMetrics` (`lightning.foresight_metrics`), the unexplored-pixel metric.

Each helper computes a sum state (confusion matrices, calibration bins, P_q histograms) so that the
metric is correct under DDP and mergeable with ``Metric.merge_state``. Torch paths avoid weighted
``bincount``/``scatter_add`` on accelerators (non-deterministic there). SC moves the argmax maps to CPU
and uses :func:`semsight_bench.metrics.functional.structural_consistency`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor
from torchmetrics import Metric

from semsight_bench.metrics import functional as fn
from semsight_bench.semantics import ROOM_CLASSES

__all__ = ["boundary_mask_torch", "calibration_sums_torch", "per_sample_confusion_torch",
           "pq_histogram_torch", "target_logits_2d"]


# ----------------------------------------------------------------------------- torch helpers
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


def _valid_mask(explored: Tensor, mask: Tensor | None) -> Tensor:
    valid = ~explored.bool()
    return valid & mask.bool() if mask is not None else valid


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


def _sc_sums(pred: Tensor, labels: Tensor, kept: Sequence[Tensor], min_area: int,
             adjacency_px: int) -> list[float]:
    """For each mask of ``kept`` (B,H,W), the sum over the batch of per-sample SC of the completed map that
    keeps the ground truth there (`fn.structural_consistency`; CPU NumPy). Each sample's reference graph
    is built once for all the masks."""
    p = pred.detach().to("cpu", torch.uint8).numpy()
    g = labels.detach().to("cpu", torch.uint8).numpy()
    masks = [k.detach().to("cpu", torch.bool).numpy() for k in kept]
    scores = np.zeros((len(masks), len(g)), dtype=np.float64)
    for i in range(len(g)):
        reference = fn.edge_type_counts(g[i], min_area, adjacency_px)
        for j, m in enumerate(masks):
            scores[j, i] = fn.structural_consistency(p[i], g[i], m[i], min_area, adjacency_px, reference)
    return [float(np.sum(row)) for row in scores]


# ----------------------------------------------------------------------------- base class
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
