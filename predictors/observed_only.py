"""The paper's observed-only baseline: SemSight's PSPNet supervised on explored pixels only."""

from __future__ import annotations

from typing import Any

from predictors.pspnet import PSPNet
from semsight_bench.errors import UserError


class ObservedOnly(PSPNet):
    """PSPNet with ``supervision`` fixed to "observed" (conventional segmentation of what was seen)."""

    def __init__(self, **kwargs: Any) -> None:
        supervision = kwargs.pop("supervision", "observed")
        if supervision != "observed":
            raise UserError(f"supervision: ObservedOnly is always supervised on 'observed' pixels, got {supervision!r}")
        super().__init__(supervision="observed", **kwargs)
