"""`semsight-bench navigate` end to end on a tiny generated dataset, predictor loading, and the training callback."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from semsight_bench.cli import main
from semsight_bench.errors import UserError
from semsight_bench.lightning.checkpoint import load_predictor, resolve_class
from semsight_bench.navigation.records import read_results

PROCEDURAL: dict = {}  # the default preset on its smallest drawing board (256 px)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    from semsight_bench.dataset.generate import GenerateConfig, generate_dataset
    from semsight_bench.sim import SimConfig

    out = tmp_path_factory.mktemp("navdata")
    cfg = GenerateConfig(layouts=6, layouts_per_shard=2, splits=(0.34, 0.33, 0.33),
                         sim=SimConfig(max_steps=20, frame_every=2, num_frames=10).to_dict(), procedural=PROCEDURAL,
                         frame={"kind": "centred", "canvas": 256})
    generate_dataset(cfg, out, progress=False)
    return out


def _tiny_unet(**kw):
    from predictors import UNet

    return UNet(encoder_name="resnet18", encoder_depth=3, decoder_channels=[32, 16, 8], **kw)


def test_navigate_end_to_end(dataset, tmp_path, capsys):
    out = tmp_path / "res" / "nav.json"
    rc = main(["navigate", "--data", str(dataset), "--split", "test", "--episodes", "4", "--policies",
               "frontier,semsight,oracle", "--model", "CopyObserved", "--out", str(out), "--max-steps", "120",
               "--render", "2", "--device", "cpu", "--batch-size", "2"])
    assert rc == 0
    text = capsys.readouterr().out
    for word in ("frontier", "semsight", "oracle", "Steps", "SPL", "semsight - frontier"):
        assert word in text
    res = read_results(out)
    assert len(res.episodes) == 4
    assert {r.policy for r in res.records} == {"frontier", "semsight", "oracle"}
    assert len(res.records) == 12
    raw = json.loads(out.read_text())
    assert set(raw) >= {"episodes", "records", "summary", "config"}
    assert raw["config"]["model"] == "CopyObserved"
    assert raw["summary"]["policies"]["oracle"]["overall"]["spl"]["mean"] == pytest.approx(1.0)
    pngs = sorted(out.parent.glob("nav_episode*.png"))
    assert len(pngs) == 2
    # the same episode list again, from the result file: identical frontier records
    out2 = tmp_path / "again.json"
    assert main(["navigate", "--data", str(dataset), "--episodes-file", str(out), "--policies", "frontier",
                 "--out", str(out2), "--max-steps", "120"]) == 0
    again = read_results(out2)
    assert again.records == [r for r in res.records if r.policy == "frontier"]


def test_navigate_with_frequency_prior_fitted_on_train(dataset, tmp_path):
    out = tmp_path / "fp.json"
    assert main(["navigate", "--data", str(dataset), "--episodes", "2", "--policies", "semsight", "--model",
                 "FrequencyPrior", "--out", str(out), "--max-steps", "60"]) == 0
    assert all(r.predictions > 0 for r in read_results(out).records)


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--data", "/nonexistent/dir"], "directory not found"),
        (["--policies", "frontier,wander"], "unknown policy 'wander'"),
        (["--policies", "semsight"], "needs a predictor"),
        (["--episodes", "0"], "--episodes: must be an integer >= 1"),
        (["--policies", "semsight", "--model", "UNet"], "needs its trained weights"),
        (["--policies", "semsight", "--model", "NoSuchNet"], "unknown predictor 'NoSuchNet'"),
        (["--policies", "semsight", "--ckpt", "/nonexistent.ckpt"], "checkpoint not found"),
    ],
)
def test_navigate_bad_input(dataset, tmp_path, capsys, extra, message):
    args = ["navigate", "--data", str(dataset), "--episodes", "2", "--policies", "frontier", "--out",
            str(tmp_path / "x.json")]
    for i in range(0, len(extra), 2):
        if extra[i] in args:
            args[args.index(extra[i]) + 1] = extra[i + 1]
        else:
            args += extra[i : i + 2]
    assert main(args) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x.json").exists()


def _save_ckpt(model, path, predictor_class: str | None):
    ckpt = {"state_dict": model.state_dict(), "hyper_parameters": dict(model.hparams),
            "pytorch-lightning_version": "2.6.0"}
    if predictor_class:
        ckpt["predictor_class"] = predictor_class
    torch.save(ckpt, path)


def test_checkpoint_loading(tmp_path):
    model = _tiny_unet()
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
    wrong = _tiny_unet(in_channels=9)
    _save_ckpt(wrong, tmp_path / "w.ckpt", "predictors.unet.UNet")
    with pytest.raises(UserError, match="in_channels=9"):
        load_predictor(tmp_path / "w.ckpt")
    assert resolve_class("CopyObserved").__name__ == "CopyObserved"


def test_callback_inside_fit(dataset, tmp_path):
    from lightning.pytorch import Trainer

    from datamodules import ExplorationDataModule
    from semsight_bench.lightning.navigation_callback import NavigationEvalCallback

    dm = ExplorationDataModule(data_dir=str(dataset), batch_size=2, num_workers=0, persistent_workers=False,
                               crop_size=192, augment=False)
    model = _tiny_unet(max_steps=2)
    cb = NavigationEvalCallback(every_n=1, episodes=2, layouts=2, max_steps=40, batch_size=2)
    trainer = Trainer(max_steps=2, limit_train_batches=2, limit_val_batches=1, num_sanity_val_steps=1,
                      accelerator="cpu", devices=1, logger=False, enable_checkpointing=False,
                      enable_progress_bar=False, enable_model_summary=False, callbacks=[cb])
    trainer.fit(model, datamodule=dm)
    for key in ("nav/steps", "nav/spl", "nav/success", "nav/exploration_ratio", "nav/frontier_steps",
                "nav/frontier_spl", "nav/steps_vs_frontier"):
        assert key in trainer.callback_metrics, key
        assert np.isfinite(float(trainer.callback_metrics[key]))
    assert cb._runs == 1  # the sanity check was skipped
    assert 0.0 <= float(trainer.callback_metrics["nav/success"]) <= 1.0
