"""`load_predictor`: a checkpoint with or without its predictor class, the --model check, unreadable and
mismatched files."""

from __future__ import annotations

import pytest
import torch

from semsight_bench.errors import UserError
from semsight_bench.lightning.checkpoint import load_predictor
from tests.helpers import tiny_unet


def _save_ckpt(model, path, predictor_class: str | None):
    ckpt = {"state_dict": model.state_dict(), "hyper_parameters": dict(model.hparams),
            "pytorch-lightning_version": "2.6.0"}
    if predictor_class:
        ckpt["predictor_class"] = predictor_class
    torch.save(ckpt, path)


def test_checkpoint_loading(tmp_path):
    model = tiny_unet()
    path = tmp_path / "m.ckpt"
    _save_ckpt(model, path, "predictors.unet.UNet")
    net = load_predictor(path, device="cpu")
    assert type(net).__name__ == "UNet" and not net.training
    for k, v in model.state_dict().items():
        assert torch.equal(net.state_dict()[k], v)
    # no predictor_class entry: needs --model, then works
    _save_ckpt(model, tmp_path / "n.ckpt", None)
    with pytest.raises(UserError, match="--model"):
        load_predictor(tmp_path / "n.ckpt")
    assert type(load_predictor(tmp_path / "n.ckpt", model="UNet", device="cpu")).__name__ == "UNet"
    with pytest.raises(UserError, match="holds a"):
        load_predictor(path, model="PSPNet")
    (tmp_path / "bad.ckpt").write_bytes(b"\x00garbage" * 10)
    with pytest.raises(UserError, match="unreadable checkpoint"):
        load_predictor(tmp_path / "bad.ckpt", model="UNet")
    wrong = tiny_unet(in_channels=9)
    _save_ckpt(wrong, tmp_path / "w.ckpt", "predictors.unet.UNet")
    with pytest.raises(UserError, match="in_channels=9"):
        load_predictor(tmp_path / "w.ckpt")
