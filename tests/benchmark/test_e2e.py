"""`semsight-bench benchmark` end to end on a tiny config, including resume after a crash mid-run."""

from __future__ import annotations

import json

import pytest
import yaml

from semsight_bench.benchmark import runner
from semsight_bench.benchmark.config import parse_config
from semsight_bench.cli import main

TINY = {
    "name": "tiny",
    "data": {"layouts": 8, "layouts_per_shard": 4, "workers": 1, "seed": 3,
             "sim": {"max_steps": 30, "frame_every": 10, "num_frames": 3},
             "frame": {"kind": "centred", "canvas": 256}},  # 256 px: a quarter of the robot frame's pixels
    "datamodule": {"train_frames": [0, 1], "batch_size": 2, "num_workers": 0, "crop_size": 64,
                   "persistent_workers": False},
    "trainer": {"max_steps": 2, "val_check_interval": 2, "check_val_every_n_epoch": None,
                "limit_val_batches": 1, "limit_test_batches": 2, "accelerator": "cpu",
                "enable_progress_bar": False, "log_every_n_steps": 1},
    "models": [
        {"name": "PSPNet", "class_path": "PSPNet",
         "init_args": {"encoder_name": "resnet18", "encoder_depth": 3, "psp_out_channels": 16}},
        {"name": "ObservedOnly", "class_path": "ObservedOnly",
         "init_args": {"encoder_name": "resnet18", "encoder_depth": 3, "psp_out_channels": 16}},
        {"name": "CopyObserved", "class_path": "CopyObserved", "train": False},
    ],
    "navigation": {"episodes": 2, "max_steps": 20, "predictors": ["PSPNet"], "render": 1, "batch_size": 4},
    "figures": {"samples": 1},
}


def test_benchmark_end_to_end_and_resume(tmp_path, monkeypatch, capsys):
    cfg_path = tmp_path / "tiny.yaml"
    cfg_path.write_text(yaml.safe_dump(TINY))
    out = tmp_path / "out"
    real = runner.train_and_test
    calls = []

    def crash_in_second(run, *a, **k):
        calls.append(run.name)
        if run.name == "ObservedOnly":
            raise KeyboardInterrupt  # the user kills the benchmark during the second training
        return real(run, *a, **k)

    monkeypatch.setattr(runner, "train_and_test", crash_in_second)
    monkeypatch.chdir(tmp_path)  # an --out relative to the working directory
    assert main(["benchmark", "--config", str(cfg_path), "--out", "out"]) == 130
    first = json.loads((out / "runs/PSPNet-seed0/result.json").read_text())
    assert first["checkpoint"] == "runs/PSPNet-seed0/checkpoints/final.ckpt"  # relative to the folder
    monkeypatch.setattr(runner, "train_and_test", real)
    capsys.readouterr()
    assert main(["benchmark", "--config", str(cfg_path), "--out", "out"]) == 0
    log = capsys.readouterr().out
    assert "PSPNet-seed0: finished earlier" in log and "ObservedOnly-seed0: training" in log
    assert json.loads((out / "runs/PSPNet-seed0/result.json").read_text()) == first  # not retrained
    md = (out / "results.md").read_text()
    for name in ("PSPNet", "ObservedOnly", "CopyObserved", "semsight (PSPNet, P_q: target head)", "frontier",
                 "oracle"):
        assert f"| {name} |" in md
    rows = (out / "results.csv").read_text().splitlines()
    header = rows[0].split(",")
    assert (len(rows) == 4
            and {"inside_pa", "inside_miou", "inside_f1_bedroom", "canvas_fwiou", "canvas_sc"} <= set(header))
    assert {"canvas_miou", "canvas_miou_ci_low", "canvas_miou_ci_high", "canvas_f1_bedroom_ci_low",
            "inside_pa_relaxed_ci_high", "inside_relaxed_dropped", "canvas_relaxed_dropped",
            "val_canvas_miou", "val_inside_pa_relaxed", "val_inside_relaxed_dropped",
            "metrics_version"} <= set(header)
    assert first["metrics_version"] == 3 and 0.0 <= first["val_canvas_miou"] <= 1.0
    assert 0.0 < first["inside_relaxed_dropped"] < 1.0
    assert md.index("### Headline") < md.index("### Inside the building") and "relaxed dropped %" in md
    # a result scored before the val_ columns existed is scored again from its checkpoint (not reused,
    # not retrained)
    ckpt = (out / "runs/PSPNet-seed0/checkpoints/final.ckpt").read_bytes()
    stale = {k: v for k, v in first.items() if not k.startswith("val_")}
    (out / "runs/PSPNet-seed0/result.json").write_text(json.dumps(stale))
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")  # the stored paths resolve against the folder, not here
    capsys.readouterr()
    assert main(["benchmark", "--config", str(cfg_path), "--out", str(out)]) == 0
    log = capsys.readouterr().out
    assert "PSPNet-seed0: trained earlier, scoring it again" in log and "PSPNet-seed0: training" not in log
    again = json.loads((out / "runs/PSPNet-seed0/result.json").read_text())
    assert (out / "runs/PSPNet-seed0/checkpoints/final.ckpt").read_bytes() == ckpt
    for key in ("train_seconds", "checkpoint", "fingerprint", "val_canvas_miou", "canvas_miou", "inside_pa"):
        assert again[key] == pytest.approx(first[key], nan_ok=True), key
    figs = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert {"fig3_supervision_modes.png", "fig4_heatmap_over_time.png", "fig5_predictions.png",
            "training_curves.png"} <= set(figs) and any(f.startswith("fig6_") for f in figs)
    assert (out / "runs/PSPNet-seed0/logs/metrics.csv").is_file()
    assert any((out / "runs/PSPNet-seed0/tb").iterdir())


def test_benchmark_bad_config_is_one_line_error(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({**TINY, "models": [{"class_path": "PSPNet",
                                                       "supervision": "everything"}]}))
    assert main(["benchmark", "--config", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "supervision 'everything'" in capsys.readouterr().err
    unknown = tmp_path / "unknown.yaml"
    unknown.write_text(yaml.safe_dump({**TINY, "models": [{"class_path": "NoSuchNet"}]}))
    assert main(["benchmark", "--config", str(unknown), "--out", str(tmp_path / "o2")]) == 2
    assert "NoSuchNet" in capsys.readouterr().err
    # a config that passes validation but fails at the data stage (a folder without any R2V plan)
    (tmp_path / "empty").mkdir()
    no_plans = tmp_path / "no_plans.yaml"
    no_plans.write_text(yaml.safe_dump({**TINY, "data": {"source": "r2v", "r2v_dir": str(tmp_path / "empty"),
                                                         "splits": [0.8, 0.1, 0.1]}}))
    assert main(["benchmark", "--config", str(no_plans), "--out", str(tmp_path / "o3")]) == 2
    assert "no .txt plan files" in capsys.readouterr().err
    assert not (tmp_path / "o3" / "config.yaml").exists()  # the config of outputs that were not made


@pytest.mark.parametrize("kinds", ["fig3"])
def test_figures_command_without_model(tmp_path, kinds, capsys):
    from semsight_bench.dataset.generate import GenerateConfig, generate_dataset
    from semsight_bench.sim import SimConfig

    generate_dataset(GenerateConfig(layouts=10, layouts_per_shard=5,
                                    sim=SimConfig(max_steps=20, frame_every=10, num_frames=2).to_dict()),
                     tmp_path / "d", progress=False)
    assert main(["figures", "--data", str(tmp_path / "d"), "--out", str(tmp_path / "f"), "--kinds",
                 kinds]) == 0
    assert (tmp_path / "f/fig3_supervision_modes.png").is_file()
    assert main(["figures", "--data", str(tmp_path / "d"), "--out", str(tmp_path / "f"), "--kinds",
                 "fig5"]) == 2
    assert "need a predictor" in capsys.readouterr().err


def _no_test(*a, **k):
    raise AssertionError("a selection run read the test split")


def _no_validate(*a, **k):
    raise AssertionError("the validation split was scored again")


def test_benchmark_cross_source_rows(tmp_path, monkeypatch):
    """Two datasets, a model trained on each, every model tested on the other's validation and test splits;
    as a selection run (test: false), on the other's validation split only."""
    import lightning.pytorch as pl

    small = {"layouts": 6, "layouts_per_shard": 3, "workers": 1, "splits": [0.34, 0.33, 0.33],
             "sim": {"max_steps": 20, "frame_every": 2, "num_frames": 10},
             "frame": {"kind": "centred", "canvas": 256}}
    cfg = {**{k: TINY[k] for k in ("datamodule", "trainer")},
           "name": "cross", "data": {**small, "seed": 1},
           "datasets": {"old": {**small, "seed": 2, "procedural": {"preset": "corridor"}}},
           "cross_test": True,
           "models": [{"name": "PSP", "class_path": "PSPNet", "init_args": TINY["models"][0]["init_args"]},
                      {"name": "PSP-old", "class_path": "PSPNet", "init_args": TINY["models"][0]["init_args"],
                       "train_data": "old", "trainer": {"max_steps": 1}},
                      {"name": "LayoutPrior", "class_path": "LayoutPrior", "train": False}],
           "figures": {"enabled": False}}
    path = tmp_path / "cross.yaml"
    path.write_text(yaml.safe_dump(cfg))
    out = tmp_path / "out"
    assert main(["benchmark", "--config", str(path), "--out", str(out)]) == 0
    md = (out / "results.md").read_text()
    assert "(corridor) layouts" in md and "(lifull) layouts" in md
    src = "main (procedural)"  # the data section, named with its source
    for row in (f"PSP (trained on {src}, tested on old)", f"PSP-old (trained on old, tested on {src})",
                f"LayoutPrior (trained on {src}, tested on old)", "PSP-old (trained and tested on old)"):
        assert f"| {row} |" in md
    old = json.loads((out / "runs/PSP-old-seed0/result.json").read_text())
    assert old["train_data"] == "old" and "data-old" in yaml.safe_load(
        (out / "runs/PSP-old-seed0/run.yaml").read_text())["data"]["init_args"]["data_dir"]
    assert yaml.safe_load((out / "runs/PSP-old-seed0/run.yaml").read_text())["trainer"]["max_steps"] == 1
    rows = (out / "results.csv").read_text().splitlines()
    assert len(rows) == 1 + 3 + 3
    crossed = json.loads((out / "runs/PSP-old-seed0/cross-main.json").read_text())
    assert "val_canvas_miou" in crossed and "canvas_miou" in crossed  # validation beside test
    # the same config as a selection run: the cross rows are scored on validation only (no test read)
    path.write_text(yaml.safe_dump({**cfg, "test": False}))
    monkeypatch.setattr(pl.Trainer, "test", _no_test)
    assert main(["benchmark", "--config", str(path), "--out", str(out)]) == 0
    crossed = json.loads((out / "runs/PSP-old-seed0/cross-main.json").read_text())
    assert "val_canvas_miou" in crossed and "canvas_miou" not in crossed and crossed["key"]["test"] is False
    # back to the final config: the cross rows get their test split, their validation scores reused; the
    # model trained on the other dataset navigates the main dataset's episodes beside the main one
    nav = {"episodes": 2, "max_steps": 20, "predictors": ["PSP", "PSP-old"], "render": 0, "batch_size": 4}
    path.write_text(yaml.safe_dump({**cfg, "navigation": nav}))
    monkeypatch.undo()
    monkeypatch.setattr(pl.Trainer, "validate", _no_validate)
    assert main(["benchmark", "--config", str(path), "--out", str(out)]) == 0
    final = json.loads((out / "runs/PSP-old-seed0/cross-main.json").read_text())
    assert final["val_canvas_miou"] == crossed["val_canvas_miou"] and "canvas_miou" in final
    steered = json.loads((out / "navigation/PSP-old-target.json").read_text())
    assert steered["summary"]["policies"]["semsight"]["overall"]["steps"]["n"] == 2
    assert "| semsight (PSP-old, P_q: target head) |" in (out / "results.md").read_text()


def test_selection_run_scores_validation_only(tmp_path, monkeypatch):
    """`test: false`: every run is scored on the whole validation split and the test split is never read."""
    import lightning.pytorch as pl

    monkeypatch.setattr(pl.Trainer, "test", _no_test)
    cfg = {**TINY, "test": False, "navigation": None, "figures": {"enabled": False},
           "models": [TINY["models"][0], TINY["models"][2]]}
    path = tmp_path / "select.yaml"
    path.write_text(yaml.safe_dump(cfg))
    assert main(["benchmark", "--config", str(path), "--out", str(tmp_path / "out")]) == 0
    for run_dir in (tmp_path / "out" / "runs").iterdir():
        result = json.loads((run_dir / "result.json").read_text())
        assert "val_canvas_miou" in result and "canvas_miou" not in result
    md = (tmp_path / "out" / "results.md").read_text()  # its tables hold the validation scores
    assert "(validation split)" in md and "(test split)" not in md and "the test split is unread" in md
    assert not any(line.split(" | ")[2:3] == ["–"] for line in md.splitlines() if line.startswith("| PSP"))
    # the final run of the same config adds the test split and keeps the validation scores (not re-read)
    selected = {d.name: json.loads((d / "result.json").read_text())
                for d in (tmp_path / "out/runs").iterdir()}
    monkeypatch.undo()
    monkeypatch.setattr(pl.Trainer, "validate", _no_validate)
    path.write_text(yaml.safe_dump({**cfg, "test": True}))
    assert main(["benchmark", "--config", str(path), "--out", str(tmp_path / "out")]) == 0
    for name, before in selected.items():
        after = json.loads((tmp_path / "out/runs" / name / "result.json").read_text())
        assert after["val_canvas_miou"] == before["val_canvas_miou"] and "canvas_miou_ci_low" in after
    path.write_text(yaml.safe_dump(cfg))
    bad = {**cfg, "navigation": TINY["navigation"]}
    path.write_text(yaml.safe_dump(bad))
    assert main(["benchmark", "--config", str(path), "--out", str(tmp_path / "out2")]) == 2
    assert not (tmp_path / "out2").exists()
    on_val = parse_config({**cfg, "navigation": {**(TINY["navigation"] or {}), "split": "val"}})
    assert on_val.navigation["split"] == "val"  # navigation on validation episodes is a selection
