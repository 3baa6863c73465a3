"""`precision: auto`: bf16 autocast only where the hardware computes bf16, float32 elsewhere, everywhere it
is used (benchmark, LightningCLI, navigation). torch's own bf16 checks read the hardware, so the machine
is faked by replacing `semsight_bench.precision.detect_machine`."""

from __future__ import annotations

import json

import lightning  # noqa: F401  (imported at collection: its log handler binds the real stderr, not a capture)
import numpy as np
import pytest
import torch
import yaml

from semsight_bench import precision as P
from semsight_bench.errors import UserError

AVX2 = P.MachineInfo("AMD EPYC (fake)", "AVX2", (), None, None, False)
AMX = P.MachineInfo("Intel Xeon (fake)", "AVX512", ("avx512_bf16", "amx_bf16"), None, None, False)
AMX_CAPPED = P.MachineInfo("Intel Xeon (fake)", "AVX2", ("avx512_bf16", "amx_bf16"), "AVX2", None, False)
GPU_BF16 = P.MachineInfo("AMD EPYC (fake)", "AVX2", (), None, "H100 (fake)", True)
GPU_OLD = P.MachineInfo("AMD EPYC (fake)", "AVX2", (), None, "P100 (fake)", False)


@pytest.fixture
def fake_machine(monkeypatch):
    def use(machine: P.MachineInfo) -> None:
        monkeypatch.setattr(P, "detect_machine", lambda: machine)
    return use


@pytest.mark.parametrize(("machine", "accelerator", "expected"), [
    (AVX2, "auto", "32-true"), (AMX, "auto", "bf16-mixed"), (AMX, "cpu", "bf16-mixed"),
    (AMX_CAPPED, "auto", "32-true"), (GPU_BF16, "auto", "bf16-mixed"), (GPU_BF16, "gpu", "bf16-mixed"),
    (GPU_BF16, "cpu", "32-true"), (GPU_OLD, "auto", "32-true"), (AMX, None, "bf16-mixed"),
])
def test_auto_resolves_by_the_hardware(machine, accelerator, expected):
    choice = P.resolve_precision("auto", accelerator, machine)
    assert choice.value == expected and choice.requested == "auto" and choice.reason


def test_no_bf16_emulation_by_default_and_the_reason_says_why():
    choice = P.resolve_precision(None, "auto", AVX2)  # a config without precision gets auto
    assert choice.value == "32-true" and "avx512_bf16" in choice.reason and "emulated" in choice.reason
    assert "ONEDNN" not in choice.reason
    assert "capped at AVX2" in P.resolve_precision("auto", "cpu", AMX_CAPPED).reason


def test_explicit_precision_wins_and_old_names_are_refused():
    assert P.resolve_precision("bf16-mixed", "cpu", AVX2).value == "bf16-mixed"
    assert P.resolve_precision("32-true", "cpu", AMX).reason == "set explicitly"
    with pytest.raises(UserError, match=r"trainer.precision: '32' is not a precision name.*32-true"):
        P.resolve_precision("32", where="trainer.precision")


def test_detect_machine_reads_this_machine():
    m = P.detect_machine()
    assert m.cpu_capability == str(torch.backends.cpu.get_cpu_capability())
    assert set(m.cpu_bf16_flags) <= set(P.BF16_CPU_FLAGS)
    assert m.cpu_model in m.describe()


def test_navigation_precision_vocabulary_is_trainings():
    from semsight_bench.navigation.config import NavigationConfig

    assert NavigationConfig().precision == "auto"
    assert NavigationConfig(precision="bf16-mixed").validate().precision == "bf16-mixed"
    for old in ("32", "bf16", "fp16"):
        with pytest.raises(UserError, match="--precision: expected one of auto, 32-true, bf16-mixed"):
            NavigationConfig(precision=old).validate()


class _Heads(torch.nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.conv = torch.nn.Conv2d(14, 11, 1)
        self.dtypes: list[torch.dtype] = []

    def forward(self, x, q):
        out = self.conv(x)
        self.dtypes.append(out.dtype)
        return out[:, :10], out[:, 10:]


@pytest.mark.parametrize(("machine", "dtype"), [(AVX2, torch.float32), (AMX, torch.bfloat16)])
def test_navigation_auto_follows_the_machine(fake_machine, machine, dtype):
    from semsight_bench.navigation.runner import BatchedPredictor

    fake_machine(machine)
    net = _Heads()
    predictor = BatchedPredictor(net, precision="auto")
    assert predictor.precision == ("bf16-mixed" if dtype == torch.bfloat16 else "32-true")
    with predictor._autocast():
        net(torch.zeros(1, 14, 4, 4), torch.zeros(1, dtype=torch.long))
    assert net.dtypes == [dtype]


TINY = {
    "name": "tiny",
    "data": {"layouts": 6, "layouts_per_shard": 2, "workers": 1, "seed": 3, "splits": [0.34, 0.33, 0.33],
             "sim": {"max_steps": 20, "frame_every": 10, "num_frames": 2}},
    "datamodule": {"train_frames": [0], "batch_size": 2, "num_workers": 0, "crop_size": 64,
                   "persistent_workers": False},
    "trainer": {"max_steps": 1, "val_check_interval": 1, "check_val_every_n_epoch": None,
                "limit_val_batches": 1, "limit_test_batches": 1, "accelerator": "cpu",
                "enable_progress_bar": False},
    "models": [{"name": "PSPNet", "class_path": "PSPNet",
                "init_args": {"encoder_name": "resnet18", "encoder_depth": 3, "psp_out_channels": 8}}],
    "navigation": {"episodes": 1, "max_steps": 10, "predictors": ["PSPNet"], "pq_sources": ["target"]},
    "figures": {"enabled": False},
}


def test_benchmark_stores_the_resolved_precision_and_the_machine(fake_machine, tmp_path, capsys):
    from semsight_bench.cli import main

    fake_machine(AVX2)
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(yaml.safe_dump({**TINY, "trainer": {**TINY["trainer"], "precision": "auto"}}))
    out = tmp_path / "out"
    assert main(["benchmark", "--config", str(cfg), "--out", str(out), "--set",
                 "navigation.max_steps=12"]) == 0
    log = capsys.readouterr().out
    assert log.count("precision: 32-true") == 1 and "AMD EPYC (fake)" in log
    run_yaml = yaml.safe_load((out / "runs/PSPNet-seed0/run.yaml").read_text())
    assert run_yaml["trainer"]["precision"] == "32-true"  # a valid `fit --config` file
    result = json.loads((out / "runs/PSPNet-seed0/result.json").read_text())
    assert result["precision"] == "32-true" and result["precision_requested"] == "auto"
    assert "avx512_bf16" in result["precision_reason"] and "AMD EPYC (fake)" in result["machine"]
    md = (out / "results.md").read_text()
    assert f"--out {out} --set navigation.max_steps=12`" in md  # the command line as it was given
    assert "- precision: 32-true (float32: the CPU has no avx512_bf16/amx_bf16" in md
    nav = json.loads((out / "navigation/PSPNet-target.json").read_text())
    assert nav["config"]["navigation"]["precision"] == "auto"  # as written; resolved beside it, with why
    assert nav["config"]["precision"]["precision"] == "32-true"
    assert "avx512_bf16" in nav["config"]["precision"]["precision_reason"]
    assert np.isfinite(result["inside_pa"])
