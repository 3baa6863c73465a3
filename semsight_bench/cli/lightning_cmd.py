"""`semsight-bench fit|validate|test|predict`: LightningCLI over ``predictors`` and ``datamodules``.

``--model`` takes a built-in predictor by class name (``PSPNet``) or any ``ForesightPredictor``
subclass by dotted path (``mypkg.nets.MyNet``), ``--data`` a LightningDataModule the same way
(``ExplorationDataModule``): jsonargparse resolves both, by the rule of ``predictors.registry``. The data's
``num_channels`` and ``class_weights`` are linked into the model's ``in_channels`` and
``class_weights`` when the classes are instantiated. ``predict`` writes .npz + .png per sample
through ``predictors.writer.PredictionWriter`` (``--prediction_writer.output_dir``).
Imported only when a Lightning subcommand runs (the dispatcher keeps other commands light).
"""

from __future__ import annotations

import copy
import re
import sys
import warnings
from typing import Any

from semsight_bench import precision as machine_precision
from semsight_bench.errors import UserError
from semsight_bench.precision import AUTO, resolve_precision

_EXIT_BAD_INPUT = 2


_NOISE = ("Does not validate against any of the Union subtypes", "Subtypes:", "Errors:", "Given value",
          "- Problem with given class_path", "- Expected a <class 'NoneType'>")
#: jsonargparse's guess that a string was meant as a config file: true of every class name it cannot import.
_PATH_GUESS = "Expected a path but"


def condense_error(message: str) -> str:
    """One line from jsonargparse's nested Union/subclass error text, keeping jsonargparse's own words.

    E.g. ``model.supervision: Expected a typing.Literal['unexplored', 'observed', 'all']. Got value: foo``;
    for a class that cannot be resolved, ``model: Expected a dot import path string: NoSuch`` plus a hint
    naming the built-in predictors.
    """
    keys: list[str] = []
    details: list[str] = []
    for raw in message.splitlines():
        line = raw.strip()
        match = re.fullmatch(r'Parser key "(.+)":', line)
        if match:
            if not details:
                keys.append(match.group(1))
            continue
        detail = line[2:] if line.startswith("- ") else line
        if not line or line.startswith(_NOISE) or detail.startswith(_NOISE):
            continue
        if detail not in details:
            details.append(detail)
    if not details:
        return message.strip().splitlines()[0] if message.strip() else "invalid arguments"
    specific = [d for d in details if not d.startswith(_PATH_GUESS)] or details
    text = specific[0]
    key = ".".join(keys)
    if key == "model" and "import path" in text:
        import predictors  # lazy: torch and Lightning (~14 s)

        text += (f" (built-in predictors: {', '.join(sorted(predictors.available()))}; "
                 "or a dotted path mypkg.MyNet)")
    return f"{key}: {text}" if key else text


def _make_trainer_class() -> type:
    """``lightning.Trainer`` whose ``precision`` also takes ``auto`` (the default), resolved for the machine
    by `semsight_bench.precision` before Lightning sees it; printed once with its reason."""
    import lightning as L  # lazy: importing lightning costs ~12 s

    class Trainer(L.Trainer):
        def __init__(self, *args: Any, precision: str | int | None = AUTO, **kwargs: Any) -> None:
            choice = resolve_precision(precision, kwargs.get("accelerator", AUTO), where="trainer.precision")
            if choice.requested == AUTO:
                print(f"semsight-bench: precision auto -> {choice.value} ({choice.reason}; "
                      f"{machine_precision.detect_machine().describe()})", file=sys.stderr)
            super().__init__(*args, precision=choice.value, **kwargs)  # type: ignore[arg-type]

    return Trainer


def explicit_model_keys(argv: list[str]) -> set[str]:
    """The model arguments given as flags on the command line: ``--model.tta true``,
    ``--model.init_args.lr=1e-3`` -> {"tta", "lr"} (not ``--model`` itself, nor ``--model.help``)."""
    keys = {token.removeprefix("--model.").partition("=")[0].removeprefix("init_args.").split(".")[0]
            for token in argv if token.startswith("--model.")}
    return keys - {"", "help"}


def _make_cli_class(argv: list[str]) -> type:
    from lightning.pytorch.cli import LightningArgumentParser, LightningCLI  # lazy: Lightning (~12 s)

    from predictors.writer import PredictionWriter  # lazy: torch and Lightning (~14 s)

    class SemSightCLI(LightningCLI):
        """LightningCLI with the data -> model links and the prediction writer."""

        def add_arguments_to_parser(self, parser: LightningArgumentParser) -> None:
            parser.link_arguments("data.num_channels", "model.init_args.in_channels", apply_on="instantiate")
            parser.link_arguments("data.class_weights", "model.init_args.class_weights",
                                  apply_on="instantiate")
            parser.add_lightning_class_args(PredictionWriter, "prediction_writer")
            parser.set_defaults({"prediction_writer.output_dir": "predictions"})

        def _prepare_subcommand_parser(self, klass: type, subcommand: str,
                                       **kwargs: Any) -> LightningArgumentParser:
            parser = super()._prepare_subcommand_parser(klass, subcommand, **kwargs)
            if subcommand == "predict":  # the writer stores every sample; do not also keep them all in memory
                parser.set_defaults({"return_predictions": False})
            return parser

        def _parse_ckpt_path(self) -> None:
            """Lightning applies a ``--ckpt_path`` checkpoint's hyperparameters over the config and every
            flag; an explicit ``--model.<arg>`` flag on the command line is put back over them
            (``--model.tta true`` then means what it says). A config file's values stay overridden."""
            subcommand = self.config.get("subcommand")
            before = copy.deepcopy(self.config[subcommand].get("model")) if subcommand else None
            super()._parse_ckpt_path()
            after = self.config[subcommand].get("model") if subcommand else None
            if before is None or after is None or before.get("class_path") != after.get("class_path"):
                return
            for key in explicit_model_keys(argv) & set(vars(before.init_args)):
                after.init_args[key] = before.init_args[key]

    return SemSightCLI


def run_lightning(argv: list[str]) -> int:
    """Run ``fit|validate|test|predict`` with LightningCLI; returns the exit status (0 ok, 2 bad input).

    A value that does not parse is printed here as one line (status 2); a value a class refuses
    (``UserError`` from an ``__init__``, or raised while running) propagates to the dispatcher,
    which prints it as one line and exits 2.
    """
    from jsonargparse import ArgumentError  # lazy: jsonargparse (~0.15 s)
    from lightning.pytorch import LightningDataModule  # lazy: Lightning (~12 s)

    import datamodules  # noqa: F401  (lazy, ~14 s: so jsonargparse finds the built-in datamodules by name)
    import predictors  # lazy: torch and Lightning (~14 s)

    argv = list(argv)
    kwargs: dict[str, Any] = dict(
        model_class=predictors.ForesightPredictor, trainer_class=_make_trainer_class(),
        subclass_mode_model=True, datamodule_class=LightningDataModule, subclass_mode_data=True,
        save_config_kwargs={"overwrite": True}, seed_everything_default=0,
        parser_kwargs={"prog": "semsight-bench", "exit_on_error": False},
        # the console script passes sys.argv[1:] itself: let LightningCLI read it (no args+argv warning)
        args=None if argv == sys.argv[1:] else argv,
    )
    try:
        with warnings.catch_warnings():
            # called from Python (the tests) with argv != sys.argv: intended here
            warnings.filterwarnings("ignore", message="LightningCLI's args parameter")
            _make_cli_class(argv)(**kwargs)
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
