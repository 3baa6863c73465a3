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
from semsight_bench.encoding import CH_SEMANTIC
from semsight_bench.errors import UserError
from semsight_bench.semantics import NUM_CLASSES, OUTSIDE


def observed_one_hot(x: Tensor) -> Tensor:
    """(B,10,H,W) bool: each pixel's observed class (input channels 4-13), ``outside`` where none was
    observed."""
    local = x[:, CH_SEMANTIC : CH_SEMANTIC + NUM_CLASSES] > 0.5
    local[:, OUTSIDE] |= ~local.any(dim=1)
    return local


def observed_logits(x: Tensor, logit: float) -> Tensor:
    """(B,10,H,W) copy of the observed map: ``+logit`` for each pixel's observed class (`observed_one_hot`),
    ``-logit`` for the others, in ``x``'s dtype. One comparison and one select (the baselines score 512 px
    canvases: an arithmetic one-hot per pixel costs several passes more)."""
    return torch.where(observed_one_hot(x), x.new_tensor(logit), x.new_tensor(-logit))


class CopyObservedNet(nn.Module):
    """Rule network of CopyObserved (no parameters)."""

    def __init__(self, confidence: float = 0.99) -> None:
        super().__init__()
        self.logit = math.log(confidence / (1.0 - confidence))

    def forward(self, x: Tensor, query: Tensor) -> tuple[Tensor, Tensor]:
        global_logits = observed_logits(x, self.logit)
        q = query.long().view(-1, 1, 1, 1).expand(-1, 1, *x.shape[-2:])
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
