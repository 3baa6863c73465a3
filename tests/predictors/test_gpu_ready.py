"""GPU readiness checked on CPU: bf16-mixed precision, channels_last, DDP (slow, 2 CPU processes)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
import torch

from predictors import PSPNet, UNet
from tests.helpers import ROOT, TINY_PSP, SyntheticDataModule, synthetic_batch


def test_bf16_mixed_precision_trains_on_cpu(tmp_path):
    from lightning.pytorch import Trainer

    torch.manual_seed(0)
    model = PSPNet(**TINY_PSP)
    before = {k: v.clone() for k, v in model.state_dict().items()}
    trainer = Trainer(max_steps=2, precision="bf16-mixed", accelerator="cpu", devices=1, logger=False,
                      enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False,
                      limit_val_batches=0, default_root_dir=tmp_path)
    trainer.fit(model, SyntheticDataModule(num_samples=4, batch_size=2, size=32))
    assert trainer.global_step == 2
    loss = trainer.callback_metrics["train/loss"]
    assert torch.isfinite(loss)
    changed = [k for k, v in model.state_dict().items()
               if v.dtype.is_floating_point and not torch.equal(v, before[k])]
    assert changed and all(v.dtype == torch.float32
                           for v in model.state_dict().values() if v.dtype.is_floating_point)


@pytest.mark.parametrize("cls, kwargs",
                         [(PSPNet, TINY_PSP), (UNet, {"encoder_name": "resnet18", "encoder_depth": 3})])
def test_channels_last_gives_the_same_outputs(cls, kwargs):
    torch.manual_seed(0)
    ref = cls(**kwargs).eval()
    cl = cls(**kwargs, channels_last=True).eval()
    cl.load_state_dict(ref.state_dict())
    cl.to(memory_format=torch.channels_last)
    batch = synthetic_batch(2, 32)
    with torch.no_grad():
        g0, t0 = ref(batch["x"], batch["query"])
        g1, t1 = cl(batch["x"], batch["query"])
    assert torch.allclose(g0, g1, atol=1e-4) and torch.allclose(t0, t1, atol=1e-4)


def test_channels_last_setup_converts_the_weights():
    model = PSPNet(**TINY_PSP, channels_last=True)
    model.setup("fit")
    conv = model.net.encoder.conv1.weight
    assert conv.is_contiguous(memory_format=torch.channels_last)


@pytest.mark.slow
def test_ddp_two_cpu_processes(tmp_path):
    """`--trainer.strategy ddp` with 2 CPU processes runs fit end to end (gloo backend)."""
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    cmd = [sys.executable, "-m", "semsight_bench", "fit", "--model", "PSPNet", "--model.encoder_name",
           "resnet18", "--model.encoder_depth", "3", "--model.psp_out_channels", "16",
           "--data", "tests.helpers.SyntheticDataModule", "--data.size", "32", "--data.batch_size", "2",
           "--trainer.strategy", "ddp", "--trainer.accelerator", "cpu", "--trainer.devices", "2",
           "--trainer.max_steps", "2", "--trainer.limit_val_batches", "1", "--trainer.enable_progress_bar",
           "false", "--trainer.default_root_dir", str(tmp_path)]
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]
    assert list(tmp_path.rglob("*.ckpt"))
