"""`semsight-bench fit|validate|test|predict` end to end on a tiny dataset, and its bad-input messages."""

from __future__ import annotations

import functools
import os
from pathlib import Path

import numpy as np
import pytest

from semsight_bench.cli import main
from semsight_bench.cli.lightning_cmd import condense_error, explicit_model_keys
from semsight_bench.precision import MachineInfo

TINY_MODEL = ["--model", "PSPNet", "--model.encoder_name", "resnet18", "--model.encoder_depth", "3",
              "--model.psp_out_channels", "16"]
QUIET = ["--trainer.enable_progress_bar", "false", "--trainer.enable_model_summary", "false",
         "--trainer.accelerator", "cpu", "--trainer.devices", "1", "--trainer.num_sanity_val_steps", "0"]


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    from datamodules.synthetic import write_synthetic_dataset

    out = tmp_path_factory.mktemp("cli") / "ds"
    write_synthetic_dataset(out, layouts=10, layouts_per_shard=5, size=128, steps=20, num_frames=2)
    return out


def _data(ds: Path) -> list[str]:
    return ["--data", "ExplorationDataModule", "--data.data_dir", str(ds), "--data.num_workers", "0",
            "--data.batch_size", "2", "--data.train_frames", "[0, 1]", "--data.eval_frames", "[1]",
            "--data.crop_size", "64"]


@pytest.fixture(scope="module")
def fitted(dataset, tmp_path_factory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("run")
    rc = main(["fit", *TINY_MODEL, *_data(dataset), *QUIET, "--trainer.max_steps", "2",
               "--trainer.limit_val_batches", "1", "--trainer.default_root_dir", str(root)])
    assert rc == 0
    ckpts = sorted(root.rglob("*.ckpt"))
    assert ckpts, "fit wrote no checkpoint"
    return root, ckpts[-1]


def test_fit_writes_checkpoint_and_config(fitted):
    root, ckpt = fitted
    import torch

    state = torch.load(ckpt, weights_only=False, map_location="cpu")
    assert state["global_step"] == 2
    assert state["hyper_parameters"]["in_channels"] == 14  # linked from data.num_channels
    assert state["hyper_parameters"]["encoder_name"] == "resnet18"
    assert not torch.all(state["state_dict"]["class_weights"] == 1)  # linked from the manifest's frequencies
    assert list(root.rglob("config.yaml"))


def test_test_and_validate_log_contract_metrics(fitted, dataset, capsys):
    root, ckpt = fitted
    rc = main(["test", *TINY_MODEL, *_data(dataset), *QUIET, "--trainer.logger", "false",
               "--trainer.default_root_dir", str(root), "--ckpt_path", str(ckpt)])
    assert rc == 0
    out = capsys.readouterr().out
    for key in ("test/inside/pa", "test/inside/miou", "test/inside/f1_bedroom", "test/inside/pq_auc",
                "test/canvas/fwiou", "test/canvas/pa", "test/canvas/sc", "test/canvas/pq_ece", "test/loss"):
        assert key in out
    rc = main(["validate", "--model", "CopyObserved", *_data(dataset), *QUIET, "--trainer.logger", "false",
               "--trainer.default_root_dir", str(root)])
    assert rc == 0
    assert "val/inside/pa" in capsys.readouterr().out


def test_predict_writes_arrays_and_pngs(fitted, dataset, tmp_path):
    root, ckpt = fitted
    out = tmp_path / "pred"
    rc = main(["predict", *TINY_MODEL, *_data(dataset), *QUIET, "--trainer.logger", "false",
               "--trainer.default_root_dir", str(root), "--ckpt_path", str(ckpt),
               "--prediction_writer.output_dir", str(out)])
    assert rc == 0
    npz = sorted(out.glob("*.npz"))
    pngs = sorted(out.glob("*.png"))
    assert len(npz) == 1 and len(pngs) == 1  # 1 test layout x eval frame [1]
    umask = os.umask(0)
    os.umask(umask)
    assert npz[0].stat().st_mode & 0o777 == 0o666 & ~umask  # written atomically, not left at mkstemp's 0600
    assert not list(out.glob("*.tmp"))
    with np.load(npz[0]) as d:
        assert d["completed"].shape == (128, 128) and d["completed"].dtype == np.uint8
        assert d["labels"].shape == (128, 128) and d["target_prob"].dtype == np.float32
        assert np.all((d["target_prob"] >= 0) & (d["target_prob"] <= 1))
        explored = d["explored"]
        assert explored.any()
        # completed = observed labels where explored (the ground truth there), prediction elsewhere
        assert np.array_equal(d["completed"][explored], d["labels"][explored])
        assert np.array_equal(d["completed"][~explored], d["predicted"][~explored])


def test_unknown_model_name_is_one_readable_line(dataset, capsys):
    rc = main(["fit", "--model", "PSPNett", *_data(dataset)])
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert rc == 2
    assert err.startswith("semsight-bench: error: model:") and "PSPNett" in err
    assert "import path" in err  # jsonargparse's own words are kept
    assert "PSPNet" in err and "UNet" in err


def test_unknown_model_in_config_file(dataset, tmp_path, capsys):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("model:\n  class_path: NoSuchNet\n")
    assert main(["fit", "--config", str(cfg), *_data(dataset)]) == 2
    err = capsys.readouterr().err
    assert "model:" in err and "NoSuchNet" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    "args, expected",
    [(["--model.lr", "-1"], "lr: must be a finite number > 0"),
     (["--model.lr", "0"], "lr: must be a finite number > 0"),
     (["--model.supervision", "foo"], "model.supervision: Expected a typing.Literal"),
     (["--model.query_mode", "concat"], "model.query_mode"),
     (["--model.no_such_option", "1"], "Option 'no_such_option' is not accepted")],
)
def test_out_of_range_config_values_fail_clearly(dataset, capsys, args, expected):
    rc = main(["fit", *TINY_MODEL, *args, *_data(dataset), *QUIET])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    last = err.splitlines()[-1]  # the one-line message (Lightning/jsonargparse warnings may precede it)
    assert last.startswith("semsight-bench: error:") and expected in last, err
    assert "Traceback" not in err and "usage:" not in err


def test_checkpoint_from_another_channel_count_fails_clearly(fitted, capsys):
    root, ckpt = fitted
    data12 = ["--data", "tests.helpers.SyntheticDataModule", "--data.num_channels", "12",
              "--data.size", "64"]
    rc = main(["test", *TINY_MODEL, *data12, *QUIET, "--trainer.logger", "false",
               "--trainer.default_root_dir", str(root), "--ckpt_path", str(ckpt)])
    err = capsys.readouterr().err
    assert rc == 2
    assert "in_channels=14" in err and "in_channels=12" in err


def test_explicit_model_flags_win_over_the_checkpoint(fitted, dataset, monkeypatch):
    """``--ckpt_path``: the checkpoint's hyperparameters win over the config, not over ``--model.*`` flags."""
    import lightning as L

    root, ckpt = fitted
    seen: list[dict] = []

    @functools.wraps(L.Trainer.validate)  # LightningCLI reads the subcommand's arguments from its signature
    def spy(self, model=None, *a, **k):
        seen.append(dict(model.hparams))
        return []

    monkeypatch.setattr(L.Trainer, "validate", spy)
    common = [*_data(dataset), *QUIET, "--trainer.logger", "false", "--trainer.default_root_dir", str(root),
              "--ckpt_path", str(ckpt)]
    assert main(["validate", *TINY_MODEL, "--model.tta", "true", "--model.metric_tolerance=1", *common]) == 0
    assert main(["validate", *TINY_MODEL, *common]) == 0
    assert (seen[0]["tta"], seen[0]["metric_tolerance"]) == (True, 1)
    assert (seen[1]["tta"], seen[1]["metric_tolerance"]) == (False, 2)  # the checkpoint's values


def test_explicit_model_keys_reads_both_flag_forms():
    argv = ["--model", "PSPNet", "--model.tta", "true", "--model.init_args.lr=1e-3", "--model.help",
            "--data.x"]
    assert explicit_model_keys(argv) == {"tta", "lr"}


def test_condense_error_keeps_the_specific_line():
    msg = ('Parser key "model":\n  Does not validate against any of the Union subtypes\n  Subtypes: [x]\n'
           "  Errors:\n    - Problem with given class_path 'predictors.PSPNet':\n"
           '        Parser key "lr":\n          Expected a <class \'float\'>. Got value: abc\n'
           "    - Expected a <class 'NoneType'>\n  Given value type: y")
    assert condense_error(msg) == "model.lr: Expected a <class 'float'>. Got value: abc"
    assert condense_error("plain message\nmore") == "plain message"


def test_help_exits_zero(capsys):
    assert main(["fit", "--help"]) == 0
    assert "--model" in capsys.readouterr().out


@pytest.mark.parametrize(("machine", "expected"), [
    (MachineInfo("AMD EPYC (fake)", "AVX2", (), None, None, False), "32-true"),
    (MachineInfo("Intel Xeon (fake)", "AVX512", ("amx_bf16",), None, None, False), "bf16-mixed")])
def test_trainer_precision_auto_resolves_for_the_machine(dataset, monkeypatch, machine, expected, tmp_path,
                                                         capsys):
    """``precision: auto`` (the default) reaches Lightning as bf16-mixed only on a CPU with bf16 units."""
    import lightning as L

    from semsight_bench import precision as P
    from semsight_bench.cli.lightning_cmd import run_lightning

    monkeypatch.setattr(P, "detect_machine", lambda: machine)
    seen: dict[str, str] = {}
    real_init = L.Trainer.__init__

    @functools.wraps(real_init)  # jsonargparse still reads Trainer's signature through the spy
    def spy(self, *a, **k):
        seen["precision"] = k.get("precision")
        real_init(self, *a, **k)
        raise SystemExit(0)  # stop before any data is read: only the Trainer's arguments matter here

    monkeypatch.setattr(L.Trainer, "__init__", spy)
    code = run_lightning(["fit", *TINY_MODEL, *_data(dataset), *QUIET, "--trainer.logger", "false",
                          "--trainer.default_root_dir", str(tmp_path)])
    assert code == 0 and seen["precision"] == expected
    assert f"precision auto -> {expected}" in capsys.readouterr().err
