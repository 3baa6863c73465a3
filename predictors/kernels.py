"""The two interchangeable kernels of a training step, chosen per precision by a fixed, measured rule.

- loss: ``fused`` (`predictors.fused_loss`: the global BCE and the Dice term as one autograd node with
  a closed-form backward) or ``autograd`` (the same sums op by op, differentiated by autograd);
- resize: ``matmul`` (`predictors.upsample.resize_bilinear`: two matrix products, a dense backward) or
  ``interpolate`` (``F.interpolate``, whose backward scatters).

Both pairs give the same values and gradients (tests compare them); only the speed differs. ``auto``
reads the precision the step runs in (float32, or bfloat16 under autocast) and the device from the
tensors, never a start-up timing, so a machine always runs the same kernels. The rule is the table
`KERNEL_RULE`, measured by ``benchmarks/bench_step.py`` (docs/performance.md): on the CPU the fused
loss and the matrix-product resize are the faster pair in float32 (an AVX2-only CPU) and under bf16
autocast (a CPU with AMX); on CUDA nothing was measured, and the CPU's choice is kept.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
import torch.nn.functional as F
from torch import Tensor

from predictors.fused_loss import masked_bce_dice_labels
from predictors.loss import masked_soft_dice_labels, masked_weighted_bce_labels
from predictors.upsample import resize_bilinear
from semsight_bench.errors import UserError

AUTO = "auto"
LOSS_KERNELS = ("fused", "autograd")
RESIZE_KERNELS = ("matmul", "interpolate")
#: (device type, compute dtype) -> (loss kernel, resize kernel); rows not listed use the CPU float32 row.
KERNEL_RULE: dict[tuple[str, str], tuple[str, str]] = {("cpu", "float32"): ("fused", "matmul"),
                                                       ("cpu", "bfloat16"): ("fused", "matmul")}

LossKernel = Callable[..., tuple[Tensor, Tensor]]
ResizeKernel = Callable[[Tensor, tuple[int, int]], Tensor]


def autograd_bce_dice_labels(logits: Tensor, labels: Tensor, mask: Tensor, weights: Tensor | None = None,
                             dice_first: int = 0, dice_count: int = 0,
                             smooth: float = 1.0) -> tuple[Tensor, Tensor]:
    """`masked_bce_dice_labels`' two terms computed op by op (autograd differentiates each op)."""
    bce = masked_weighted_bce_labels(logits, labels, mask, weights)
    if dice_count == 0:
        return bce, bce.new_zeros(())
    dice = masked_soft_dice_labels(logits, labels, mask, range(dice_first, dice_first + dice_count), smooth)
    return bce, dice


def interpolate_bilinear(x: Tensor, size: tuple[int, int]) -> Tensor:
    """``F.interpolate`` bilinear (align_corners False): the values of `resize_bilinear`."""
    return F.interpolate(x, size=size, mode="bilinear", align_corners=False)


_LOSS: dict[str, LossKernel] = {"fused": masked_bce_dice_labels, "autograd": autograd_bce_dice_labels}
_RESIZE: dict[str, ResizeKernel] = {"matmul": resize_bilinear, "interpolate": interpolate_bilinear}


def check_kernel(name: str, allowed: tuple[str, ...], where: str) -> str:
    """``name`` if it is ``auto`` or one of ``allowed``; else a `UserError` naming ``where``."""
    if name != AUTO and name not in allowed:
        raise UserError(f"{where}: expected one of {', '.join((AUTO, *allowed))}, got {name!r}")
    return name


def rule_for(device_type: str, autocast_bf16: bool) -> tuple[str, str]:
    """The (loss, resize) kernel names `KERNEL_RULE` gives for a device and precision."""
    key = (device_type, "bfloat16" if autocast_bf16 else "float32")
    return KERNEL_RULE.get(key, KERNEL_RULE.get(("cpu", key[1]), KERNEL_RULE[("cpu", "float32")]))


def _auto_rule(like: Tensor) -> tuple[str, str]:
    """`rule_for` on ``like``'s device and the autocast active there: (loss, resize) kernel names."""
    dev = like.device.type
    return rule_for(dev, torch.is_autocast_enabled(dev) and torch.get_autocast_dtype(dev) == torch.bfloat16)


def loss_kernel(name: str, like: Tensor) -> LossKernel:
    """The loss kernel ``name`` (``auto``: by the rule for ``like``'s device and the active autocast)."""
    return _LOSS[_auto_rule(like)[0] if name == AUTO else name]


def resize_kernel(name: str, like: Tensor) -> ResizeKernel:
    """The resize kernel ``name`` (``auto``: by the rule for ``like``'s device and the active autocast)."""
    return _RESIZE[_auto_rule(like)[1] if name == AUTO else name]
