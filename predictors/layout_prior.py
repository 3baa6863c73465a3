"""``LayoutPrior``: a class prior conditioned on what a rule can see, the honest non-learned floor inside.

CopyObserved predicts ``outside`` at every unexplored pixel, so it scores 0 in the ``inside`` region
by construction. LayoutPrior is the floor that does not: count tables over the train split
(un-augmented, ``datamodule.iter_train_samples()``) of the ground-truth class of each unexplored
pixel given features computed from the 14-channel input alone (docs/data.md):

* ``nearest``: the observed class of the nearest explored pixel (11 values, the last one "nothing
  explored"): past a seen room's range-limited edge the room usually continues, past a seen wall
  lies another room or the outside;
* ``distance``: the Euclidean distance to the explored space, in :data:`DISTANCE_EDGES` bins;
* ``footprint``: inside the convex hull of the observed building pixels (explored, observed class
  != outside), inside only its bounding box, or neither.

Global map: p(c | cell) (Dirichlet-smoothed towards p(c | distance, footprint), itself towards the
class marginal); its argmax says ``outside`` where the rule does and names rooms elsewhere.
Explored pixels copy the observed labels (logit +-L, as CopyObserved). Target map:
p(label == q | cell, q observed yet?) fitted on the queries the evaluation can ask (room classes
present with unexplored area), smoothed towards p(q | cell); P_q = 0 (logit -30) on explored pixels.
Tables are buffers, so checkpoints carry them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any, ClassVar

import cv2
import numpy as np
import torch
from torch import Tensor

from predictors.base import NonLearnedPredictor
from predictors.copy_observed import ObservedMapNet
from semsight_bench import encoding as enc
from semsight_bench.errors import UserError
from semsight_bench.semantics import NUM_CLASSES, NUM_ROOM_CLASSES, OUTSIDE

#: Upper edges (px) of the distance-to-explored-space bins; the last bin is open.
DISTANCE_EDGES = (2.0, 4.0, 8.0, 12.0, 16.0, 24.0, 32.0, 48.0, 64.0)
NUM_DISTANCE_BINS = len(DISTANCE_EDGES) + 1
NUM_NEAREST = NUM_CLASSES + 1  # observed classes + "nothing explored"
NUM_FOOTPRINT = 3  # 0 outside the bounding box, 1 in the box but not the hull, 2 in the hull
NUM_CELLS = NUM_NEAREST * NUM_DISTANCE_BINS * NUM_FOOTPRINT
#: Target logit on explored pixels (P_q = sigmoid(-30) ~ 1e-13: the target map fades to 0 there).
EXPLORED_TARGET_LOGIT = -30.0


def _footprint_state(building: np.ndarray) -> np.ndarray:
    """(H,W) uint8: 2 inside the convex hull of ``building``, 1 in its bounding box only, 0 elsewhere."""
    out = np.zeros(building.shape, np.uint8)
    pts = cv2.findNonZero(building.astype(np.uint8))
    if pts is None:
        return out
    x, y, w, h = cv2.boundingRect(pts)
    out[y : y + h, x : x + w] = 1
    cv2.fillConvexPoly(out, cv2.convexHull(pts), 2)
    return out


def layout_features(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(cell (H,W) int64 in [0, NUM_CELLS), explored (H,W) bool, observed class (H,W) uint8) of one
    (14,H,W) input; only channels 3 (explored) and 4-13 (observed one-hot) are read (`layout_cells`)."""
    explored = x[enc.CH_EXPLORED] > 0.5
    sem_planes = x[enc.CH_SEMANTIC : enc.CH_SEMANTIC + NUM_CLASSES] > 0.5
    observed = np.where(sem_planes.any(axis=0), sem_planes.argmax(axis=0), OUTSIDE).astype(np.uint8)
    return layout_cells(observed, explored), explored, observed


def layout_cells(observed: np.ndarray, explored: np.ndarray) -> np.ndarray:
    """(H,W) int64 cell in [0, NUM_CELLS) of each pixel of one observed class map (``outside`` where
    unexplored) and its explored mask. Explored pixels get the cell of distance 0, which the tables never
    use."""
    h, w = explored.shape
    if not explored.any():
        nearest = np.full((h, w), NUM_CLASSES, np.int64)
        dist_bin = np.full((h, w), NUM_DISTANCE_BINS - 1, np.int64)
    else:
        src = np.ascontiguousarray((~explored).astype(np.uint8))
        dist, lab = cv2.distanceTransformWithLabels(src, cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL)
        lut = np.zeros(int(lab.max()) + 1, np.int64)
        lut[lab[explored]] = observed[explored]
        nearest = lut[lab]
        dist_bin = np.searchsorted(np.asarray(DISTANCE_EDGES, np.float32), dist, side="left").astype(np.int64)
    footprint = _footprint_state(explored & (observed != OUTSIDE)).astype(np.int64)
    return (nearest * NUM_DISTANCE_BINS + dist_bin) * NUM_FOOTPRINT + footprint


class LayoutPriorNet(ObservedMapNet):
    """Count tables (buffers) and the rule mapping (x, q) to logits."""

    def __init__(self, smoothing: float = 10.0, confidence: float = 0.99) -> None:
        super().__init__()
        self.smoothing = float(smoothing)
        self.observed_logit = math.log(confidence / (1.0 - confidence))
        self.register_buffer("class_counts", torch.zeros(NUM_CELLS, NUM_CLASSES, dtype=torch.float64))
        self.register_buffer("target_total", torch.zeros(NUM_ROOM_CLASSES, 2, NUM_CELLS, dtype=torch.float64))
        self.register_buffer("target_positive", torch.zeros(NUM_ROOM_CLASSES, 2, NUM_CELLS,
                                                            dtype=torch.float64))
        self.register_buffer("num_samples", torch.zeros((), dtype=torch.long))

    def fit(self, samples: Iterable[tuple[np.ndarray, np.ndarray]]) -> int:
        """Accumulate the tables from ``(x (14,H,W), labels (H,W))`` pairs (replacing any earlier fit)."""
        counts = np.zeros(NUM_CELLS * NUM_CLASSES, np.int64)
        n_tq = NUM_ROOM_CLASSES * 2 * NUM_CELLS
        total, positive = np.zeros(n_tq, np.int64), np.zeros(n_tq, np.int64)
        n = 0
        for x, labels in samples:
            x, labels = np.asarray(x), np.asarray(labels)
            if x.ndim != 3 or x.shape[0] != enc.NUM_CHANNELS or labels.shape != x.shape[1:]:
                raise UserError(f"LayoutPrior: samples must be (x (14,H,W), labels (H,W)), got {x.shape}, "
                                f"{labels.shape}")
            if labels.size and int(labels.max()) >= NUM_CLASSES:
                raise UserError(f"LayoutPrior: labels hold code {int(labels.max())}, expected "
                                f"0-{NUM_CLASSES - 1}")
            cell, explored, observed = layout_features(x)
            free = ~explored
            c, g = cell[free], labels[free].astype(np.int64)
            counts += np.bincount(c * NUM_CLASSES + g, minlength=counts.size)
            lab_u8 = labels.astype(np.uint8)
            seen = np.bincount(observed[explored], minlength=NUM_CLASSES) > 0
            for q in enc.query_candidates(lab_u8, explored):
                base = (int(q) * 2 + int(seen[q])) * NUM_CELLS
                total += np.bincount(base + c, minlength=n_tq)
                positive += np.bincount(base + c[g == q], minlength=n_tq)
            n += 1
        if n == 0:
            raise UserError("LayoutPrior: no training samples to fit the tables from")
        for table, arr in ((self.class_counts, counts), (self.target_total, total),
                           (self.target_positive, positive)):
            table.copy_(torch.from_numpy(arr.reshape(table.shape).astype(np.float64)))
        self.num_samples.fill_(n)
        return n

    def class_probabilities(self) -> Tensor:
        """(NUM_CELLS, C) p(c | cell), smoothed towards p(c | distance, footprint) and the marginal."""
        a = self.smoothing
        n = self.class_counts
        marginal = (n.sum(0) + 1.0) / (n.sum() + NUM_CLASSES)
        by_cell = n.view(NUM_NEAREST, NUM_DISTANCE_BINS * NUM_FOOTPRINT, NUM_CLASSES)
        coarse_n = by_cell.sum(0)
        coarse = (coarse_n + a * marginal) / (coarse_n.sum(-1, keepdim=True) + a)
        prior = coarse.repeat(NUM_NEAREST, 1)
        return (n + a * prior) / (n.sum(-1, keepdim=True) + a)

    def target_probabilities(self, p_class: Tensor) -> Tensor:
        """(6, 2, NUM_CELLS) p(label == q | cell, q observed), smoothed towards p(q | cell)."""
        a = self.smoothing
        prior = p_class[:, :NUM_ROOM_CLASSES].T.unsqueeze(1)  # (6, 1, cells)
        return (self.target_positive + a * prior) / (self.target_total + a)

    def forward_observed(self, observed: Tensor, explored: Tensor, query: Tensor) -> tuple[Tensor, Tensor]:
        """The float32 logits from the observed class map and the explored mask (`observed_state`)."""
        if int(self.num_samples) == 0:
            raise UserError("LayoutPrior: tables not fitted; run fit_baseline(datamodule), call "
                            "fit_samples(), or load a checkpoint")
        p_class = self.class_probabilities().cpu()  # features are computed on the CPU: look up there
        p_target = self.target_probabilities(p_class.to(self.target_total.device)).cpu()
        logit_class = (torch.log(p_class) - torch.log1p(-p_class.clamp(max=1 - 1e-12))).float()
        pt = p_target.clamp(1e-6, 1 - 1e-6)
        logit_target = (torch.log(pt) - torch.log1p(-pt)).float()
        # explored pixels look up one of NUM_CLASSES extra rows: the copy of their observed class (+-L, as
        # CopyObserved) and P_q ~ 0; one gather per map instead of a lookup and a select over the canvas
        copy_rows = torch.full((NUM_CLASSES, NUM_CLASSES), -self.observed_logit, dtype=torch.float32)
        copy_rows.fill_diagonal_(self.observed_logit)
        class_table = torch.cat([logit_class, copy_rows])
        target_table = torch.cat([logit_target, torch.full((NUM_ROOM_CLASSES, 2, NUM_CLASSES),
                                                           EXPLORED_TARGET_LOGIT)], dim=2)
        obs, exs = observed.detach().cpu().numpy(), explored.detach().cpu().numpy()
        qs = query.detach().long().cpu().numpy().reshape(-1)
        cells, seen_q = [], []
        for o, ex, q in zip(obs, exs, qs, strict=True):
            cells.append(np.where(ex, NUM_CELLS + o.astype(np.int64), layout_cells(o, ex)))
            seen_q.append(bool(np.any(o[ex] == q)))
        cell_t = torch.from_numpy(np.stack(cells))  # (B,H,W)
        global_logits = class_table[cell_t].permute(0, 3, 1, 2)  # (B,C,H,W), channels-last in memory
        q_t, s_t = torch.from_numpy(qs), torch.tensor(seen_q, dtype=torch.long)
        target = target_table[q_t.view(-1, 1, 1), s_t.view(-1, 1, 1), cell_t].unsqueeze(1)
        return global_logits.to(observed.device), target.to(observed.device)


class LayoutPrior(NonLearnedPredictor):
    """Class prior of the train split given nearest observed class, distance to explored space, footprint."""

    needs_fitting: ClassVar[bool] = True

    def __init__(self, smoothing: float = 10.0, confidence: float = 0.99, max_fit_samples: int | None = None,
                 **kwargs: Any) -> None:
        """``max_fit_samples`` caps the training frames read by :meth:`fit_baseline` (None: all)."""
        super().__init__(**kwargs)
        if not (math.isfinite(float(smoothing)) and float(smoothing) > 0):
            raise UserError(f"smoothing: must be a finite number > 0, got {smoothing}")
        if not 0.5 < float(confidence) < 1.0:
            raise UserError(f"confidence: must be in (0.5, 1), got {confidence}")
        if max_fit_samples is not None and int(max_fit_samples) < 1:
            raise UserError(f"max_fit_samples: must be >= 1 or null, got {max_fit_samples}")
        if self.in_channels != enc.NUM_CHANNELS:
            raise UserError(f"in_channels: LayoutPrior needs the {enc.NUM_CHANNELS}-channel input, got "
                            f"{self.in_channels}")
        self.max_fit_samples = None if max_fit_samples is None else int(max_fit_samples)
        self.net = LayoutPriorNet(float(smoothing), float(confidence))

    @property
    def fitted(self) -> bool:
        return int(self.net.num_samples) > 0

    def fit_samples(self, samples: Iterable[tuple[np.ndarray, np.ndarray]]) -> int:
        """Fit the tables from ``(x (14,H,W), labels (H,W))`` pairs; returns how many were used."""
        return self.net.fit(samples)

    def fit_baseline(self, datamodule: Any) -> None:
        """Fit on the datamodule's un-augmented training frames (``iter_train_samples``)."""
        if not hasattr(datamodule, "iter_train_samples"):
            raise UserError(f"data: {type(datamodule).__name__} has no iter_train_samples(); LayoutPrior "
                            "needs un-augmented (x, labels) training frames to fit")
        self.fit_samples(datamodule.iter_train_samples(limit=self.max_fit_samples))
