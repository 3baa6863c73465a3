"""`NavigationConfig` and the rule dataclasses: one declaration per parameter drives validation, YAML/dict
input (nested and the older flat form), ``to_dict`` and the generated ``navigate`` flags."""

from __future__ import annotations

import argparse
import dataclasses
import json
import re

import pytest

from semsight_bench import params
from semsight_bench.cli import main, navigate_cmd
from semsight_bench.errors import UserError
from semsight_bench.navigation import config as navconfig
from semsight_bench.navigation.config import (
    RULES,
    FrontierRankRule,
    MassPerCostRule,
    NavigationConfig,
)
from semsight_bench.navigation.policies import FrontierRankPolicy, MassPerCostPolicy, make_policy, rule_policy
from semsight_bench.params import param

#: The flags `semsight-bench navigate` had before its navigation flags were generated: each must still parse.
OLD_FLAGS = ("--data", "--split", "--episodes", "--episodes-file", "--policies", "--ckpt", "--model",
             "--out", "--max-steps", "--semsight-rule", "--pq-source", "--repredict-every",
             "--mass-window-px", "--cost-offset-px", "--unknown-cost", "--wall-cost", "--wall-px",
             "--room-cost", "--blocked-cost", "--blocked-threshold", "--decide-every", "--lambda-px",
             "--window-px", "--margin-px", "--seed", "--layouts", "--render", "--device", "--batch-size",
             "--precision", "--lockstep", "--no-per-class")


def _navigate_parser() -> argparse.ArgumentParser:
    root = argparse.ArgumentParser(prog="semsight-bench")
    sub = root.add_subparsers(dest="command")
    navigate_cmd.register(sub)
    return sub.choices["navigate"]


def _options() -> dict[str, argparse.Action]:
    return dict(_navigate_parser()._option_string_actions)


def _config(*flags: str) -> NavigationConfig:
    args = _navigate_parser().parse_args(["--data", "d", "--out", "o.json", *flags])
    return navigate_cmd.config_from_args(args)


def _all_fields() -> list[tuple[type, dataclasses.Field]]:
    classes = [NavigationConfig, *RULES.values()]
    return [(cls, f) for cls in classes for f in dataclasses.fields(cls)]


# ------------------------------------------------------------------------------------------- flags
def test_every_old_flag_still_exists():
    options = _options()
    assert [f for f in OLD_FLAGS if f not in options] == []


def test_every_field_has_its_flag_with_help_default_and_choices():
    options = _options()
    for cls, f in _all_fields():
        action = options[params.option(f)]
        default = params.default_text(params.default_of(f))
        assert f"(default {default}" in action.help, (cls, f.name)
        assert f.metadata["help"].replace("%", "%%") in action.help, (cls, f.name)
        base, _ = params.unwrap(params.field_types(cls)[f.name])
        if "choices" in f.metadata and base is not tuple:
            assert tuple(action.choices) == tuple(f.metadata["choices"])
        assert action.default is None  # the default stays the dataclass's: a flag left out sets nothing


def test_old_flags_parse_to_the_same_config_mass_per_cost():
    cfg = _config("--episodes", "7", "--max-steps", "50", "--seed", "3", "--policies", "frontier,oracle",
                  "--layouts", "4", "--pq-source", "truth", "--repredict-every", "5", "--batch-size", "8",
                  "--lockstep", "2", "--render", "1", "--precision", "32-true",
                  "--semsight-rule", "mass-per-cost", "--mass-window-px", "8", "--cost-offset-px", "4",
                  "--unknown-cost", "1.5", "--wall-cost", "0", "--wall-px", "3", "--room-cost", "1",
                  "--blocked-cost", "8", "--blocked-threshold", "0.8", "--decide-every", "2")
    rule = MassPerCostRule(mass_window_px=8, cost_offset_px=4.0, unknown_cost=1.5, wall_cost=0.0,
                           wall_px=3, room_cost=1.0, blocked_cost=8.0, blocked_threshold=0.8, decide_every=2)
    assert cfg == NavigationConfig(episodes=7, max_steps=50, seed=3, policies=("frontier", "oracle"),
                                   layouts=4, pq_source="truth", repredict_every=5, batch_size=8, lockstep=2,
                                   render=1, precision="32-true", rule=rule)


def test_old_flags_parse_to_the_same_config_frontier_rank():
    cfg = _config("--semsight-rule", "frontier-rank", "--lambda-px", "32", "--window-px", "16",
                  "--margin-px", "2")
    assert cfg == NavigationConfig(rule=FrontierRankRule(lambda_px=32.0, window_px=16, margin_px=2.0))
    assert _config() == NavigationConfig()  # no flag: the dataclass defaults


def test_non_config_flags_still_parse(tmp_path):
    args = _navigate_parser().parse_args(["--data", "d", "--out", "o.json", "--split", "val",
                                          "--episodes-file", "e.json", "--ckpt", "m.ckpt", "--model", "UNet",
                                          "--device", "cpu", "--no-per-class"])
    got = (str(args.data), str(args.out), args.split, str(args.episodes_file), str(args.ckpt), args.model,
           args.device, args.no_per_class)
    assert got == ("d", "o.json", "val", "e.json", "m.ckpt", "UNet", "cpu", True)


@pytest.mark.parametrize("flags, message", [
    (["--lambda-px", "32"],
     "--lambda-px: a parameter of --semsight-rule frontier-rank, not of the selected rule mass-per-cost"),
    (["--semsight-rule", "frontier-rank", "--blocked-cost", "1"],
     "--blocked-cost: a parameter of --semsight-rule mass-per-cost, not of the selected rule frontier-rank"),
])
def test_a_flag_of_the_rule_not_selected_is_a_one_line_error(tmp_path, capsys, flags, message):
    out = tmp_path / "x.json"
    assert main(["navigate", "--data", str(tmp_path), "--out", str(out), "--pq-source", "truth", *flags]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_bad_flag_values_name_the_flag():
    message = "--blocked-threshold: must be a number in [0, 1), got 1.0"
    with pytest.raises(UserError, match=re.escape(message)):
        _config("--blocked-threshold", "1")
    with pytest.raises(UserError, match="--max-steps: must be an integer in \\[1, 32767\\]"):
        _config("--max-steps", "40000")
    with pytest.raises(UserError, match="--policies: unknown policy 'wander'"):
        _config("--policies", "frontier,wander")


# ----------------------------------------------------------------------------- dict input / output
def test_flat_keys_map_onto_the_nested_rule():
    nested = NavigationConfig.from_dict({"rule": {"name": "frontier-rank", "lambda_px": 32}})
    flat = NavigationConfig.from_dict({"rule": "frontier-rank", "lambda_px": 32})
    assert nested == flat == NavigationConfig(rule=FrontierRankRule(lambda_px=32.0))
    assert isinstance(flat.rule.lambda_px, float)  # YAML's 32 is the float field's 32.0
    cfg = NavigationConfig.from_dict({"blocked_threshold": 0.25, "unknown_cost": 3, "policies": ["semsight"]})
    assert cfg.rule == MassPerCostRule(blocked_threshold=0.25, unknown_cost=3.0)  # no rule named: the default
    assert cfg.policies == ("semsight",)  # list -> tuple
    assert NavigationConfig.from_dict({"policies": "oracle, frontier"}).policies == ("oracle", "frontier")
    # flat keys on top of a nested rule of the same name
    both = NavigationConfig.from_dict({"rule": {"name": "mass-per-cost", "wall_px": 2}, "decide_every": 3})
    assert both.rule == MassPerCostRule(wall_px=2, decide_every=3)


def test_flat_key_of_the_other_rule_is_refused():
    with pytest.raises(UserError, match="navigation: blocked_threshold is a parameter of rule mass-per-cost, "
                                        "not of the selected rule frontier-rank"):
        NavigationConfig.from_dict({"rule": "frontier-rank", "blocked_threshold": 0.5})
    with pytest.raises(UserError, match="yaml: lambda_px is a parameter of rule frontier-rank"):
        NavigationConfig.from_dict({"lambda_px": 32}, "yaml")
    with pytest.raises(UserError, match="rule frontier-rank: unknown key"):
        NavigationConfig.from_dict({"rule": {"name": "frontier-rank", "wall_px": 3}})
    with pytest.raises(UserError, match="wall_px given twice"):
        NavigationConfig.from_dict({"rule": {"wall_px": 3}, "wall_px": 4})
    with pytest.raises(UserError, match="--semsight-rule: expected one of mass-per-cost, frontier-rank"):
        NavigationConfig.from_dict({"rule": {"name": "greedy"}})
    with pytest.raises(UserError, match="navigation: unknown key"):
        NavigationConfig.from_dict({"lamda_px": 3})


def test_to_dict_is_nested_and_round_trips():
    cfg = NavigationConfig(episodes=5, rule=FrontierRankRule(window_px=8), policies=("semsight",))
    d = cfg.to_dict()
    assert d["rule"] == {"name": "frontier-rank", "lambda_px": 64.0, "window_px": 8, "margin_px": 0.0} \
        == cfg.rule.to_dict()
    assert d["policies"] == ["semsight"]
    assert NavigationConfig.from_dict(json.loads(json.dumps(d))) == cfg
    assert NavigationConfig(rule=d["rule"]).rule == cfg.rule  # the constructor takes the nested mapping too


def test_flat_dict_is_the_pre_nesting_layout():
    cfg = NavigationConfig(rule=FrontierRankRule(lambda_px=8.0))
    flat = cfg.to_flat_dict()
    assert set(flat) == NavigationConfig.accepted_keys()
    assert flat["rule"] == "frontier-rank" and flat["lambda_px"] == 8.0
    assert {k: flat[k] for k in params.field_names(MassPerCostRule)} == MassPerCostRule().params()
    assert all(not isinstance(v, (dict, tuple)) for v in flat.values())


def test_with_applies_rule_parameters_by_name():
    cfg = NavigationConfig()
    assert cfg.with_(blocked_cost=0.0).rule == MassPerCostRule(blocked_cost=0.0)
    assert cfg.with_(rule="frontier-rank").rule == FrontierRankRule()
    assert cfg.with_(rule="frontier-rank", lambda_px=8).rule == FrontierRankRule(lambda_px=8.0)
    with pytest.raises(UserError, match="lambda_px is a parameter of rule frontier-rank"):
        cfg.with_(lambda_px=8)
    assert NavigationConfig(rule="frontier-rank").rule == FrontierRankRule()  # a name: that rule's defaults


# ------------------------------------------------------------------------------- generic validation
def _violations(cls: type, f: dataclasses.Field) -> list[object]:
    """Values the field's metadata forbids (one per bound, a wrong type, a wrong choice)."""
    meta = f.metadata
    base, _ = params.unwrap(params.field_types(cls)[f.name])
    step = 1 if base is int else 0.5
    bad: list[object] = []
    if base in (int, float):
        bad += [meta["ge"] - step] if "ge" in meta else []
        bad += [meta["gt"]] if "gt" in meta else []
        bad += [meta["le"] + step] if "le" in meta else []
        bad += [meta["lt"]] if "lt" in meta else []
        bad += ["7", True] + ([1.5] if base is int else [float("nan")])
    elif base is str:
        bad += [3] + (["no-such-choice"] if "choices" in meta else [])
    return bad


@pytest.mark.parametrize("cls, f", _all_fields(), ids=lambda x: getattr(x, "name", str(x)))
def test_validation_reads_each_fields_metadata(cls, f):
    valid = NavigationConfig() if cls is NavigationConfig else cls()
    for value in _violations(cls, f):
        obj = dataclasses.replace(valid, **{f.name: value})
        with pytest.raises(UserError, match=re.escape(params.option(f) + ":")):
            obj.validate() if cls is NavigationConfig else NavigationConfig(rule=obj).validate()
    assert valid.validate() is valid


def test_a_new_rule_field_needs_nothing_else(monkeypatch):
    """A field added to a rule dataclass gets its flag, dict keys, validation, to_dict and policy entry."""
    extended = dataclasses.make_dataclass(
        "MassPerCostPlus", [("extra_px", int, param(3, "an extra window half-size", ge=1))],
        bases=(MassPerCostRule,), frozen=True)
    monkeypatch.setitem(navconfig.RULES, MassPerCostRule.name, extended)
    assert NavigationConfig().rule == extended()
    assert NavigationConfig().to_dict()["rule"]["extra_px"] == 3
    action = _options()["--extra-px"]
    assert "an extra window half-size" in action.help and "(default 3)" in action.help
    cfg = _config("--extra-px", "7", "--blocked-cost", "1")
    assert isinstance(cfg.rule, extended) and (cfg.rule.extra_px, cfg.rule.blocked_cost) == (7, 1.0)
    assert NavigationConfig.from_dict({"extra_px": 5}).rule.extra_px == 5
    assert NavigationConfig.from_dict({"rule": {"name": "mass-per-cost", "extra_px": 6}}).rule.extra_px == 6
    assert "extra_px" in NavigationConfig.accepted_keys()
    with pytest.raises(UserError, match=re.escape("--extra-px: must be an integer >= 1, got 0")):
        NavigationConfig.from_dict({"extra_px": 0})
    with pytest.raises(UserError, match="--extra-px: a parameter of --semsight-rule mass-per-cost"):
        _config("--semsight-rule", "frontier-rank", "--extra-px", "2")
    policy = make_policy("semsight", cfg)
    assert isinstance(policy, MassPerCostPolicy) and policy.config()["extra_px"] == 7


# ------------------------------------------------------------------------------- policies from it
#: The keys `Policy.config()` wrote into result JSONs before the rules were nested (still written).
OLD_POLICY_KEYS = {
    "mass-per-cost": {"name", "rule", "mass_window_px", "cost_offset_px", "unknown_cost", "wall_cost",
                      "wall_px", "room_cost", "blocked_cost", "blocked_threshold", "decide_every",
                      "repredict_every", "score"},
    "frontier-rank": {"name", "rule", "lambda_px", "repredict_every", "window_px", "margin_px", "score"},
}


def test_policies_are_built_from_the_nested_rule():
    mpc = MassPerCostRule(wall_px=2, decide_every=6)
    policy = make_policy("semsight", NavigationConfig(rule=mpc, repredict_every=7))
    assert policy == MassPerCostPolicy(mpc, 7) == rule_policy(mpc, 7)
    assert (policy.replan_every, policy.repredict_every, policy._wall_disk.shape) == (6, 7, (5, 5))
    assert policy.config().keys() >= OLD_POLICY_KEYS["mass-per-cost"]
    assert {k: policy.config()[k] for k in mpc.params()} == mpc.params()
    fr = FrontierRankRule(lambda_px=10.0)
    policy = make_policy("semsight", NavigationConfig.from_dict({"rule": "frontier-rank", "lambda_px": 10}))
    assert policy == FrontierRankPolicy(fr, NavigationConfig().repredict_every)
    assert policy.config().keys() >= OLD_POLICY_KEYS["frontier-rank"]
    assert policy.config()["rule"] == "frontier-rank"
    assert make_policy("semsight").rule == MassPerCostRule()


def test_callback_seed_defaults_to_the_navigation_config():
    from semsight_bench.lightning.navigation_callback import NavigationEvalCallback

    assert NavigationEvalCallback().seed == NavigationConfig().seed
    assert NavigationEvalCallback(navigation={"seed": 5}).config.seed == 5
    assert NavigationEvalCallback(seed=2, navigation={"seed": 5}).config.seed == 2
    cb = NavigationEvalCallback(navigation={"rule": "frontier-rank", "lambda_px": 16})
    assert cb.config.rule == FrontierRankRule(lambda_px=16.0)
