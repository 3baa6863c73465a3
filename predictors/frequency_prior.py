"""``FrequencyPrior``: the per-pixel class prior of the training split, a non-learned baseline.

p_c(i,j) = (n_c(i,j) + alpha) / (n(i,j) + C * alpha) over the train split's ground-truth maps
(``datamodule.iter_train_labels()``, un-augmented), estimated by ``fit_baseline(datamodule)`` (which
``setup``, the benchmark and ``navigate`` call) or by an explicit ``fit_prior(labels_iter)``, stored as a
buffer so checkpoints carry it. Outputs logit(p): the global argmax is the most frequent class at each pixel,
the target map is p_q. With ``keep_observed`` (default True) explored pixels copy the observed labels as
CopyObserved does (the metrics score unexplored pixels only, so this only changes the completed maps that
``predict`` writes). The prior has the training maps' size (``prior_size`` None) or must match ``prior_size``;
inputs of another size get the prior resized bilinearly.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from predictors.base import NonLearnedPredictor
from predictors.copy_observed import ObservedMapNet, observed_one_hot
from semsight_bench.errors import UserError
from semsight_bench.semantics import NUM_CLASSES


class FrequencyPriorNet(ObservedMapNet):
    """Holds the prior (buffer ``prior`` (C,S,S), ``num_maps``) and maps (x, q) to its logits."""

    def __init__(self, prior_size: int | None = None, keep_observed: bool = True,
                 confidence: float = 0.99) -> None:
        super().__init__()
        self.prior_size = None if prior_size is None else int(prior_size)
        self.keep_observed = bool(keep_observed)
        self.observed_logit = math.log(confidence / (1.0 - confidence))
        s = self.prior_size or 0
        self.register_buffer("prior", torch.full((NUM_CLASSES, s, s), 1.0 / NUM_CLASSES))
        self.register_buffer("num_maps", torch.zeros((), dtype=torch.long))

    def resize_buffer(self, shape: tuple[int, ...]) -> None:
        """Give ``prior`` the (C,H,W) shape of a stored prior before its state dict is loaded."""
        if tuple(self.prior.shape) != tuple(shape):
            self.prior = torch.full(tuple(shape), 1.0 / NUM_CLASSES, device=self.prior.device)

    def fit(self, labels_iter: Iterable[np.ndarray], smoothing: float = 1.0) -> int:
        """Estimate the prior from (H,W) channel-code maps (all of one shape); returns the number of maps."""
        counts: np.ndarray | None = None
        shape: tuple[int, int] | None = None
        n = 0
        for labels in labels_iter:
            arr = np.asarray(labels)
            if shape is None:
                if arr.ndim != 2:
                    raise UserError(f"FrequencyPrior: label maps must be (H,W), got shape {arr.shape}")
                if self.prior_size is not None and arr.shape != (self.prior_size, self.prior_size):
                    raise UserError(f"FrequencyPrior: label map of shape {arr.shape}, expected "
                                    f"({self.prior_size}, {self.prior_size}) (prior_size)")
                shape = arr.shape
                hw = shape[0] * shape[1]
                counts = np.zeros(NUM_CLASSES * hw, dtype=np.int64)
                offsets = np.arange(hw, dtype=np.int64)
            elif arr.shape != shape:
                raise UserError(f"FrequencyPrior: label map of shape {arr.shape}, expected {shape} like the "
                                "first")
            if arr.size and int(arr.max()) >= NUM_CLASSES:
                raise UserError(f"FrequencyPrior: label map holds code {int(arr.max())}, expected "
                                f"0-{NUM_CLASSES - 1}")
            counts += np.bincount(arr.astype(np.int64).ravel() * hw + offsets, minlength=NUM_CLASSES * hw)
            n += 1
        if n == 0 or counts is None or shape is None:
            raise UserError("FrequencyPrior: no training label maps to estimate the prior from")
        c = counts.reshape(NUM_CLASSES, *shape).astype(np.float64)
        prior = (c + smoothing) / (n + NUM_CLASSES * smoothing)
        self.resize_buffer((NUM_CLASSES, *shape))
        self.prior.copy_(torch.from_numpy(prior.astype(np.float32)))
        self.num_maps.fill_(n)
        return n

    def forward_observed(self, observed: Tensor, explored: Tensor, query: Tensor) -> tuple[Tensor, Tensor]:
        """The float32 logits from the observed class map and the explored mask (`observed_state`)."""
        if int(self.num_maps) == 0:
            raise UserError("FrequencyPrior: prior not estimated; run fit/validate/test with a datamodule "
                            "that has iter_train_labels(), call fit_prior(), or load a checkpoint")
        h, w = observed.shape[-2:]
        prior = self.prior.float()[None]
        if prior.shape[-2:] != (h, w):
            prior = F.interpolate(prior, size=(h, w), mode="bilinear", align_corners=False)
        p = prior.clamp(1e-6, 1 - 1e-6)  # one map for the batch: its logit is computed once, then expanded
        global_logits = (torch.log(p) - torch.log1p(-p)).expand(observed.shape[0], -1, -1, -1)
        if self.keep_observed:  # explored pixels copy the observed map (`observed_logits`' values), in one
            # canvas-sized write and one in-place fill instead of two canvas-sized writes
            explored = explored.unsqueeze(1)
            global_logits = torch.where(explored, torch.tensor(-self.observed_logit, dtype=torch.float32),
                                        global_logits)
            global_logits.masked_fill_(observed_one_hot(observed) & explored, self.observed_logit)
        else:
            global_logits = global_logits.contiguous()  # its own memory per sample, as the batch expects
        q = query.long().view(-1, 1, 1, 1).expand(-1, 1, h, w)
        return global_logits, torch.gather(global_logits, 1, q)


class FrequencyPrior(NonLearnedPredictor):
    """Per-pixel train-split class frequencies (Laplace ``smoothing``), optionally copying observed labels."""

    needs_fitting = True

    def __init__(self, prior_size: int | None = None, smoothing: float = 1.0, keep_observed: bool = True,
                 **kwargs: Any) -> None:
        """``prior_size`` None: the size of the training maps (checked to be square or not, all equal)."""
        super().__init__(**kwargs)
        if prior_size is not None and int(prior_size) < 1:
            raise UserError(f"prior_size: must be >= 1, got {prior_size}")
        if not float(smoothing) > 0:
            raise UserError(f"smoothing: must be > 0, got {smoothing}")
        self.smoothing = float(smoothing)
        self.net = FrequencyPriorNet(prior_size, bool(keep_observed))

    @property
    def fitted(self) -> bool:
        return int(self.net.num_maps) > 0

    def fit_prior(self, labels_iter: Iterable[np.ndarray]) -> int:
        """Estimate the prior from (H,W) uint8 label maps; returns how many maps were used."""
        return self.net.fit(labels_iter, self.smoothing)

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        """Size the prior buffer like the checkpoint's (its size comes from the training maps)."""
        super().on_load_checkpoint(checkpoint)
        stored = checkpoint.get("state_dict", {}).get("net.prior")
        if stored is not None:
            self.net.resize_buffer(tuple(stored.shape))

    def fit_baseline(self, datamodule: Any) -> None:
        """Estimate the prior from ``datamodule.iter_train_labels()`` (the train split's label maps)."""
        if not hasattr(datamodule, "iter_train_labels"):
            raise UserError(f"FrequencyPrior: the datamodule {type(datamodule).__name__} has no "
                            "iter_train_labels() to estimate the prior from")
        self.fit_prior(datamodule.iter_train_labels())
