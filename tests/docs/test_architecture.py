"""The layers point one way and no two modules import each other: import-linter's contracts in
pyproject.toml (application -> Lightning layer -> engine; no Lightning or torchmetrics in the engine;
no cycle between sibling modules or packages)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.helpers import ROOT


def test_import_contracts_hold():
    exe = shutil.which("lint-imports", path=str(Path(sys.executable).parent)) or shutil.which("lint-imports")
    if exe is None:
        pytest.fail("lint-imports not found: install the dev extras (pip install -e '.[dev]')")
    proc = subprocess.run([exe, "--no-cache"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    assert "3 kept, 0 broken" in proc.stdout


def test_contract_names_the_three_layers():
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+

    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    layers = next(c for c in config["contracts"] if c["type"] == "layers")["layers"]
    assert "semsight_bench.cli" in layers[0] and "semsight_bench.benchmark" in layers[0]
    assert all(name in layers[1] for name in ("predictors", "datamodules", "semsight_bench.lightning"))
    assert "ignore_imports" not in str(config)


def test_ruff_and_the_line_limit_hold():
    """ruff's rules, the 110-column limit (E501) included, over the whole repository."""
    exe = shutil.which("ruff", path=str(Path(sys.executable).parent)) or shutil.which("ruff")
    if exe is None:
        pytest.fail("ruff not found: install the dev extras (pip install -e '.[dev]')")
    proc = subprocess.run([exe, "check", "--no-cache", "."], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stdout[-4000:]
