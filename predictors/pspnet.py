"""SemSight's network: PSPNet (smp) with a 10-class global head and a query-conditioned target head."""

from __future__ import annotations

from typing import Any, Literal

from predictors.base import ForesightPredictor
from predictors.smp_net import SMPForesightNet


class PSPNet(ForesightPredictor):
    """PSPNet on ``encoder_name`` (ResNet-50 as in the paper); ``query_mode`` "film" or "global_channel".

    ``encoder_output_stride`` (8 or 16, with encoder_depth 5) gives a dilated encoder as in
    MMSegmentation's PSPNet-R50-D8; ``None`` keeps smp's plain strided encoder. ``input_downsample`` k
    runs the network on the input average-pooled by k and ``resize_kernel`` picks how its logits are
resized to the input (see ``SMPForesightNet``).
    """

    def __init__(self, encoder_name: str = "resnet50", encoder_depth: int = 3,
                 encoder_weights: str | None = None, encoder_output_stride: int | None = None,
                 psp_out_channels: int = 512, psp_dropout: float = 0.2,
                 query_mode: Literal["film", "global_channel"] = "film", input_downsample: int = 1,
                 resize_kernel: str = "auto", **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.net = SMPForesightNet(arch="pspnet", encoder_name=encoder_name, encoder_depth=encoder_depth,
                                   encoder_weights=encoder_weights, in_channels=self.in_channels,
                                   query_mode=query_mode, input_downsample=input_downsample,
                                   resize_kernel=resize_kernel, channels_last=self.channels_last,
                                   encoder_output_stride=encoder_output_stride,
                                   psp_out_channels=psp_out_channels, psp_dropout=psp_dropout)
