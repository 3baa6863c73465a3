"""``CopyObserved``: the trivial copy baseline (Fig. 3 of the paper) — repeat what was seen, predict nothing
new.

Output, with L = logit(confidence) (confidence 0.99 -> L = 4.6):
- explored pixels: global logits +L for the observed class (input channels 4-13), -L for the others;
- unexplored pixels: +L for ``outside`` and -L for every other class, i.e. "nothing there"
  (the argmax is ``outside``, which is what copying an incomplete map amounts to);
- target map: +L where the observed class is q, -L elsewhere (P_q = 1 - confidence in unexplored space).
"""

from __future__ import annotations

import math
from typing import Any

import torch
from torch import Tensor, nn

from predictors.base import NonLearnedPredictor
from semsight_bench.encoding import CH_EXPLORED, CH_SEMANTIC
from semsight_bench.errors import UserError
from semsight_bench.semantics import NUM_CLASSES, OUTSIDE


def observed_state(x: Tensor) -> tuple[Tensor, Tensor]:
    """(observed class (B,H,W) uint8, explored (B,H,W) bool) of a (B,14,H,W) input: each pixel's class in
    channels 4-13, ``outside`` where none is set (unexplored space), and channel 3. A baseline's whole view
    of the input; a batch that still holds its packed bytes gives the same two maps without the input
    (`NonLearnedPredictor`)."""
    observed = torch.full((x.shape[0], *x.shape[2:]), OUTSIDE, dtype=torch.uint8, device=x.device)
    for c in range(NUM_CLASSES - 1, -1, -1):  # one pass per plane (an argmax over them is 12x slower)
        observed.masked_fill_(x[:, CH_SEMANTIC + c] > 0.5, c)
    return observed, x[:, CH_EXPLORED] > 0.5


def observed_one_hot(observed: Tensor) -> Tensor:
    """(B,10,H,W) bool one-hot of an observed class map (`observed_state`)."""
    classes = torch.arange(NUM_CLASSES, dtype=torch.uint8, device=observed.device).view(1, -1, 1, 1)
    return observed.unsqueeze(1) == classes


def observed_logits(observed: Tensor, logit: float) -> Tensor:
    """(B,10,H,W) float32 copy of the observed class map: ``+logit`` for each pixel's class, ``-logit`` for
    the others. One comparison and one select (the baselines score 512 px canvases: an arithmetic one-hot
    per pixel costs several passes more)."""
    return torch.where(observed_one_hot(observed), torch.tensor(logit, dtype=torch.float32),
                       torch.tensor(-logit, dtype=torch.float32))


class ObservedMapNet(nn.Module):
    """Base of a baseline's net that reads only the observed class map and the explored mask of its input:
    subclasses implement ``forward_observed(observed, explored, query)`` (float32 logits), which the
    predictor also calls with the two maps straight from a batch's packed bytes."""

    def forward(self, x: Tensor, query: Tensor) -> tuple[Tensor, Tensor]:
        global_logits, target_logits = self.forward_observed(*observed_state(x), query)
        return global_logits.to(x.dtype), target_logits.to(x.dtype)

    def forward_observed(self, observed: Tensor, explored: Tensor, query: Tensor) -> tuple[Tensor, Tensor]:
        raise NotImplementedError


class CopyObservedNet(ObservedMapNet):
    """Rule network of CopyObserved (no parameters)."""

    def __init__(self, confidence: float = 0.99) -> None:
        super().__init__()
        self.logit = math.log(confidence / (1.0 - confidence))

    def forward_observed(self, observed: Tensor, explored: Tensor, query: Tensor) -> tuple[Tensor, Tensor]:
        """The logits from the observed class map alone (`observed_state`; ``explored`` is not needed)."""
        global_logits = observed_logits(observed, self.logit)
        q = query.long().view(-1, 1, 1, 1).expand(-1, 1, *observed.shape[-2:])
        target_logits = torch.gather(global_logits, 1, q)
        # the q channel of an unexplored pixel is -L already (only `outside` is +L there)
        return global_logits, target_logits


class CopyObserved(NonLearnedPredictor):
    """Copies the observed semantic map; every unexplored pixel is predicted ``outside``."""

    def __init__(self, confidence: float = 0.99, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        if not 0.5 < float(confidence) < 1.0:
            raise UserError(f"confidence: must be in (0.5, 1), got {confidence}")
        if self.in_channels < CH_SEMANTIC + NUM_CLASSES:
            raise UserError(f"in_channels: CopyObserved needs the 14-channel input, got {self.in_channels}")
        self.net = CopyObservedNet(float(confidence))
