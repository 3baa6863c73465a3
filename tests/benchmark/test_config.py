"""Benchmark YAML validation, run expansion and result tables."""

from __future__ import annotations

import csv

import pytest

from semsight_bench.benchmark.config import load_config, parse_config
from semsight_bench.benchmark.results import (
    aggregate,
    flat_val_metrics,
    navigation_table,
    prediction_tables,
    write_csv,
)
from semsight_bench.errors import UserError
from tests.helpers import ROOT

CONFIGS = ROOT / "configs" / "benchmark"  # the shipped benchmark configs
BASE = {"models": [{"class_path": "PSPNet", "supervision": ["unexplored", "observed"],
                    "init_args": {"encoder_depth": 3}},
                   {"class_path": "CopyObserved", "train": False}],
        "seeds": [0, 1]}


def test_runs_expand_supervision_and_seeds():
    cfg = parse_config(BASE)
    runs = cfg.runs()
    assert [(r.name, r.seed) for r in runs] == [
        ("PSPNet[unexplored]", 0), ("PSPNet[unexplored]", 1), ("PSPNet[observed]", 0),
        ("PSPNet[observed]", 1), ("CopyObserved", 0)]
    assert runs[2].init_args == {"encoder_depth": 3, "supervision": "observed"}
    assert runs[0].run_id == "PSPNet-unexplored-seed0"
    assert runs[0].fingerprint({}, {}, "d") != runs[1].fingerprint({}, {}, "d")


@pytest.mark.parametrize("patch,match", [
    ({"bogus": 1}, "unknown key"),
    ({"models": []}, "models must be a non-empty list"),
    ({"models": [{"class_path": "PSPNet", "supervision": "sideways"}]}, "supervision 'sideways'"),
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
    for name in ("quick", "paper", "real", "ablation", "curve", "centred"):
        cfg = load_config(CONFIGS / f"{name}.yaml")
        assert cfg.runs()
    ablation = load_config(CONFIGS / "ablation.yaml")
    assert [r.name for r in ablation.runs() if r.train] == ["PSPNet[unexplored]", "PSPNet[observed]",
                                                          "PSPNet[all]", "PSPNet-sensor64"]
    assert ablation.all_data()["sensor64"]["sim"] == {"range_px": 64}
    # quick.yaml's data and recipe
    assert all(d["procedural"].get("preset", "lifull") == "lifull" for d in ablation.all_data().values())
    quick_psp = next(m for m in load_config(CONFIGS / "quick.yaml").models if m["name"] == "PSPNet")
    assert {r.name: r.init_args for r in ablation.runs()}["PSPNet-sensor64"] == quick_psp["init_args"]
    real = load_config(CONFIGS / "real.yaml")
    presets = {name: d["procedural"].get("preset", "lifull")
               for name, d in real.all_data().items() if name != "main"}
    assert presets == {"procedural": "lifull", "procedural_corridor": "corridor"}  # the two presets compared
    quick = load_config(CONFIGS / "quick.yaml")
    main_data = quick.all_data()["main"]
    assert (main_data["procedural"] == {"preset": "lifull"}
            and main_data["frame"] == {"kind": "robot", "canvas": 512})
    counts = main_data["splits"]
    assert counts[1] >= 100 and counts[2] >= 200 and sum(counts) == main_data["layouts"]
    centred = load_config(CONFIGS / "centred.yaml").all_data()["main"]
    assert centred["frame"] == {"kind": "centred", "canvas": 256}


def _flat(node, prefix=""):
    """{dotted path: leaf value} of a resolved config (a list of model entries keyed by name)."""
    if isinstance(node, dict):
        return {k: v for key, sub in node.items() for k, v in _flat(sub, f"{prefix}{key}.").items()}
    if isinstance(node, list) and node and all(isinstance(m, dict) and "name" in m for m in node):
        return {k: v for m in node for k, v in _flat(m, f"{prefix}{m['name']}.").items()}
    return {prefix.rstrip("."): node}


def test_curve_config_resolves_to_quick_with_only_the_schedule_changed():
    """The documented learning curve trains quick.yaml's PSPNet on quick.yaml's data: curve.yaml extends it,
    and its resolved config differs from quick.yaml's only in the schedule (and what it leaves out)."""
    quick, curve = load_config(CONFIGS / "quick.yaml"), load_config(CONFIGS / "curve.yaml")
    q, c = _flat(quick.resolved()), _flat(curve.resolved())
    changed = {k for k in q.keys() & c.keys() if q[k] != c[k]}
    assert changed == {"name", "trainer.max_steps", "trainer.val_check_interval", "trainer.limit_val_batches",
                       "figures.enabled"}
    assert not c.keys() - q.keys()  # nothing of its own beyond the schedule
    kept = {k.split(".")[1] for k in q.keys() & c.keys() if k.startswith("models.")}
    assert kept == {"PSPNet"} and not curve.navigation  # one run, no navigation, no figures
    assert curve.trainer["max_steps"] == 5 * quick.trainer["max_steps"]
    assert curve.trainer["max_steps"] % curve.trainer["val_check_interval"] == 0  # validated at the last step


def test_aggregate_and_tables(tmp_path):
    rows = [{"name": "A", "seed": 0, "inside_pa": 0.5, "inside_pa_relaxed": 0.6, "canvas_fwiou": 0.9,
             "canvas_miou": 0.30, "canvas_miou_ci_low": 0.20, "canvas_miou_ci_high": 0.40,
             "val_canvas_miou": 0.5,
             "inside_relaxed_dropped": 0.25, "train_seconds": 10},
            {"name": "A", "seed": 1, "inside_pa": 0.7, "inside_pa_relaxed": 0.8, "canvas_fwiou": 0.7,
             "canvas_miou": 0.40, "canvas_miou_ci_low": 0.30, "canvas_miou_ci_high": 0.50,
             "val_canvas_miou": 0.6,
             "inside_relaxed_dropped": 0.35, "train_seconds": 12},
            {"name": "B", "seed": 0, "inside_pa": 0.1, "inside_pa_relaxed": 0.2, "canvas_fwiou": 0.3,
             "canvas_miou": 0.1, "canvas_f1_bedroom": 0.2, "canvas_f1_bedroom_ci_low": 0.1,
             "canvas_f1_bedroom_ci_high": 0.3},
            {"name": "LayoutPrior", "seed": 0, "canvas_miou": 0.05}]
    agg = aggregate(rows, ["inside_pa", "inside_pa_relaxed"])
    assert agg["A"]["inside_pa"][0] == pytest.approx(0.6)
    assert agg["A"]["inside_pa"][1] == pytest.approx(0.1414, abs=1e-3)
    assert agg["B"]["inside_pa_relaxed"] == (0.2, 0.0, 1)
    md = prediction_tables(rows)
    head, inside, inside_f1, canvas = md.split("\n### ")
    assert head.startswith("### Headline: every unexplored pixel (canvas)")
    # canvas mIoU [mean CI bounds over seeds], the six F1 columns, val mIoU, train time
    assert "| A | 2 | 35.0 ± 7.1 [25.0, 45.0] | – | – | – | – | – | – | 55.0 ± 7.1 | 11 ± 1 |" in head
    assert "| B | 1 | 10.0 | 20.0 [10.0, 30.0] |" in head and "| LayoutPrior | 1 | 5.0 |" in head
    assert "The non-learned floors LayoutPrior are rows of every table." in head
    assert "Not in this config: CopyObserved, FrequencyPrior." in head
    assert "| A | 2 | 60.0 ± 14.1 | 70.0 ± 14.1 | 30.0 ± 7.1 |" in inside  # relaxed PA beside relaxed dropped
    assert "| B | 1 | 10.0 | 20.0 | – |" in inside and "relaxed dropped %" in inside
    assert all("| LayoutPrior |" in t for t in (head, inside, inside_f1, canvas))  # the floor: every table
    assert "| A | 2 | – | – | – | 80.0 ± 14.1 |" in canvas and "| B | 1 | – | – | – | 30.0 |" in canvas
    val_md = prediction_tables(rows, split="val")  # a selection run: the val_ scores are the tables
    assert "(validation split)" in val_md and "test split" not in val_md and "val mIoU" not in val_md
    assert "| A | 2 | 55.0 ± 7.1 | – | – | – | – | – | – | 11 ± 1 |" in val_md
    nav = navigation_table({"frontier": {"steps": {"mean": 50, "low": 40, "high": 60, "n": 3}}})
    assert "50.0 [40.0, 60.0]" in nav and "bootstrap over layouts" in nav
    p = write_csv(tmp_path / "r.csv", rows)
    assert list(csv.DictReader(open(p)))[2]["inside_pa"] == "0.1"
    val = flat_val_metrics({"val/canvas/miou": 0.5, "val/loss": 1.0})
    assert val == {"val_canvas_miou": 0.5, "val_loss": 1.0}


def test_extra_datasets_train_data_and_trainer_overrides():
    cfg = parse_config({"datasets": {"real": {"source": "r2v", "r2v_dir": "/x"}}, "cross_test": True,
                        "models": [{"class_path": "PSPNet", "train_data": "real",
                                    "trainer": {"max_steps": 5}},
                                   {"class_path": "UNet"}]})
    runs = cfg.runs()
    assert [r.train_data for r in runs] == ["real", "main"]
    assert runs[0].trainer_config({"max_steps": 100, "devices": 1}) == {"max_steps": 5, "devices": 1}
    assert (runs[0].fingerprint({"max_steps": 100}, {}, "d")
            != runs[1].fingerprint({"max_steps": 100}, {}, "d"))
    assert set(cfg.all_data()) == {"main", "real"} and cfg.datasets["real"]["layouts"] is None


@pytest.mark.parametrize("patch,match", [
    ({"datasets": {"main": {}}}, "not a usable name"),
    ({"datasets": {"x": {"source": "nope"}}}, "datasets.x.source must be one of"),
    ({"datasets": []}, "datasets must be a mapping"),
    ({"cross_test": "yes"}, "cross_test must be true or false"),
    ({"models": [{"class_path": "PSPNet", "train_data": "elsewhere"}]},
     "train_data 'elsewhere' is not a dataset"),
    ({"models": [{"class_path": "PSPNet", "trainer": {"max_steps": 0}}]}, r"models\[0\]: trainer.max_steps"),
    ({"data": {"procedural": "v1"}}, "data.procedural must be a mapping"),
    ({"datasets": {"real": {"source": "r2v", "r2v_dir": "/x", "splits": [240, 100, 200]}}},
     r"datasets.real.splits: layout counts \[240, 100, 200\] need a layouts count"),
])
def test_bad_dataset_sections(patch, match):
    with pytest.raises(UserError, match=match):
        parse_config({**BASE, **patch})


def test_a_baselines_fingerprint_ignores_the_schedule_but_not_its_scoring():
    """A run that is not trained keeps only the trainer keys its scoring reads: a changed schedule re-trains
    the learned models and reuses the baselines; a changed precision or test limit scores them again."""
    run = parse_config({"models": [{"class_path": "CopyObserved"}]}).runs()[0]
    base = {"max_steps": 100, "precision": "32-true", "limit_test_batches": 1.0}

    def print_of(learned: bool, **changed: object) -> str:
        return run.fingerprint({**base, **changed}, {}, "d", learned=learned)

    assert print_of(False, max_steps=200, val_check_interval=5) == print_of(False)
    assert print_of(False, precision="bf16-mixed") != print_of(False)
    assert print_of(False, limit_test_batches=3) != print_of(False)
    assert print_of(True, max_steps=200) != print_of(True)
