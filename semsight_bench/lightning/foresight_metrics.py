"""``ForesightMetrics``: every protocol-v3 metric (docs/metrics.md) of both regions in one Metric.

Regions (``keys.REGIONS``): ``canvas`` = every unexplored pixel (the headline, ``canvas/miou`` and the
``canvas/f1_<class>``: a room predicted on true outside is a false positive there) and ``inside`` =
unexplored pixels whose ground truth is not ``outside`` (diagnostics; ``inside/pa_relaxed`` is the figure
compared with the paper, always reported with ``inside/relaxed_dropped``). The sum states carry a leading
region axis (0 inside, 1 canvas), so DDP and ``merge_state`` are exact: confusion matrices, calibration
bin sums, Brier sums, P_q logit histograms per query and label (for ROC-AUC / AP), SC sums, and the P_q
sum over explored pixels. On CPU one compiled pass (``_pixel_kernels``) fills the pixel states;
elsewhere torch ops on the inputs' device do.

Uncertainty: given the samples' layout index (``update(..., layout=...)``), the metric also keeps each
layout's strict and relaxed confusions of both regions (summed over that layout's frames; a list state
concatenated across processes), and ``compute()`` adds 95% intervals by bootstrap over layouts
(`semsight_bench.metrics.bootstrap`) for ``keys.CI_METRICS``. Without layouts those bounds are NaN.

SC is a whole-map score, so each region gets its own completed map: ``canvas/sc`` is the v1 SC
(observed labels where explored, the prediction at every other pixel); ``inside/sc`` puts the
prediction only at the inside pixels (ground truth elsewhere, i.e. observed labels where explored and
``outside`` where the building is not), so, like every ``inside`` score, it depends only on the
predictions at the inside pixels.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor
from torchmetrics.utilities.data import dim_zero_cat

from semsight_bench.errors import UserError
from semsight_bench.lightning.torch_metrics import (
    _argmax_channels,
    _FixedDtypeMetric,
    _sc_sums,
    _valid_mask,
    boundary_mask_torch,
    calibration_sums_torch,
    per_sample_confusion_torch,
    pq_histogram_torch,
    target_logits_2d,
)
from semsight_bench.metrics import bootstrap
from semsight_bench.metrics import functional as fn
from semsight_bench.metrics._pixel_kernels import fused_region_pass
from semsight_bench.metrics.keys import CI_METRICS, CI_SUFFIXES, EXPLORED_PQ_MEAN, REGIONS, metric_keys
from semsight_bench.semantics import NUM_CLASSES, NUM_ROOM_CLASSES, OUTSIDE

__all__ = ["ForesightMetrics", "region_results"]

#: Per-layout list rows before they are merged into one row per layout (bounds the list's length).
_COMPACT_EVERY = 256


def region_results(cm: np.ndarray, cm_relaxed: np.ndarray, sc_mean: float,
                   cal: tuple[np.ndarray, np.ndarray, np.ndarray], brier_sum: float,
                   hist: np.ndarray) -> dict[str, float]:
    """The ``keys.REGION_METRICS`` values of one region from its summed states (NaN where empty)."""
    count = cal[0]
    n = int(np.sum(count))
    auc, ap = fn.pq_ranking_scores(hist)
    return {"pa": fn.pixel_accuracy(cm), "pa_relaxed": fn.pixel_accuracy(cm_relaxed),
            "relaxed_dropped": fn.relaxed_dropped(cm, cm_relaxed), "fwiou": fn.fwiou(cm),
            "fwiou_relaxed": fn.fwiou(cm_relaxed), "miou": fn.mean_iou(cm), "sc": sc_mean,
            **fn.per_class_scores(cm), "pq_auc": auc, "pq_ap": ap, "pq_ece": fn.calibration_from_bins(*cal),
            "pq_brier": brier_sum / n if n else float("nan")}


class ForesightMetrics(_FixedDtypeMetric):
    """All protocol-v3 metrics of the ``canvas`` and ``inside`` regions (the predictors' evaluation metric).

    ``update(global_logits, target_logits, labels, explored, query, mask=None, layout=None)``;
    ``compute()`` returns float32 scalars under :meth:`keys`: ``inside/<metric>``, ``canvas/<metric>``,
    ``explored_pq_mean`` and the layout-bootstrap bounds ``<region>/<metric>_ci_low`` / ``_ci_high``
    (``bootstrap_draws`` resamples from ``bootstrap_seed``; 0 draws or fewer than two layouts: NaN).
    """

    is_differentiable = False
    higher_is_better = None
    full_state_update = False

    def __init__(self, tolerance: int = 2, sc_min_area: int = 16, sc_adjacency_px: int = 4,
                 ece_bins: int = 15, pq_bins: int = fn.PQ_BINS, pq_logit_range: float = fn.PQ_LOGIT_RANGE,
                 validate_args: bool = True, fused_cpu: bool = True, bootstrap_draws: int = bootstrap.DRAWS,
                 bootstrap_seed: int = bootstrap.SEED, **kwargs):
        super().__init__(**kwargs)
        for name, value, lo in (("tolerance", tolerance, 0), ("sc_min_area", sc_min_area, 1),
                                ("sc_adjacency_px", sc_adjacency_px, 0), ("ece_bins", ece_bins, 1),
                                ("pq_bins", pq_bins, 2), ("bootstrap_draws", bootstrap_draws, 0),
                                ("bootstrap_seed", bootstrap_seed, 0)):
            if int(value) < lo:
                raise ValueError(f"{name} must be >= {lo}, got {value}")
        if not float(pq_logit_range) > 0:
            raise ValueError(f"pq_logit_range must be > 0, got {pq_logit_range}")
        self.num_classes = NUM_CLASSES
        self.tolerance = int(tolerance)
        self.sc_min_area = int(sc_min_area)
        self.sc_adjacency_px = int(sc_adjacency_px)
        self.ece_bins = int(ece_bins)
        self.pq_bins = int(pq_bins)
        self.pq_logit_range = float(pq_logit_range)
        self.validate_args = validate_args
        self.fused_cpu = fused_cpu
        self.bootstrap_draws = int(bootstrap_draws)
        self.bootstrap_seed = int(bootstrap_seed)
        r, c, i64, f64 = len(REGIONS), NUM_CLASSES, torch.int64, torch.float64
        for name, shape, dtype in (
            ("cm", (r, c, c), i64),
            ("cm_relaxed", (r, c, c), i64),
            ("bin_count", (r, self.ece_bins), i64),
            ("bin_prob", (r, self.ece_bins), f64),
            ("bin_target", (r, self.ece_bins), f64),
            ("brier_sum", (r,), f64),
            ("pq_hist", (r, NUM_ROOM_CLASSES, 2, self.pq_bins), i64),
            ("sc_sum", (r,), f64),
            ("sc_count", (), i64),
            ("explored_prob_sum", (1,), f64),
            ("explored_count", (1,), i64),
        ):
            self.add_state(name, default=torch.zeros(shape, dtype=dtype), dist_reduce_fx="sum")
        # rows [layout index, strict and relaxed confusions of both regions] flattened into 1-D int64 tensors
        self.add_state("layout_rows", default=[], dist_reduce_fx="cat")

    @staticmethod
    def keys() -> list[str]:
        """The stable names ``compute()`` returns (logged as ``val/<key>``, ``test/<key>``)."""
        return metric_keys()

    def update(self, global_logits: Tensor, target_logits: Tensor, labels: Tensor, explored: Tensor,
               query: Tensor, mask: Tensor | None = None, layout: Tensor | None = None) -> None:
        """global_logits (B,10,H,W); target_logits (B,1,H,W) or (B,H,W); labels (B,H,W) integer class codes;
        explored (B,H,W) bool; query (B,) long room classes; optional mask (B,H,W) bool restricting
        the pixel metrics, calibration and ``explored_pq_mean`` (SC always scores whole maps); optional
        layout (B,) int >= 0, the sample's layout index (the batch's ``layout_index``), for the intervals."""
        if labels.ndim != 3:
            raise ValueError(f"labels must be (B,H,W), got shape {tuple(labels.shape)}")
        for name, other in (("explored", explored), ("mask", mask)):
            if other is not None and other.shape != labels.shape:
                raise ValueError(f"{name} shape {tuple(other.shape)} does not match labels "
                                 f"{tuple(labels.shape)}")
        if global_logits.shape != (labels.shape[0], NUM_CLASSES, *labels.shape[1:]):
            raise ValueError(f"global logits must be (B,{NUM_CLASSES},H,W) matching labels "
                             f"{tuple(labels.shape)}, got {tuple(global_logits.shape)}")
        target_logits = target_logits_2d(target_logits, labels)
        query = query.reshape(-1)
        if query.numel() != labels.shape[0]:
            raise ValueError(f"query must have one entry per sample ({labels.shape[0]}), got {query.numel()}")
        if query.numel() and (int(query.min()) < 0 or int(query.max()) >= NUM_ROOM_CLASSES):
            raise ValueError(f"query must hold room classes 0-{NUM_ROOM_CLASSES - 1}")
        layout_np = self._check_layout(layout, labels.shape[0])
        dev = self.cm.device
        fused = dev.type == "cpu" and self.fused_cpu
        # class codes in one byte each on the compiled path (uint8 labels kept as they come), int64 else
        labels = labels.to(dev) if fused and labels.dtype == torch.uint8 else labels.to(dev).long()
        explored = explored.to(dev).bool()
        mask = None if mask is None else mask.to(dev).bool()
        query = query.to(dev).long()
        if (self.validate_args or fused) and labels.numel():  # the compiled pass indexes by label
            lo, hi = torch.aminmax(labels)
            if int(lo) < 0 or int(hi) >= self.num_classes:
                raise ValueError(f"labels must hold class codes 0-{self.num_classes - 1}")
        if fused:  # the compiled pass, the boundaries and SC read one byte per label
            labels = labels.to(torch.uint8)
            pred, cms = self._update_pixels_fused(global_logits, target_logits, labels, explored, query, mask)
        else:
            pred, cms = self._update_pixels_torch(global_logits.to(dev), target_logits.to(dev), labels,
                                                  explored, query, mask)
        self.cm += cms[:, :, 0].sum(dim=0)
        self.cm_relaxed += cms[:, :, 1].sum(dim=0)
        if layout_np is not None:
            self._add_layout_rows(layout_np, cms.detach().cpu().numpy())
        inside, canvas = _sc_sums(pred, labels, (explored | (labels == OUTSIDE), explored), self.sc_min_area,
                                  self.sc_adjacency_px)
        self.sc_sum[0] += inside
        self.sc_sum[1] += canvas
        self.sc_count += labels.shape[0]

    @staticmethod
    def _check_layout(layout: Tensor | None, batch: int) -> np.ndarray | None:
        """The layout indices as int64 NumPy (B,), checked; None when not given."""
        if layout is None:
            return None
        arr = torch.as_tensor(layout).detach().cpu().reshape(-1)
        if arr.is_floating_point() or arr.is_complex() or arr.dtype == torch.bool:
            raise UserError(f"layout: must hold integer layout indices, got dtype {arr.dtype}")
        if arr.numel() != batch:
            raise UserError(f"layout: must have one entry per sample ({batch}), got {arr.numel()}")
        out = arr.to(torch.int64).numpy()
        if out.size and int(out.min()) < 0:
            raise UserError(f"layout: indices must be >= 0, got {int(out.min())}")
        return out

    def _add_layout_rows(self, layout: np.ndarray, cms: np.ndarray) -> None:
        """Append one row per layout of the batch (its samples' confusions summed); merge rows at times."""
        uniq, sums = bootstrap.group_rows(layout, cms.reshape(cms.shape[0], -1).astype(np.int64))
        rows = np.concatenate([uniq[:, None], sums], axis=1).reshape(-1)
        self.layout_rows.append(torch.from_numpy(rows).to(self.cm.device))
        if len(self.layout_rows) >= _COMPACT_EVERY:
            keys, counts = self.layout_confusions()
            merged = np.concatenate([keys[:, None], counts.reshape(keys.size, -1)], axis=1).reshape(-1)
            self.layout_rows = [torch.from_numpy(merged).to(self.cm.device)]

    def layout_confusions(self) -> tuple[np.ndarray, np.ndarray]:
        """(layout indices (L,) sorted, confusions (L, 2 regions, 2 kinds, C, C) int64): each layout's strict
        (kind 0) and relaxed (kind 1) confusions, summed over its samples; regions as ``keys.REGIONS``."""
        rows = self.layout_rows
        if isinstance(rows, list):
            rows = dim_zero_cat(rows) if rows else torch.zeros(0, dtype=torch.int64)
        # a process that saw no sample contributes an empty float tensor; the counts are integers
        flat = rows.detach().cpu().reshape(-1).to(torch.float64).round().to(torch.int64).numpy()
        c = self.num_classes
        table = flat.reshape(-1, 1 + len(REGIONS) * 2 * c * c)  # layout index, (2 regions, 2 kinds, C, C)
        keys, counts = bootstrap.group_rows(table[:, 0], table[:, 1:])
        return keys, counts.reshape(keys.size, len(REGIONS), 2, c, c)

    def _update_pixels_torch(self, global_logits, target_logits, labels, explored, query, mask
                             ) -> tuple[Tensor, Tensor]:
        """Pixel states with torch ops on the metric's device; returns the argmax map and the per-sample
        confusions (B, 2 regions, 2 kinds, C, C), which the caller adds."""
        pred = _argmax_channels(global_logits)
        canvas = _valid_mask(explored, mask)
        near = boundary_mask_torch(labels, self.tolerance)
        prob = torch.sigmoid(target_logits.to(torch.float32))
        target = labels == query.view(-1, 1, 1)
        per_region = []
        for r, valid in enumerate((canvas & (labels != OUTSIDE), canvas)):
            per_region.append(torch.stack([per_sample_confusion_torch(pred, labels, valid, self.num_classes),
                                           per_sample_confusion_torch(pred, labels, valid & ~near,
                                                                      self.num_classes)], dim=1))
            count, sum_p, sum_y, brier = calibration_sums_torch(prob, target, valid, self.ece_bins)
            self.bin_count[r] += count
            self.bin_prob[r] += sum_p
            self.bin_target[r] += sum_y
            self.brier_sum[r] += brier
            self.pq_hist[r] += pq_histogram_torch(target_logits, target, query, valid, self.pq_bins,
                                                  self.pq_logit_range)
        seen = explored if mask is None else explored & mask
        self.explored_prob_sum += torch.where(seen, prob, 0.0).sum(dtype=torch.float64)
        self.explored_count += seen.sum()
        return pred, torch.stack(per_region, dim=1)

    def _update_pixels_fused(self, global_logits, target_logits, labels, explored, query, mask
                             ) -> tuple[Tensor, Tensor]:
        """Pixel states in one compiled CPU pass (same semantics as the torch path); returns the argmax map
        and the per-sample confusions (B, 2 regions, 2 kinds, C, C), which the caller adds."""
        lab = labels.numpy()
        canvas = _valid_mask(explored, mask).numpy()
        seen = (explored if mask is None else explored & mask).numpy()
        near = fn.boundary_mask(lab, self.tolerance)
        logits = global_logits.detach().cpu()
        if logits.dtype not in (torch.float32, torch.float64):
            logits = logits.float()  # bf16/fp16 have no NumPy view
        tl = target_logits.detach().cpu().to(torch.float32)
        pred = np.empty(lab.shape, dtype=np.uint8)
        c = self.num_classes
        cm = np.zeros((lab.shape[0], len(REGIONS), c, c), dtype=np.int64)
        cm_rel = np.zeros_like(cm)
        fused_region_pass(
            logits.numpy(), lab, canvas, near, seen, tl.numpy(), query.numpy(), OUTSIDE, self.pq_logit_range,
            pred, cm, cm_rel, self.bin_count.numpy(), self.bin_prob.numpy(),
            self.bin_target.numpy(), self.brier_sum.numpy(), self.pq_hist.numpy(),
            self.explored_prob_sum.numpy(), self.explored_count.numpy(),
        )
        return torch.from_numpy(pred), torch.from_numpy(np.stack([cm, cm_rel], axis=2))

    def compute(self) -> dict[str, Tensor]:
        """The metric dict with the keys of :meth:`keys` (NaN where nothing was evaluated)."""
        st = {name: getattr(self, name).detach().cpu().numpy() for name in self._defaults
              if name != "layout_rows"}
        n_sc = int(st["sc_count"])
        out: dict[str, float] = {}
        for r, region in enumerate(REGIONS):
            sc_mean = float(st["sc_sum"][r]) / n_sc if n_sc else float("nan")
            cal = (st["bin_count"][r], st["bin_prob"][r], st["bin_target"][r])
            values = region_results(st["cm"][r], st["cm_relaxed"][r], sc_mean, cal, float(st["brier_sum"][r]),
                                    st["pq_hist"][r])
            out.update({f"{region}/{k}": v for k, v in values.items()})
        n_ex = int(st["explored_count"][0])
        out[EXPLORED_PQ_MEAN] = float(st["explored_prob_sum"][0]) / n_ex if n_ex else float("nan")
        out.update(self.intervals())
        dev = self.cm.device
        return {k: torch.tensor(out[k], dtype=torch.float32, device=dev) for k in self.keys()}

    def intervals(self) -> dict[str, float]:
        """``<region>/<metric>_ci_low`` / ``_ci_high`` of ``keys.CI_METRICS``: bootstrap over layouts."""
        _, counts = self.layout_confusions()
        out: dict[str, float] = {}
        for r, region in enumerate(REGIONS):
            bounds = bootstrap.confusion_intervals(counts[:, r], CI_METRICS, self.bootstrap_draws,
                                                   self.bootstrap_seed)
            for m in CI_METRICS:
                out.update({f"{region}/{m}_{s}": v for s, v in zip(CI_SUFFIXES, bounds[m], strict=True)})
        return out

    def auc_tie_bounds(self) -> dict[str, float]:
        """Per region, the largest |binned - exact| pq_auc error the histograms allow (ties within a bin)."""
        hist = self.pq_hist.detach().cpu().numpy()
        out = {}
        for r, region in enumerate(REGIONS):
            bounds = [fn.auc_tie_bound(hist[r, q, 0], hist[r, q, 1]) for q in range(hist.shape[1])
                      if hist[r, q, 0].sum() > 0 and hist[r, q, 1].sum() > 0]
            out[region] = float(np.mean(bounds)) if bounds else float("nan")
        return out
