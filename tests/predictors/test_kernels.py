"""`predictors.kernels`: the loss and resize kernels give the same values and gradients; ``auto`` follows
the fixed rule for the precision the step runs in; a bad name is one clear error."""

from __future__ import annotations

import pytest
import torch

from predictors import PSPNet
from predictors import kernels as K
from semsight_bench.errors import UserError


def _inputs(seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    logits = torch.randn(2, 10, 16, 16, generator=g, dtype=torch.float64, requires_grad=True)
    labels = torch.randint(0, 10, (2, 16, 16), generator=g)
    mask = (torch.rand(2, 16, 16, generator=g) > 0.3).double()
    weights = torch.rand(10, generator=g, dtype=torch.float64) + 0.5
    return logits, labels, mask, weights


@pytest.mark.parametrize("dice_count", [0, 6])
def test_loss_kernels_agree_in_value_and_gradient(dice_count):
    values, grads = [], []
    for name in K.LOSS_KERNELS:
        logits, labels, mask, weights = _inputs()
        bce, dice = K._LOSS[name](logits, labels, mask, weights, 0, dice_count)
        (bce + 0.7 * dice).backward()
        values.append(torch.stack([bce, dice]).detach())
        grads.append(logits.grad)
    torch.testing.assert_close(values[0], values[1])
    torch.testing.assert_close(grads[0], grads[1])


def test_resize_kernels_agree():
    x = torch.randn(2, 3, 8, 8, dtype=torch.float64)
    torch.testing.assert_close(K.resize_kernel("matmul", x)(x, (32, 24)),
                               K.resize_kernel("interpolate", x)(x, (32, 24)))


def test_auto_follows_the_rule_for_the_active_precision(monkeypatch):
    x = torch.zeros(1)
    assert K.loss_kernel("auto", x) is K._LOSS[K.rule_for("cpu", False)[0]]
    with torch.autocast("cpu", dtype=torch.bfloat16):
        assert K.resize_kernel("auto", x) is K._RESIZE[K.rule_for("cpu", True)[1]]
    monkeypatch.setitem(K.KERNEL_RULE, ("cpu", "float32"), ("autograd", "interpolate"))
    assert K.loss_kernel("auto", x) is K.autograd_bce_dice_labels
    assert K.resize_kernel("auto", x) is K.interpolate_bilinear
    with torch.autocast("cpu", dtype=torch.bfloat16):  # the bf16 row is its own
        assert K.loss_kernel("auto", x) is K._LOSS[K.KERNEL_RULE[("cpu", "bfloat16")][0]]
    assert K.rule_for("cuda", False) == ("autograd", "interpolate")  # an unmeasured device: the CPU's row


def test_explicit_kernels_reach_the_step_and_bad_names_are_refused():
    model = PSPNet(encoder_name="resnet18", encoder_depth=3, psp_out_channels=8, loss_kernel="autograd",
                   resize_kernel="interpolate")
    assert model.loss_kernel == "autograd" and model.net.resize_kernel == "interpolate"
    assert model.hparams["loss_kernel"] == "autograd"
    with pytest.raises(UserError, match="loss_kernel: expected one of auto, fused, autograd, got 'fast'"):
        PSPNet(encoder_name="resnet18", encoder_depth=3, psp_out_channels=8, loss_kernel="fast")
    with pytest.raises(UserError, match="resize_kernel: expected one of auto, matmul, interpolate"):
        PSPNet(encoder_name="resnet18", encoder_depth=3, psp_out_channels=8, resize_kernel="nearest")


def test_step_values_do_not_depend_on_the_kernels():
    torch.manual_seed(0)
    batch = {"x": torch.rand(2, 14, 64, 64), "query": torch.tensor([0, 2]),
             "labels": torch.randint(0, 10, (2, 64, 64)), "explored": torch.rand(2, 64, 64) > 0.5,
             "target": torch.zeros(2, 64, 64)}
    losses = []
    for loss, resize in (("fused", "matmul"), ("autograd", "interpolate")):
        torch.manual_seed(1)
        model = PSPNet(encoder_name="resnet18", encoder_depth=3, psp_out_channels=8, lambda_dice=1.0,
                       loss_kernel=loss, resize_kernel=resize).eval()
        losses.append(model._step(batch)[2]["loss"].detach())
    torch.testing.assert_close(losses[0], losses[1], rtol=1e-5, atol=1e-6)
