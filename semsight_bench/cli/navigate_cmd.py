"""`semsight-bench navigate`: closed-loop target-room navigation on a split (protocol v2, docs/navigation.md).

Draws a seeded episode list (or reads one with --episodes-file), runs the chosen policies on the
same episodes through `semsight_bench.navigation.run_navigation`, prints the table (mean [95% CI]
overall and per target class; paired differences vs frontier) and writes one JSON with the episode
list, per-episode records, summary and config; --render K writes trajectory PNGs next to it.
The navigation flags are generated from `NavigationConfig` and the rule dataclasses (one place for
each default, help text and constraint).
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from semsight_bench import params
from semsight_bench.errors import UserError
from semsight_bench.navigation.config import DEFAULT_RULE, RULES, NavigationConfig

#: Namespace prefix of the generated flags: ``cfg__<field>`` (protocol), ``rule__<parameter>`` (rules).
CONFIG_DEST, RULE_DEST = "cfg__", "rule__"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("navigate", description=__doc__,
                       help="closed-loop navigation to a target room: frontier vs semsight vs oracle")
    p.add_argument("--data", required=True, type=Path, help="a `semsight-bench generate` output directory")
    p.add_argument("--split", default="test", choices=("train", "val", "test"),
                   help="split whose layouts to use (default test)")
    p.add_argument("--episodes-file", type=Path, default=None,
                   help="reuse the episode list of an earlier result JSON or episode file instead of drawing "
                        "one")
    p.add_argument("--ckpt", type=Path, default=None, help="Lightning checkpoint of the predictor (semsight)")
    p.add_argument("--model", default=None,
                   help="predictor class name (when the checkpoint does not record it, or a non-learned "
                        "baseline such as CopyObserved / FrequencyPrior without a checkpoint)")
    p.add_argument("--out", required=True, type=Path, help="result JSON path")
    p.add_argument("--device", default="auto", choices=("auto", "cpu", "cuda"),
                   help="predictor device (default auto)")
    p.add_argument("--no-per-class", action="store_true", help="print only the overall rows")
    add_config_flags(p)
    p.set_defaults(func=run)


def add_config_flags(parser: argparse.ArgumentParser) -> None:
    """One flag per `NavigationConfig` field and per parameter of every rule (generated from the dataclasses:
    name, type, default, help and choices); a parameter several rules share gets one flag."""
    protocol = parser.add_argument_group("navigation protocol (NavigationConfig)")
    types_ = params.field_types(NavigationConfig)
    for f in dataclasses.fields(NavigationConfig):
        params.add_flag(protocol, f, types_[f.name], CONFIG_DEST + f.name)
    owners: dict[str, list[type]] = {}
    for cls in RULES.values():
        for name in params.field_names(cls):
            owners.setdefault(name, []).append(cls)
    groups = {cls: parser.add_argument_group(f"rule {cls.name} (--semsight-rule {cls.name})")
              for cls in RULES.values()}
    for name, classes in owners.items():
        f = next(x for x in dataclasses.fields(classes[0]) if x.name == name)
        shown = None if len(classes) == 1 else ", ".join(
            f"{params.default_text(getattr(c(), name))} for {c.name}" for c in classes)
        prefix = f"{' / '.join(c.name for c in classes)}: "
        tp = params.field_types(classes[0])[name]
        params.add_flag(groups[classes[0]], f, tp, RULE_DEST + name, prefix, shown)


def config_from_args(args: argparse.Namespace) -> NavigationConfig:
    """The `NavigationConfig` of the flags given (the rest keeps the dataclass defaults); validated, one-line
    `UserError` naming the option; a flag of a rule other than the selected one is refused."""
    values = {k: v for k, v in vars(args).items() if v is not None}
    given = {k[len(CONFIG_DEST):]: v for k, v in values.items() if k.startswith(CONFIG_DEST)}
    rule = {k[len(RULE_DEST):]: v for k, v in values.items() if k.startswith(RULE_DEST)}
    name = given.pop("rule", None) or DEFAULT_RULE
    for key in rule:
        if key not in params.field_names(RULES[name]):
            owners = [cls for cls in RULES.values() if key in params.field_names(cls)]
            flag = params.option(next(f for f in dataclasses.fields(owners[0]) if f.name == key))
            raise UserError(f"{flag}: a parameter of --semsight-rule {' / '.join(c.name for c in owners)}, "
                            f"not of the selected rule {name}")
    return NavigationConfig.from_dict({**given, "rule": {"name": name, **rule}}, "navigate")


def run(args: argparse.Namespace) -> int:
    config = config_from_args(args)
    needs_model = "semsight" in config.policies and config.pq_source != "truth"
    if needs_model and args.ckpt is None and args.model is None:
        raise UserError("--policies semsight: needs a predictor: pass --ckpt model.ckpt and/or --model NAME "
                        "(or --pq-source truth)")
    if not args.data.is_dir():
        raise UserError(f"--data {args.data}: directory not found")
    if args.out.exists() and args.out.is_dir():
        raise UserError(f"--out {args.out}: is a directory, expected a JSON file path")
    model = None
    if needs_model:
        from semsight_bench.lightning.checkpoint import load_predictor  # lazy: torch, Lightning (~14 s)

        model = load_predictor(args.ckpt, args.model, args.data, args.device)
    from semsight_bench.navigation.api import run_navigation  # lazy: NumPy, OpenCV, numba, SciPy (--help)
    from semsight_bench.navigation.metrics import format_table  # lazy: numba kernels (~1 s; --help)

    meta = {"ckpt": None if args.ckpt is None else str(args.ckpt)}
    if args.model:
        meta["model"] = args.model
    results = run_navigation(args.data, args.split, config, model, args.episodes_file, args.out, meta)
    print(format_table(results.summary, per_class=not args.no_per_class))
    total = results.config["timing"]["total_s"]
    print(f"{len(results.episodes)} episodes x {len(config.policies)} policies in {total:.1f} s; "
          f"results: {args.out}")
    if config.render:
        print(f"wrote trajectory figure(s) of the first {config.render} episode(s) to {args.out.parent}")
    return 0
