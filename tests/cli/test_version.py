"""`semsight-bench --version`."""

from __future__ import annotations

import importlib.metadata

import pytest

from semsight_bench import cli
from semsight_bench.cli import main
from tests.helpers import ROOT


def test_version_prints_the_installed_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out == f"semsight-bench {importlib.metadata.version('semsight-bench')}\n"


def test_version_falls_back_to_pyproject(monkeypatch):
    def not_installed(name: str) -> str:
        raise importlib.metadata.PackageNotFoundError(name)

    tomllib = pytest.importorskip("tomllib")  # Python 3.11+
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    monkeypatch.setattr(cli.importlib.metadata, "version", not_installed)
    assert cli.package_version() == pyproject["project"]["version"]
