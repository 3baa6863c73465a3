"""`semsight-bench` command-line entry point.

Each subcommand lives in its own module under `semsight_bench.cli` and exposes
``register(subparsers)``, which adds its parser(s) with ``set_defaults(func=run)`` where
``run(args) -> int``. Command modules keep their top-level imports light (no torch or Lightning)
so that ``semsight-bench floorplan`` starts fast; heavy imports happen inside ``run``.
`fit`, `validate`, `test` and `predict` are handed to LightningCLI unchanged.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.metadata
import os
import re
import sys
from collections.abc import Sequence
from pathlib import Path

#: Modules that register subcommands, in the order `--help` lists them.
COMMAND_MODULES = (
    "semsight_bench.cli.floorplan_cmd",
    "semsight_bench.cli.explore_cmd",
    "semsight_bench.cli.generate_cmd",
    "semsight_bench.cli.navigate_cmd",
    "semsight_bench.cli.figures_cmd",
    "semsight_bench.cli.benchmark_cmd",
    "semsight_bench.cli.download_cmd",
)
LIGHTNING_SUBCOMMANDS = ("fit", "validate", "test", "predict")
DISTRIBUTION = "semsight-bench"


def package_version() -> str:
    """The installed distribution's version; from pyproject.toml beside the package when not installed."""
    try:
        return importlib.metadata.version(DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError:
        pass
    pyproject = Path(__file__).resolve().parents[2] / "pyproject.toml"
    try:
        text = pyproject.read_text()
    except OSError:
        return "unknown"
    project = re.search(r"^\[project\]\s*$(.*?)(?=^\[|\Z)", text, re.M | re.S)
    found = re.search(r'^version\s*=\s*"([^"]+)"', project.group(1), re.M) if project else None
    return found.group(1) if found else "unknown"


class _VersionAction(argparse.Action):
    """``--version``: print ``semsight-bench <version>`` and exit 0 (looked up only when asked for)."""

    def __init__(self, option_strings: list[str], dest: str = argparse.SUPPRESS, **kwargs: object) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS,
                         help="print the version and exit")

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: object,
                 option_string: str | None = None) -> None:
        print(f"{DISTRIBUTION} {package_version()}")
        parser.exit(0)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="semsight-bench",
        description="Semantic foresight benchmark: floorplans, exploration data, predictors, navigation.",
        epilog="Lightning subcommands: " + ", ".join(LIGHTNING_SUBCOMMANDS)
               + " (see `semsight-bench fit --help`).",
    )
    parser.add_argument("--version", action=_VersionAction)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def _report(exc: BaseException) -> int:
    if os.environ.get("SEMSIGHT_DEBUG"):
        raise exc
    msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    print(f"semsight-bench: error: {msg}", file=sys.stderr)
    return 2


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        if argv and argv[0] in LIGHTNING_SUBCOMMANDS:
            from semsight_bench.cli.lightning_cmd import run_lightning  # lazy: ~25 ms (its precision import)

            return run_lightning(argv)
        parser = build_parser()
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            parser.print_help()
            return 1
        return int(args.func(args) or 0)
    # ValueError includes UserError, DatasetFormatError and the validation errors of configs
    except (ValueError, FileNotFoundError, NotADirectoryError, PermissionError) as exc:
        return _report(exc)
    except KeyboardInterrupt:
        print("semsight-bench: interrupted", file=sys.stderr)
        return 130
