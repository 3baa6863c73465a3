"""The predictor base class: schedule, checks, hparams."""

from __future__ import annotations

import math

import pytest
import torch

from semsight_bench.errors import UserError
from tests.helpers import TINY_PSP, synthetic_batch


def test_poly_schedule_endpoints_and_shape():
    from predictors.base import poly_lr_factor

    lr, mn = 5e-4, 1e-5
    assert poly_lr_factor(0, 100, lr, mn, 0.9) * lr == pytest.approx(lr)
    assert poly_lr_factor(100, 100, lr, mn, 0.9) * lr == pytest.approx(mn)
    assert poly_lr_factor(1000, 100, lr, mn, 0.9) * lr == pytest.approx(mn)
    mid = poly_lr_factor(50, 100, lr, mn, 0.9) * lr
    assert mid == pytest.approx(0.5**0.9 * (lr - mn) + mn)


def test_scheduler_steps_per_iteration():
    from predictors import PSPNet

    model = PSPNet(**TINY_PSP, max_steps=10)
    cfg = model.configure_optimizers()
    opt, sched = cfg["optimizer"], cfg["lr_scheduler"]["scheduler"]
    assert cfg["lr_scheduler"]["interval"] == "step"
    assert opt.param_groups[0]["lr"] == pytest.approx(5e-4)
    for _ in range(10):
        opt.step()
        sched.step()
    assert opt.param_groups[0]["lr"] == pytest.approx(1e-5)


@pytest.mark.parametrize(
    "kwargs, field",
    [({"lr": 0.0}, "lr"), ({"lr": -1.0}, "lr"), ({"lr": math.nan}, "lr"),
     ({"supervision": "some"}, "supervision"), ({"min_lr": 1.0}, "min_lr"),
     ({"lambda_global": -1.0}, "lambda_global"), ({"max_steps": 0}, "max_steps"),
     ({"class_weights": [1.0, 2.0]}, "class_weights"), ({"query_mode": "concat"}, "query_mode"),
     ({"encoder_name": "no_such_encoder"}, "encoder_name")],
)
def test_bad_config_values_fail_clearly(kwargs, field):
    from predictors import PSPNet

    with pytest.raises(UserError, match=field):
        PSPNet(**{**TINY_PSP, **kwargs})


def test_hparams_saved():
    from predictors import PSPNet, UNet

    m = PSPNet(**TINY_PSP, lambda_area=0.5, query_mode="global_channel")
    assert m.hparams.encoder_name == "resnet18" and m.hparams.lambda_area == 0.5
    assert m.hparams.query_mode == "global_channel" and m.hparams.in_channels == 14
    u = UNet(encoder_name="resnet18", encoder_depth=3, supervision="all")
    assert u.hparams.supervision == "all" and u.hparams.encoder_depth == 3


def test_class_weights_buffer_in_state_dict():
    from predictors import PSPNet

    w = torch.arange(1, 11, dtype=torch.float32)
    m = PSPNet(**TINY_PSP, class_weights=w)
    assert torch.equal(m.state_dict()["class_weights"], w)


def test_input_channel_mismatch_in_batch_is_clear():
    from predictors import PSPNet

    m = PSPNet(**TINY_PSP)
    batch = synthetic_batch(2)
    batch["x"] = batch["x"][:, :12]
    with pytest.raises(UserError, match="in_channels=14"):
        m.training_step(batch, 0)
