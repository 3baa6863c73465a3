"""`semsight-bench fit|validate|test|predict`: LightningCLI over ``predictors`` and ``datamodules``.

``--model <ClassName>`` picks any predictor exported by ``predictors`` and ``--data <ClassName>``
any LightningDataModule exported by ``datamodules`` (e.g. ``ExplorationDataModule``). The data's
``num_channels`` and ``class_weights`` are linked into the model's ``in_channels`` and
``class_weights`` when the classes are instantiated. ``predict`` writes .npz + .png per sample
through ``predictors.writer.PredictionWriter`` (``--prediction_writer.output_dir``).
Imported only when a Lightning subcommand runs (the dispatcher keeps other commands light).
"""

from __future__ import annotations

import re
import sys
import warnings
from pathlib import Path
from typing import Any

_EXIT_BAD_INPUT = 2


def _registry(package: str, base: type) -> dict[str, type]:
    module = __import__(package)
    return {name: obj for name, obj in vars(module).items()
            if isinstance(obj, type) and issubclass(obj, base) and obj is not base}


def _class_choice(argv: list[str], key: str) -> list[str]:
    """Class names given for ``--<key>`` on the command line or as ``<key>.class_path`` / ``<key>: Name`` in --config files."""
    names: list[str] = []
    for i, arg in enumerate(argv):
        if arg == f"--{key}" and i + 1 < len(argv):
            names.append(argv[i + 1])
        elif arg.startswith(f"--{key}="):
            names.append(arg.split("=", 1)[1])
        elif arg in (f"--{key}.class_path",) and i + 1 < len(argv):
            names.append(argv[i + 1])
        elif arg.startswith(f"--{key}.class_path="):
            names.append(arg.split("=", 1)[1])
    for i, arg in enumerate(argv):
        path = argv[i + 1] if arg in ("--config", "-c") and i + 1 < len(argv) else (
            arg.split("=", 1)[1] if arg.startswith("--config=") else None)
        if path is None or not Path(path).is_file():
            continue
        try:
            import yaml

            cfg = yaml.safe_load(Path(path).read_text()) or {}
        except Exception:  # jsonargparse reports unreadable configs itself
            continue
        value = cfg.get(key) if isinstance(cfg, dict) else None
        if isinstance(value, dict) and isinstance(value.get("class_path"), str):
            names.append(value["class_path"])
        elif isinstance(value, str):
            names.append(value)
    return names


def _check_names(argv: list[str], key: str, registry: dict[str, type], package: str) -> str | None:
    """A readable one-line error for a class name that is neither exported by ``package`` nor a dotted path."""
    for name in _class_choice(argv, key):
        if name.startswith(("{", "[")) or name.endswith((".yaml", ".yml", ".json")):
            continue  # inline JSON or a sub-config file: let jsonargparse handle it
        if "." in name:
            mod, _, cls = name.rpartition(".")
            try:
                module = __import__(mod, fromlist=[cls])
                if isinstance(getattr(module, cls, None), type):
                    continue
            except ImportError:
                pass
            return f"--{key}: cannot import {name!r}"
        if name not in registry:
            return (f"--{key}: unknown {key} {name!r}; available: {', '.join(sorted(registry)) or '(none)'} "
                    f"(or a dotted import path)")
    return None


_NOISE = ("Does not validate against any of the Union subtypes", "Subtypes:", "Errors:", "Given value",
          "- Problem with given class_path", "- Expected a <class 'NoneType'>")


def condense_error(message: str) -> str:
    """One readable line from jsonargparse's nested Union/subclass error text.

    E.g. ``model.supervision: Expected a typing.Literal['unexplored', 'observed', 'all']. Got value: foo``.
    """
    keys: list[str] = []
    for raw in message.splitlines():
        line = raw.strip()
        match = re.fullmatch(r'Parser key "(.+)":', line)
        if match:
            keys.append(match.group(1))
            continue
        if not line or line.startswith(_NOISE):
            continue
        detail = line[2:] if line.startswith("- ") else line
        return f"{'.'.join(keys)}: {detail}" if keys else detail
    return message.strip().splitlines()[0] if message.strip() else "invalid arguments"


def _make_cli_class() -> type:
    from lightning.pytorch.cli import LightningArgumentParser, LightningCLI

    from predictors.writer import PredictionWriter

    class SemSightCLI(LightningCLI):
        """LightningCLI with the data -> model links and the prediction writer."""

        def add_arguments_to_parser(self, parser: LightningArgumentParser) -> None:
            parser.link_arguments("data.num_channels", "model.init_args.in_channels", apply_on="instantiate")
            parser.link_arguments("data.class_weights", "model.init_args.class_weights", apply_on="instantiate")
            parser.add_lightning_class_args(PredictionWriter, "prediction_writer")
            parser.set_defaults({"prediction_writer.output_dir": "predictions"})

        def _prepare_subcommand_parser(self, klass: type, subcommand: str, **kwargs: Any) -> LightningArgumentParser:
            parser = super()._prepare_subcommand_parser(klass, subcommand, **kwargs)
            if subcommand == "predict":  # the writer stores every sample; do not also keep them all in memory
                parser.set_defaults({"return_predictions": False})
            return parser

    return SemSightCLI


def run_lightning(argv: list[str]) -> int:
    """Run ``fit|validate|test|predict`` with LightningCLI; returns the exit status (0 ok, 2 bad input).

    A value that does not parse is printed here as one line (status 2); a value a class refuses
    (``UserError`` from an ``__init__``, or raised while running) propagates to the dispatcher,
    which prints it as one line and exits 2.
    """
    from lightning.pytorch import LightningDataModule

    import datamodules
    import predictors

    argv = list(argv)
    models = predictors.available()
    data = _registry("datamodules", LightningDataModule)
    for key, registry, package in (("model", models, "predictors"), ("data", data, "datamodules")):
        problem = _check_names(argv, key, registry, package)
        if problem:
            print(f"semsight-bench: error: {problem}", file=sys.stderr)
            return _EXIT_BAD_INPUT
    del datamodules
    cli_class = _make_cli_class()
    kwargs: dict[str, Any] = dict(
        model_class=predictors.ForesightPredictor,
        subclass_mode_model=True,
        datamodule_class=LightningDataModule,
        subclass_mode_data=True,
        save_config_kwargs={"overwrite": True},
        seed_everything_default=0,
        parser_kwargs={"prog": "semsight-bench", "exit_on_error": False},
        # the console script passes sys.argv[1:] itself: let LightningCLI read it (avoids its args+argv warning)
        args=None if argv == sys.argv[1:] else argv,
    )
    from jsonargparse import ArgumentError

    from semsight_bench.errors import UserError

    try:
        with warnings.catch_warnings():
            # called from Python (tests, the benchmark command) with argv != sys.argv: intended here
            warnings.filterwarnings("ignore", message="LightningCLI's args parameter")
            cli_class(**kwargs)
    except SystemExit as exc:  # --help, --print_config (0)
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else _EXIT_BAD_INPUT)
    except ArgumentError as exc:  # a value that does not parse: one line, not the whole usage text
        print(f"semsight-bench: error: {condense_error(str(exc))}", file=sys.stderr)
        return _EXIT_BAD_INPUT
    except ValueError as exc:
        # a class' __init__ refused a value; jsonargparse wraps it into a long Union message
        if "Does not validate against any of the Union subtypes" in str(exc):
            raise UserError(condense_error(str(exc))) from None
        raise
    return 0
