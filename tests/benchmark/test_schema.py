"""The benchmark YAML schema: LightningCLI model blocks, ``extends``/``drop_models``/``like``, every key
checked before any work (one line, exit 2, nothing written) and ``--dry-run``. No data is generated."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from semsight_bench.benchmark.config import init_parameters, load_config, load_raw, parse_config
from semsight_bench.cli import main
from semsight_bench.errors import UserError
from tests.helpers import ROOT

SHIPPED = sorted((ROOT / "configs" / "benchmark").glob("*.yaml"))
SMALL = {
    "name": "small",
    "data": {"layouts": 4, "layouts_per_shard": 2, "workers": 1},
    "datamodule": {"batch_size": 2, "num_workers": 0, "crop_size": 64},
    "trainer": {"max_steps": 2, "accelerator": "cpu"},
    "models": [{"name": "PSPNet", "class_path": "PSPNet",
                "init_args": {"encoder_name": "resnet18", "lr": 1.0e-3}},
               {"name": "ObservedOnly", "like": "PSPNet", "class_path": "ObservedOnly"},
               {"name": "CopyObserved", "class_path": "CopyObserved", "train": False}],
    "navigation": {"predictors": ["PSPNet"]},
}


def _write(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _with(**changes) -> dict:
    return {**SMALL, **changes}


def _refused(tmp_path: Path, capsys, config: Path, *extra: str) -> str:
    """Run the benchmark on ``config``: it must stop with one error line, exit 2, and write nothing."""
    out = tmp_path / "out"
    assert main(["benchmark", "--config", str(config), "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("semsight-bench: error: "), err
    assert not out.exists()  # no folder, no config.yaml, no data
    return err.removeprefix("semsight-bench: error: ").strip()


@pytest.mark.parametrize("patch,message", [
    ({"trainer": {"max_step": 10}}, "trainer: unknown key 'max_step'; did you mean 'max_steps'?"),
    ({"datamodule": {"batch_sise": 2}}, "datamodule: unknown key 'batch_sise'; did you mean 'batch_size'?"),
    ({"models": [{"class_path": "PSPNet", "init_args": {"lrr": 1e-3}}]},
     "models[0]: init_args: unknown key 'lrr'; did you mean 'lr'?"),
    ({"models": [{"class_path": "ObservedOnly", "init_args": {"encoder_nam": "resnet18"}}]},
     "models[0]: init_args: unknown key 'encoder_nam'; did you mean 'encoder_name'?"),
    ({"models": [{"class_path": "PSPNet", "trainer": {"max_epoch": 1}}]},
     "models[0]: trainer: unknown key 'max_epoch'; did you mean 'max_epochs'?"),
    ({"models": [{"class_path": "NoSuchNet"}]}, "models[0]: class_path: unknown predictor 'NoSuchNet'"),
    ({"models": [{"name": "PSPNet", "class": "PSPNet"}]}, "models[0]: 'class' is now 'class_path'"),
    ({"data": {"sim": {"rang_px": 64}}}, "data.sim: unknown key 'rang_px'; did you mean 'range_px'?"),
    ({"data": {"procedural": {"presett": "lifull"}}},
     "data.procedural: unknown key 'presett'; did you mean 'preset'?"),
    ({"data": {"frame": {"kind": "robot", "canvs": 512}}},
     "data.frame: unknown key 'canvs'; did you mean 'canvas'?"),
    ({"data": {"frame": {"kind": "robt"}}}, "data.frame.kind: must be one of robot, centred, got 'robt'"),
    ({"navigation": {"episods": 3}}, "navigation: unknown key 'episods'; did you mean 'episodes'?"),
    ({"figures": {"sample": 2}}, "figures: unknown key 'sample'; did you mean 'samples'?"),
    ({"trainer": {"precision": "32"}}, "trainer.precision: '32' is not a precision name any more"),
    ({"trainer": {"precision": "bf16"}}, "trainer.precision: 'bf16' is not a precision name any more"),
    ({"navigation": {"precision": "32"}}, "navigation.precision: '32' is not a precision name any more"),
    ({"trainer": {"logger": False}}, "trainer: logger is set by the benchmark"),
    ({"datamodule": {"seed": 3}}, "datamodule.seed is set by the benchmark"),
])
def test_bad_keys_stop_before_any_work(tmp_path, capsys, patch, message):
    config = _write(tmp_path / "config.yaml", _with(**patch))
    err = _refused(tmp_path, capsys, config)
    assert err.startswith(f"{config}: {message}"), err  # the file, the YAML path of the key, the problem


def test_a_misspelt_trainer_key_leaves_an_existing_out_untouched(tmp_path, capsys):
    config = _write(tmp_path / "config.yaml", _with(trainer={"max_step": 10}))
    out = tmp_path / "earlier"
    out.mkdir()
    (out / "config.yaml").write_text("an earlier run's\n")
    assert main(["benchmark", "--config", str(config), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    line = f"{config}: trainer: unknown key 'max_step'; did you mean 'max_steps'?"
    assert err == f"semsight-bench: error: {line}\n"
    assert [p.name for p in out.iterdir()] == ["config.yaml"]
    assert (out / "config.yaml").read_text() == "an earlier run's\n"  # not replaced by the new config


def test_init_args_follow_kwargs_up_the_mro():
    from predictors import ObservedOnly, PSPNet

    psp = init_parameters(PSPNet)
    assert {"encoder_name", "psp_out_channels", "lr", "supervision", "tta", "in_channels"} <= psp
    assert init_parameters(ObservedOnly) == psp  # its own **kwargs lead to PSPNet's, then the base's

    class Open:
        def __init__(self, **kwargs):
            pass

    assert init_parameters(Open) is None  # nothing closes the chain: not checked


def test_dry_run_prints_the_resolved_config_and_writes_nothing(tmp_path, capsys):
    base = _write(tmp_path / "base.yaml", SMALL)
    child = _write(tmp_path / "child.yaml",
                   {"extends": base.name, "name": "child", "trainer": {"max_steps": 5}})
    out = tmp_path / "out"
    assert main(["benchmark", "--config", str(child), "--out", str(out), "--dry-run",
                 "--set", "models.0.init_args.lr=2e-3"]) == 0
    resolved = yaml.safe_load(capsys.readouterr().out)
    assert not out.exists()
    assert [m["name"] for m in resolved["models"]] == ["PSPNet", "ObservedOnly", "CopyObserved"]  # inherited
    assert resolved["models"][1] == {"name": "ObservedOnly", "class_path": "ObservedOnly",
                                     "init_args": {"encoder_name": "resnet18", "lr": 1e-3}}  # like, resolved
    assert resolved["models"][0]["init_args"]["lr"] == 2e-3  # --set applies after extends
    assert resolved["trainer"] == {"max_steps": 5, "accelerator": "cpu"} and resolved["name"] == "child"
    assert "extends" not in resolved and resolved["overrides"] == ["models.0.init_args.lr=2e-3"]
    assert parse_config(resolved).runs()  # the printed config loads again as it is
    assert main(["benchmark", "--config", str(child), "--dry-run"]) == 0  # --out is not needed
    assert main(["benchmark", "--config", str(child)]) == 2
    assert "--out is required" in capsys.readouterr().err


@pytest.mark.parametrize("config", SHIPPED, ids=lambda p: p.name)
def test_every_shipped_config_passes_dry_run(config, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    raw = load_raw(config)
    sections = {"data": raw["data"], **{f"datasets.{k}": v for k, v in (raw.get("datasets") or {}).items()}}
    extra = [item for key, d in sections.items() if d.get("source") == "r2v"
             for item in ("--set", f"{key}.r2v_dir={tmp_path}")]  # the folder check
    assert main(["benchmark", "--config", str(config.relative_to(ROOT)), "--dry-run", *extra]) == 0
    resolved = yaml.safe_load(capsys.readouterr().out)
    assert resolved["models"] and all("class_path" in m and "like" not in m for m in resolved["models"])


@pytest.mark.parametrize("config", [p for p in SHIPPED if p.name != "quick.yaml"], ids=lambda p: p.name)
def test_derived_shipped_configs_extend_quick(config):
    raw, chain = yaml.safe_load(config.read_text()), []
    while raw.get("extends"):  # directly or through another shipped config
        chain.append(raw["extends"])
        raw = yaml.safe_load((config.parent / raw["extends"]).read_text())
    assert chain and chain[-1] == "quick.yaml"
    load_raw(config)  # no key equals what it inherits (refused otherwise)


def test_extends_merges_mappings_and_models_by_name(tmp_path):
    base = _write(tmp_path / "base.yaml", SMALL)
    _write(tmp_path / "child.yaml", {
        "extends": "base.yaml",
        "data": {"sim": {"range_px": 64}},
        "datamodule": {"crop_size": 128},
        "drop_models": ["CopyObserved"],
        "models": [{"name": "PSPNet", "init_args": {"lr": 2.0e-3}, "supervision": ["unexplored", "all"]},
                   {"name": "UNet", "class_path": "UNet"}],
        "navigation": {"predictors": ["PSPNet[unexplored]"]}})
    sub = tmp_path / "sub"
    sub.mkdir()
    _write(sub / "grandchild.yaml", {"extends": "../child.yaml", "navigation": None})  # a chain; null removes
    child = load_config(tmp_path / "child.yaml")
    assert child.data["layouts"] == 4 and child.data["sim"] == {"range_px": 64}  # merged key by key
    assert child.datamodule == {"batch_size": 2, "num_workers": 0, "crop_size": 128}
    assert [m["name"] for m in child.models] == ["PSPNet", "ObservedOnly", "UNet"]
    assert child.models[0]["init_args"] == {"encoder_name": "resnet18", "lr": 2.0e-3}
    assert child.models[1]["init_args"]["lr"] == 1.0e-3  # like is resolved in the file that writes it
    grandchild = load_config(sub / "grandchild.yaml")
    assert grandchild.navigation == {} and grandchild.models == child.models
    assert load_config(base).models[0]["init_args"]["lr"] == 1.0e-3  # the parent is not changed


@pytest.mark.parametrize("child,message", [
    ({"trainer": {"max_steps": 2}},
     r"child.yaml: trainer.max_steps: equals the value it inherits from .*base.yaml"),
    ({"models": [{"name": "PSPNet", "init_args": {"lr": 1.0e-3}}]}, r"models\[PSPNet\].init_args.lr: equals"),
    ({"models": [{"name": "CopyObserved"}]}, r"models\[CopyObserved\]: lists nothing that differs"),
    ({"datamodule": {}}, "datamodule: an empty mapping changes nothing"),
    ({"drop_models": ["Nope"]}, "drop_models: 'Nope' is not a model inherited"),
    ({"models": [{"name": "X", "like": "Nope"}]}, r"models\[X\]: like: 'Nope' names no model entry"),
    ({"models": [{"name": "X", "like": "PSPNet", "class_path": "PSPNet"}]},
     r"models\[X\].class_path: equals the value it inherits from like: PSPNet"),
])
def test_derived_config_errors(tmp_path, child, message):
    _write(tmp_path / "base.yaml", SMALL)
    path = _write(tmp_path / "child.yaml", {"extends": "base.yaml", **child})
    with pytest.raises(UserError, match=message) as info:
        load_config(path)
    assert "\n" not in str(info.value)


def test_extends_cycles_and_missing_parents_are_refused(tmp_path, capsys):
    _write(tmp_path / "a.yaml", {"extends": "b.yaml", "name": "a"})
    _write(tmp_path / "b.yaml", {"extends": "a.yaml", **SMALL})
    err = _refused(tmp_path, capsys, tmp_path / "a.yaml")
    assert "extends: cycle a.yaml -> b.yaml -> a.yaml" in err
    _write(tmp_path / "self.yaml", {"extends": "self.yaml", **SMALL})
    assert "extends: cycle" in _refused(tmp_path, capsys, tmp_path / "self.yaml")
    _write(tmp_path / "orphan.yaml", {"extends": "gone.yaml", **SMALL})
    assert "extends: gone.yaml not found" in _refused(tmp_path, capsys, tmp_path / "orphan.yaml")
    _write(tmp_path / "drop.yaml", {"drop_models": ["PSPNet"], **SMALL})
    assert "drop_models: only a config that extends" in _refused(tmp_path, capsys, tmp_path / "drop.yaml")


def test_like_cycles_and_unnamed_likes_are_refused():
    models = [{"name": "A", "like": "B"}, {"name": "B", "like": "A"}]
    with pytest.raises(UserError, match=r"like: cycle A -> B -> A"):
        parse_config({"models": models})
    with pytest.raises(UserError, match="needs its own name"):
        parse_config({"models": [{"class_path": "PSPNet"}, {"like": "PSPNet"}]})


def test_navigation_defaults_are_the_navigation_configs():
    from semsight_bench.navigation.config import NavigationConfig

    nav = parse_config(_with(navigation={"predictors": ["PSPNet"]})).navigation
    defaults = NavigationConfig()
    assert nav["episodes"] == defaults.episodes and nav["render"] == defaults.render
    assert nav["max_steps"] == defaults.max_steps and nav["policies"] == list(defaults.policies)
    quick = load_config(ROOT / "configs/benchmark/quick.yaml").navigation
    assert (quick["episodes"], quick["render"]) == (200, 2)  # the quick benchmark says so itself


def test_data_defaults_are_the_generate_configs():
    from semsight_bench.dataset.generate import GenerateConfig

    data = parse_config(_with(data={})).data
    g = GenerateConfig()
    assert (data["layouts"], data["seed"]) == (g.layouts, g.seed)
    assert data["layouts_per_shard"] == g.layouts_per_shard
    assert data["splits"] == list(g.splits)
