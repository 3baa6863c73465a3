"""Benchmark YAML validation, run expansion and result tables."""

from __future__ import annotations

import csv

import pytest

from semsight_bench.benchmark.config import load_config, parse_config
from semsight_bench.benchmark.results import aggregate, navigation_table, prediction_tables, write_csv
from semsight_bench.errors import UserError

BASE = {"models": [{"class": "PSPNet", "supervision": ["unexplored", "observed"], "init_args": {"encoder_depth": 3}},
                   {"class": "CopyObserved", "train": False}],
        "seeds": [0, 1]}


def test_runs_expand_supervision_and_seeds():
    cfg = parse_config(BASE)
    runs = cfg.runs()
    assert [(r.name, r.seed) for r in runs] == [
        ("PSPNet[unexplored]", 0), ("PSPNet[unexplored]", 1), ("PSPNet[observed]", 0), ("PSPNet[observed]", 1),
        ("CopyObserved", 0)]
    assert runs[2].init_args == {"encoder_depth": 3, "supervision": "observed"}
    assert runs[0].run_id == "PSPNet-unexplored-seed0"
    assert runs[0].fingerprint({}, {}, "d") != runs[1].fingerprint({}, {}, "d")


@pytest.mark.parametrize("patch,match", [
    ({"bogus": 1}, "unknown key"),
    ({"models": []}, "models must be a non-empty list"),
    ({"models": [{"class": "PSPNet", "supervision": "sideways"}]}, "supervision 'sideways'"),
    ({"data": {"layouts": 0}}, "data.layouts"),
    ({"seeds": "0"}, "seeds"),
    ({"navigation": {"predictors": ["Nope"]}}, "navigation.predictors names 'Nope'"),
    ({"datamodule": {"data_dir": "x"}}, "data_dir"),
])
def test_bad_configs_name_the_field(patch, match):
    with pytest.raises(UserError, match=match):
        parse_config({**BASE, **patch})


def test_load_config_errors(tmp_path):
    with pytest.raises(UserError, match="not found"):
        load_config(tmp_path / "missing.yaml")
    (tmp_path / "bad.yaml").write_text("models: [\n")
    with pytest.raises(UserError, match="not valid YAML"):
        load_config(tmp_path / "bad.yaml")


def test_navigation_keys_follow_the_navigation_config():
    from semsight_bench.benchmark.config import nav_keys

    keys = nav_keys()
    assert {"blocked_cost", "blocked_threshold", "decide_every", "split", "pq_sources"} <= keys
    assert not {"pq_source", "layouts"} & keys  # set per job by the benchmark / not offered


def test_shipped_configs_are_valid():
    for name in ("quick", "paper", "real", "ablation", "curve"):
        cfg = load_config(f"configs/benchmark/{name}.yaml")
        assert cfg.runs()
    ablation = load_config("configs/benchmark/ablation.yaml")
    assert [r.name for r in ablation.runs() if r.train] == ["PSPNet[unexplored]", "PSPNet[observed]", "PSPNet[all]",
                                                          "PSPNet-sensor64"]
    assert ablation.all_data()["sensor64"]["sim"] == {"range_px": 64}
    # its documented run was made on generator v2: pinned, so the shipped config reproduces it
    assert all(d["procedural"]["generator"] == "v2" for d in ablation.all_data().values())
    real = load_config("configs/benchmark/real.yaml")
    pinned = {name: d["procedural"] for name, d in real.all_data().items() if name != "main"}
    assert pinned == {"procedural": {"generator": "v5"}, "procedural_v4": {"generator": "v4"},
                      "procedural_v1": {"generator": "v1"}}  # pinned, as documented
    quick = load_config("configs/benchmark/quick.yaml")
    assert quick.all_data()["main"]["procedural"] == {"generator": "v5"}


def test_curve_config_is_the_quick_recipe_five_times_longer():
    """The documented learning curve trains quick.yaml's PSPNet on quick.yaml's data; only the schedule differs."""
    quick, curve = load_config("configs/benchmark/quick.yaml"), load_config("configs/benchmark/curve.yaml")
    assert curve.data == quick.data and curve.datamodule == quick.datamodule and curve.seeds == quick.seeds
    quick_psp = next(r for r in quick.runs() if r.name == "PSPNet")
    assert [(r.name, r.model_class, r.init_args) for r in curve.runs()] == [
        ("PSPNet", quick_psp.model_class, quick_psp.init_args)]
    assert curve.trainer["max_steps"] == 5 * quick.trainer["max_steps"]
    assert curve.trainer["max_steps"] % curve.trainer["val_check_interval"] == 0  # validated at the last step
    schedule = ("max_steps", "val_check_interval", "limit_val_batches")
    assert ({k: v for k, v in curve.trainer.items() if k not in schedule}
            == {k: v for k, v in quick.trainer.items() if k not in schedule})  # the rest of the trainer, both ways


def test_aggregate_and_tables(tmp_path):
    rows = [{"name": "A", "seed": 0, "inside_pa": 0.5, "inside_pa_relaxed": 0.6, "canvas_fwiou": 0.9,
             "train_seconds": 10},
            {"name": "A", "seed": 1, "inside_pa": 0.7, "inside_pa_relaxed": 0.8, "canvas_fwiou": 0.7,
             "train_seconds": 12},
            {"name": "B", "seed": 0, "inside_pa": 0.1, "inside_pa_relaxed": 0.2, "canvas_fwiou": 0.3}]
    agg = aggregate(rows, ["inside_pa", "inside_pa_relaxed"])
    assert agg["A"]["inside_pa"][0] == pytest.approx(0.6)
    assert agg["A"]["inside_pa"][1] == pytest.approx(0.1414, abs=1e-3)
    assert agg["B"]["inside_pa_relaxed"] == (0.2, 0.0, 1)
    md = prediction_tables(rows)
    inside, canvas = md.split("### Whole canvas")
    assert "| A | 2 | 60.0 ± 14.1 | 70.0 ± 14.1 |" in inside and "| B | 1 | 10.0 | 20.0 |" in inside
    assert "| A | 2 | 80.0 ± 14.1 |" in canvas and "| B | 1 | 30.0 |" in canvas
    nav = navigation_table({"frontier": {"steps": {"mean": 50, "low": 40, "high": 60, "n": 3}}})
    assert "50.0 [40.0, 60.0]" in nav
    p = write_csv(tmp_path / "r.csv", rows)
    assert list(csv.DictReader(open(p)))[2]["inside_pa"] == "0.1"


def test_extra_datasets_train_data_and_trainer_overrides():
    cfg = parse_config({"datasets": {"real": {"source": "r2v", "r2v_dir": "/x"}}, "cross_test": True,
                        "models": [{"class": "PSPNet", "train_data": "real", "trainer": {"max_steps": 5}},
                                   {"class": "UNet"}]})
    runs = cfg.runs()
    assert [r.train_data for r in runs] == ["real", "main"]
    assert runs[0].trainer_config({"max_steps": 100, "devices": 1}) == {"max_steps": 5, "devices": 1}
    assert runs[0].fingerprint({"max_steps": 100}, {}, "d") != runs[1].fingerprint({"max_steps": 100}, {}, "d")
    assert set(cfg.all_data()) == {"main", "real"} and cfg.datasets["real"]["layouts"] is None


@pytest.mark.parametrize("patch,match", [
    ({"datasets": {"main": {}}}, "not a usable name"),
    ({"datasets": {"x": {"source": "nope"}}}, "datasets.x.source must be one of"),
    ({"datasets": []}, "datasets must be a mapping"),
    ({"cross_test": "yes"}, "cross_test must be true or false"),
    ({"models": [{"class": "PSPNet", "train_data": "elsewhere"}]}, "train_data 'elsewhere' is not a dataset"),
    ({"models": [{"class": "PSPNet", "trainer": {"max_steps": 0}}]}, r"models\[0\]: trainer.max_steps"),
    ({"data": {"procedural": "v1"}}, "data.procedural must be a mapping"),
])
def test_bad_dataset_sections(patch, match):
    with pytest.raises(UserError, match=match):
        parse_config({**BASE, **patch})
