"""Plain ``nn.Module`` networks (``self.net`` of the learned predictors) built on segmentation-models-pytorch.

``SMPForesightNet`` runs an smp encoder + decoder, reads the 10-channel global logits from smp's
segmentation head and a query-conditioned target logit map from a second head:

- ``query_mode="film"`` (default): a learned embedding of q (6 room classes) gives per-channel
  FiLM scale/shift (features * (1 + gamma_q) + beta_q) on the decoder features, followed by a
  small conv head -> 1 logit map. Different q -> different target maps.
- ``query_mode="global_channel"`` (ablation): the target logit map is the global head's channel q.

Both outputs are bilinearly resized to the input size (PSPNet decodes at 1/8 or 1/2**depth) by the
``resize_kernel`` (`predictors.kernels`): by default `predictors.upsample.resize_bilinear`,
F.interpolate's values through matrix products, whose backward on the CPU is cheaper than F.interpolate's.
``input_downsample`` k > 1 average-pools the input by k before the encoder: the network sees the
whole canvas at 1/k resolution for ~1/k^2 of the cost (rooms span tens of pixels, so little is lost),
the CPU recipe's way to keep the full-map context of 256 px crops at the price of 128 px ones.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import segmentation_models_pytorch as smp
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from predictors.kernels import RESIZE_KERNELS, check_kernel, resize_kernel
from semsight_bench.errors import UserError
from semsight_bench.semantics import NUM_CLASSES, NUM_ROOM_CLASSES

QUERY_MODES = ("film", "global_channel")
_UNET_CHANNELS = (256, 128, 64, 32, 16)


class FiLMTargetHead(nn.Module):
    """Query embedding -> FiLM(gamma, beta) on decoder features -> conv head -> (B,1,h,w) logits."""

    def __init__(self, channels: int, num_queries: int = NUM_ROOM_CLASSES, hidden: int | None = None) -> None:
        super().__init__()
        hidden = hidden or max(16, min(channels, 64))
        self.embed = nn.Embedding(num_queries, 2 * channels)
        nn.init.normal_(self.embed.weight, std=0.1)
        self.head = nn.Sequential(nn.Conv2d(channels, hidden, 3, padding=1, bias=False),
                                  nn.BatchNorm2d(hidden), nn.ReLU(inplace=True), nn.Conv2d(hidden, 1, 1))

    def forward(self, features: Tensor, query: Tensor) -> Tensor:
        gamma, beta = self.embed(query.long()).to(features.dtype).chunk(2, dim=1)
        modulated = features * (1.0 + gamma[:, :, None, None]) + beta[:, :, None, None]
        return self.head(modulated)


class SMPForesightNet(nn.Module):
    """smp encoder/decoder with a global head (10 classes) and a query-conditioned target head."""

    def __init__(self, arch: Literal["pspnet", "unet"] = "pspnet", encoder_name: str = "resnet50",
                 encoder_depth: int = 3, encoder_weights: str | None = None, in_channels: int = 14,
                 query_mode: str = "film", encoder_output_stride: int | None = None,
                 psp_out_channels: int = 512, psp_dropout: float = 0.2,
                 decoder_channels: Sequence[int] | None = None, input_downsample: int = 1,
                 resize_kernel: str = "auto", channels_last: bool = False) -> None:
        super().__init__()
        #: Convert the input to channels-last after the ``input_downsample`` pooling, not before: pooling
        #: the contiguous input and converting the small result is faster (bench_score.py).
        self.channels_last = bool(channels_last)
        self.resize_kernel = check_kernel(str(resize_kernel), RESIZE_KERNELS, "resize_kernel")
        if int(input_downsample) < 1:
            raise UserError(f"input_downsample: must be an integer >= 1, got {input_downsample}")
        self.input_downsample = int(input_downsample)
        if query_mode not in QUERY_MODES:
            raise UserError(f"query_mode: unknown mode {query_mode!r}; expected one of "
                            f"{', '.join(QUERY_MODES)}")
        if not 1 <= int(encoder_depth) <= 5:
            raise UserError(f"encoder_depth: must be in 1..5, got {encoder_depth}")
        if int(in_channels) < 1:
            raise UserError(f"in_channels: must be >= 1, got {in_channels}")
        extra = {} if encoder_output_stride is None else {"output_stride": int(encoder_output_stride)}
        try:
            if arch == "pspnet":
                model = smp.PSPNet(
                    encoder_name=encoder_name, encoder_weights=encoder_weights, encoder_depth=encoder_depth,
                    psp_out_channels=psp_out_channels, psp_dropout=psp_dropout, in_channels=in_channels,
                    classes=NUM_CLASSES, upsampling=1, **extra,
                )
                feat_channels = psp_out_channels
            elif arch == "unet":
                channels = tuple(decoder_channels) if decoder_channels else _UNET_CHANNELS[-encoder_depth:]
                if len(channels) != encoder_depth:
                    raise UserError(
                        f"decoder_channels: need {encoder_depth} values (one per encoder stage), got "
                        f"{len(channels)}"
                    )
                model = smp.Unet(
                    encoder_name=encoder_name, encoder_weights=encoder_weights, encoder_depth=encoder_depth,
                    decoder_channels=channels, in_channels=in_channels, classes=NUM_CLASSES, **extra,
                )
                feat_channels = channels[-1]
            else:
                raise UserError(f"arch: unknown architecture {arch!r}; expected pspnet or unet")
        except KeyError as exc:  # smp raises KeyError for an unknown encoder name
            raise UserError(f"encoder_name: {exc.args[0] if exc.args else exc}") from None
        self.arch = arch
        self.query_mode = query_mode
        self.in_channels = int(in_channels)
        stride = 2 ** int(encoder_depth)
        self.divisor = stride if encoder_output_stride is None else min(stride, int(encoder_output_stride))
        self.encoder = model.encoder
        self.decoder = model.decoder
        self.global_head = model.segmentation_head
        self.target_head = FiLMTargetHead(feat_channels) if query_mode == "film" else None
        self._prune_unused_encoder_stages()

    @torch.no_grad()
    def _prune_unused_encoder_stages(self) -> None:
        """Drop encoder children that a shallow ``encoder_depth`` never runs (smp keeps e.g. ResNet's
        layer3/layer4 at depth 3): fewer parameters, smaller checkpoints, and no unused parameters
        under DDP. Found with forward hooks during one eval-mode pass on a zero input (no RNG used)."""
        called: set[str] = set()
        hooks = [child.register_forward_hook(lambda *_, name=name: called.add(name))
                 for name, child in self.encoder.named_children()]
        was_training = self.training
        self.eval()
        try:
            size = max(32, 2 * self.divisor)
            self.encoder(torch.zeros(1, self.in_channels, size, size))
        finally:
            for hook in hooks:
                hook.remove()
            self.train(was_training)
        for name, child in list(self.encoder.named_children()):
            if name not in called and any(True for _ in child.parameters()):
                setattr(self.encoder, name, nn.Identity())

    #: ``forward`` takes ``out_size`` (the ``loss_downsample`` training pass asks for small logits) and
    #: ``pooled`` (an input the batch already pooled by ``input_downsample``)
    accepts_out_size = True
    accepts_pooled_input = True

    def forward(self, x: Tensor, query: Tensor, out_size: tuple[int, int] | None = None,
                pooled: bool = False) -> tuple[Tensor, Tensor]:
        """(B,in,H,W), (B,) -> global logits (B,10,H,W), target logits (B,1,H,W); at ``out_size`` instead of
        (H,W) when given (one resize from the decoder's resolution, never a second one). ``pooled``: ``x``
        is the input already average-pooled by ``input_downsample`` (H,W are then k times its size)."""
        k = self.input_downsample
        h, w = (x.shape[-2] * k, x.shape[-1] * k) if pooled else x.shape[-2:]
        if x.shape[1] != self.in_channels:
            raise ValueError(f"input x: expected {self.in_channels} channels, got {x.shape[1]}")
        divisor = self.divisor * k
        if h % divisor or w % divisor:
            raise ValueError(f"input x: height and width must be divisible by {divisor}, got {h}x{w}")
        if k > 1 and not pooled:
            x = F.avg_pool2d(x, k)
        if self.channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        features = self.decoder(self.encoder(x))
        size = (h, w) if out_size is None else (int(out_size[0]), int(out_size[1]))
        global_logits = self.global_head(features)
        if global_logits.shape[-2:] != size:
            global_logits = resize_kernel(self.resize_kernel, global_logits)(global_logits, size)
        if self.target_head is None:
            idx = query.long().view(-1, 1, 1, 1).expand(-1, 1, *size)
            return global_logits, torch.gather(global_logits, 1, idx)
        target_logits = self.target_head(features, query)
        if target_logits.shape[-2:] != size:
            target_logits = resize_kernel(self.resize_kernel, target_logits)(target_logits, size)
        return global_logits, target_logits
