"""`benchmark --set KEY=VALUE`, the R2V folder check before any work, and no development paths shipped."""

from __future__ import annotations

import pytest

from semsight_bench.benchmark.config import apply_overrides, check_data_paths, load_config, parse_config
from semsight_bench.cli import main
from semsight_bench.errors import UserError
from tests.helpers import ROOT

RAW = {"data": {"source": "procedural", "layouts": 20}, "trainer": {"max_steps": 100}, "figures": None,
       "models": [{"class_path": "PSPNet", "init_args": {"lr": 2.0e-3}},
                  {"class_path": "CopyObserved", "train": False}]}


def test_overrides_parse_yaml_values_and_walk_dotted_paths():
    out = apply_overrides(RAW, ["trainer.max_steps=50", "data.r2v_dir=data/r2v", "navigation.episodes=10",
                                "models.0.init_args.lr=1e-3", "seeds=[0, 1]",
                                "trainer.check_val_every_n_epoch=null", "models.1.name=Copy",
                                "data.sim.range_px=64", "name='10'"])
    assert out["trainer"] == {"max_steps": 50, "check_val_every_n_epoch": None}
    assert out["data"]["r2v_dir"] == "data/r2v" and out["data"]["sim"] == {"range_px": 64}
    assert out["navigation"] == {"episodes": 10}  # a missing section is created
    lr = out["models"][0]["init_args"]["lr"]
    assert isinstance(lr, float) and lr == pytest.approx(1e-3)  # YAML 1.2 float, not PyYAML's string
    assert out["seeds"] == [0, 1] and out["models"][1]["name"] == "Copy" and out["name"] == "10"
    assert RAW["trainer"] == {"max_steps": 100}  # the loaded mapping itself is not changed


@pytest.mark.parametrize("item,match", [
    ("trainer.max_steps", r"--set 'trainer.max_steps': expected KEY=VALUE"),
    ("=5", "expected KEY=VALUE"),
    ("trainer..max_steps=5", "expected KEY=VALUE"),
    ("trainer.max_steps.x=5", r"trainer.max_steps is 100, not a mapping or list"),
    ("models.5.name=x", r"models is a list of 2; '5' is not an index 0..1"),
    ("models.first.name=x", r"'first' is not an index"),
    ("seeds=[0, 1", "value is not valid YAML"),
    ("figures.samples=2", r"figures is null in the config \(switched off\); set it whole .*figures=\{sam"),
])
def test_bad_overrides_are_one_line_errors_naming_them(item, match):
    with pytest.raises(UserError, match=match) as info:
        apply_overrides(RAW, [item])
    assert "\n" not in str(info.value)


def test_overrides_are_validated_like_the_file_and_recorded(tmp_path):
    path = tmp_path / "b.yaml"
    path.write_text("trainer: {max_steps: 100}\nmodels: [{class_path: CopyObserved, train: false}]\n")
    with pytest.raises(UserError, match=r"b.yaml: trainer.max_steps: must be an integer >= 1, got 0"):
        load_config(path, ["trainer.max_steps=0"])
    with pytest.raises(UserError, match=r"b.yaml: data: unknown key 'bogus'"):
        load_config(path, ["data.bogus=1"])
    cfg = load_config(path, ["trainer.max_steps=50", "navigation.episodes=10"])
    assert cfg.trainer["max_steps"] == 50 and cfg.navigation["episodes"] == 10
    resolved = cfg.resolved()
    assert resolved["overrides"] == ["trainer.max_steps=50", "navigation.episodes=10"]
    # OUT/config.yaml (the resolved config) loads again; a further --set is appended to the record
    again = parse_config(resolved)
    assert again.overrides == resolved["overrides"] and again.trainer == cfg.trainer
    assert "overrides" not in load_config(path).resolved()  # nothing to record, nothing written


def test_missing_r2v_folder_fails_before_any_work(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)  # the shipped config, as documented: run from the checkout
    missing = tmp_path / "no-such-r2v"
    out = tmp_path / "out"
    code = main(["benchmark", "--config", "configs/benchmark/real.yaml", "--out", str(out),
                 "--set", f"data.r2v_dir={missing}"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and err.startswith("semsight-bench: error: ")
    assert f"data.r2v_dir {missing}" in err and f"semsight-bench download r2v --out {missing}" in err
    assert not out.exists()


def test_missing_r2v_folder_of_an_extra_dataset_names_its_key(tmp_path):
    cfg = parse_config({"datasets": {"real": {"source": "r2v", "r2v_dir": str(tmp_path / "gone")}},
                        "models": [{"class_path": "CopyObserved", "train": False}]})
    with pytest.raises(UserError, match=r"datasets.real.r2v_dir .*gone.*download r2v --out .*gone"):
        check_data_paths(cfg)
    (tmp_path / "gone").mkdir()
    check_data_paths(cfg)  # present: accepted


def test_real_config_reads_the_download_folder():
    real = load_config(ROOT / "configs/benchmark/real.yaml")
    assert real.data["r2v_dir"] == "data/r2v"  # what `semsight-bench download r2v --out data/r2v` makes


def test_no_shipped_file_names_the_development_copy():
    dev = "shared"  # the development copy's folder, spelt so that this file does not name it
    needles = (f"../{dev}", f"/work/{dev}")
    folders = ("configs", "docs", "semsight_bench", "predictors", "datamodules", "benchmarks")
    shipped = [ROOT / "README.md"] + [p for d in folders for p in (ROOT / d).rglob("*") if p.is_file()]
    offenders = []
    for p in shipped:
        if p.suffix in (".png", ".jpg", ".pyc", ".nbi", ".nbc", ".ckpt", ".npz"):
            continue
        text = p.read_text(errors="replace")
        offenders += [f"{p.relative_to(ROOT)}: {n}" for n in needles if n in text]
    assert offenders == []
    assert not [p for p in (ROOT / "configs").rglob("*") if p.is_file() and needles[0] in p.read_text()]
