"""Every checkpoint loads everywhere, and a predictor from the user's own module runs through the benchmark.

Producers: `fit` (a learned and a fitted non-learned predictor) and `benchmark` (a user's predictor named
by dotted path, the README's `userpred.TinyConv`, a built-in PSPNet and the fitted FrequencyPrior).
Consumers: `test --ckpt_path`, `predict --ckpt_path`, `navigate --ckpt` and `figures --ckpt`.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest
import yaml

from semsight_bench.cli import main
from tests.helpers import ROOT

QUIET = ["--trainer.enable_progress_bar", "false", "--trainer.enable_model_summary", "false",
         "--trainer.accelerator", "cpu", "--trainer.devices", "1", "--trainer.logger", "false"]


def readme_snippet() -> str:
    """The README's "add your own predictor" code block (the python block defining TinyConv)."""
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)
    found = [b for b in blocks if "class TinyConv(" in b]
    assert len(found) == 1, "README.md must hold one python block defining TinyConv"
    return found[0]


@pytest.fixture(scope="module")
def user_module(tmp_path_factory) -> Path:
    """The README snippet saved as userpred.py in a folder outside the repository, put on sys.path."""
    folder = tmp_path_factory.mktemp("user_code")
    (folder / "userpred.py").write_text(readme_snippet())
    sys.path.insert(0, str(folder))
    yield folder
    sys.path.remove(str(folder))
    sys.modules.pop("userpred", None)


@pytest.fixture(scope="module")
def dataset(benchmark_run) -> Path:
    """The dataset the benchmark generated (6 procedural layouts, 30-step episodes)."""
    return benchmark_run / "data"


def _data_args(ds: Path) -> list[str]:
    return ["--data", "ExplorationDataModule", "--data.data_dir", str(ds), "--data.num_workers", "0",
            "--data.batch_size", "2", "--data.crop_size", "64", "--data.persistent_workers", "false"]


@pytest.fixture(scope="module")
def benchmark_run(user_module, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("bench") / "out"
    cfg = {
        "name": "own-predictor",
        "data": {"layouts": 6, "layouts_per_shard": 2, "splits": [0.34, 0.33, 0.33], "seed": 2, "workers": 1,
                 "sim": {"max_steps": 30, "frame_every": 3, "num_frames": 10},
                 "frame": {"kind": "centred", "canvas": 256}},
        "datamodule": {"batch_size": 2, "num_workers": 0, "crop_size": 64, "persistent_workers": False},
        "trainer": {"max_steps": 2, "val_check_interval": 2, "check_val_every_n_epoch": None,
                    "limit_val_batches": 1, "limit_test_batches": 2, "accelerator": "cpu",
                    "enable_progress_bar": False, "log_every_n_steps": 1},
        "models": [
            {"name": "TinyConv", "class_path": "userpred.TinyConv", "init_args": {"width": 8}},
            {"name": "PSPNet", "class_path": "PSPNet",
             "init_args": {"encoder_name": "resnet18", "encoder_depth": 3, "psp_out_channels": 16}},
            {"name": "FrequencyPrior", "class_path": "FrequencyPrior", "train": False},
        ],
        "navigation": {"episodes": 2, "max_steps": 30, "predictors": ["TinyConv"], "render": 0,
                       "batch_size": 2},
        "figures": {"enabled": False},
    }
    path = out.parent / "own.yaml"
    path.write_text(yaml.safe_dump(cfg))
    assert main(["benchmark", "--config", str(path), "--out", str(out)]) == 0
    return out


def test_benchmark_runs_a_predictor_from_the_users_module(benchmark_run):
    md = (benchmark_run / "results.md").read_text()
    assert "| TinyConv |" in md
    assert "semsight (TinyConv" in md  # navigation with the user's predictor
    run_yaml = yaml.safe_load((benchmark_run / "runs/TinyConv-seed0/run.yaml").read_text())
    assert run_yaml["model"]["class_path"] == "userpred.TinyConv"


@pytest.fixture(scope="module")
def fit_runs(dataset, tmp_path_factory) -> dict[str, tuple[Path, Path]]:
    """(config.yaml, checkpoint) of `fit` for a learned and a fitted non-learned predictor."""
    runs = {}
    for name, model in (("fit-learned", ["--model", "UNet", "--model.encoder_name", "resnet18",
                                         "--model.encoder_depth", "3", "--model.decoder_channels",
                                         "[16, 8, 8]"]),
                        ("fit-nonlearned", ["--model", "FrequencyPrior"])):
        root = tmp_path_factory.mktemp(name)
        assert main(["fit", *model, *_data_args(dataset), *QUIET[:-2], "--trainer.max_steps", "2",
                     "--trainer.limit_val_batches", "1", "--trainer.num_sanity_val_steps", "0",
                     "--trainer.default_root_dir", str(root)]) == 0
        ckpts = sorted(root.rglob("*.ckpt"))
        configs = sorted(root.rglob("config.yaml"))
        assert ckpts and configs
        runs[name] = (configs[0], ckpts[-1])
    return runs


def _producer(name: str, request) -> tuple[Path, Path]:
    if name.startswith("fit-"):
        return request.getfixturevalue("fit_runs")[name]
    run_id = {"bench-user": "TinyConv-seed0", "bench-learned": "PSPNet-seed0",
              "bench-nonlearned": "FrequencyPrior-seed0"}[name]
    run_dir = request.getfixturevalue("benchmark_run") / "runs" / run_id
    return run_dir / "run.yaml", run_dir / "checkpoints" / "final.ckpt"


PRODUCERS = ["fit-learned", "fit-nonlearned", "bench-user", "bench-learned", "bench-nonlearned"]


@pytest.mark.parametrize("producer", PRODUCERS)
def test_checkpoint_loads_in_test_predict_navigate_figures(producer, request, dataset, tmp_path, capsys):
    request.getfixturevalue("user_module")
    config, ckpt = _producer(producer, request)
    here = ["--trainer.default_root_dir", str(tmp_path)]  # LightningCLI saves config.yaml there
    assert main(["test", "--config", str(config), *QUIET, *here, "--trainer.limit_test_batches", "1",
                 "--ckpt_path", str(ckpt)]) == 0, capsys.readouterr().err
    preds = tmp_path / "preds"
    assert main(["predict", "--config", str(config), *QUIET, *here, "--trainer.limit_predict_batches", "1",
                 "--prediction_writer.output_dir", str(preds), "--ckpt_path", str(ckpt)]) == 0, \
        capsys.readouterr().err
    assert list(preds.rglob("*.npz")), "predict wrote no predictions"
    nav = tmp_path / "nav.json"
    assert main(["navigate", "--data", str(dataset), "--episodes", "1", "--policies", "semsight",
                 "--ckpt", str(ckpt), "--out", str(nav), "--max-steps", "20", "--device", "cpu"]) == 0, \
        capsys.readouterr().err
    assert nav.is_file()
    figs = tmp_path / "figs"
    assert main(["figures", "--data", str(dataset), "--out", str(figs), "--ckpt", str(ckpt),
                 "--kinds", "fig5", "--samples", "1"]) == 0, capsys.readouterr().err
    assert list(figs.glob("*.png"))
