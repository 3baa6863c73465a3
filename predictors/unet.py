"""U-Net (smp) predictor with a 10-class global head and a query-conditioned target head."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

from predictors.base import ForesightPredictor
from predictors.smp_net import SMPForesightNet


class UNet(ForesightPredictor):
    """U-Net on ``encoder_name`` (ResNet-34 by default); full-resolution decoder features feed FiLM."""

    def __init__(self, encoder_name: str = "resnet34", encoder_depth: int = 5,
                 encoder_weights: str | None = None, decoder_channels: Sequence[int] | None = None,
                 query_mode: Literal["film", "global_channel"] = "film", input_downsample: int = 1,
                 resize_kernel: str = "auto", **kwargs: Any) -> None:
        """``decoder_channels`` defaults to the last ``encoder_depth`` of (256, 128, 64, 32, 16)."""
        super().__init__(**kwargs)
        self.net = SMPForesightNet(arch="unet", encoder_name=encoder_name, encoder_depth=encoder_depth,
                                   encoder_weights=encoder_weights, in_channels=self.in_channels,
                                   query_mode=query_mode, input_downsample=input_downsample,
                                   resize_kernel=resize_kernel, channels_last=self.channels_last,
                                   decoder_channels=decoder_channels)
