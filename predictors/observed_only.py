"""The paper's observed-only baseline: SemSight's PSPNet supervised on explored pixels only."""

from __future__ import annotations

from typing import Any

from lightning.pytorch.utilities import rank_zero_warn

from predictors.pspnet import PSPNet


class ObservedOnly(PSPNet):
    """PSPNet with ``supervision`` fixed to "observed" (conventional segmentation of what was seen).

    Another ``supervision`` value (e.g. carried over from a PSPNet config by ``--model ObservedOnly``)
    is replaced by "observed" with a warning, so one config serves both models.
    """

    def __init__(self, **kwargs: Any) -> None:
        supervision = kwargs.pop("supervision", "observed")
        if supervision != "observed":
            rank_zero_warn("ObservedOnly: supervision is always 'observed'; ignoring "
                           f"supervision={supervision!r}")
        super().__init__(supervision="observed", **kwargs)
