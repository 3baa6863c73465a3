"""README.md is generated from docs/: it must be up to date, and its quick-start commands must exist."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_readme_is_built_from_docs():
    spec = importlib.util.spec_from_file_location("build_readme", ROOT / "docs" / "build_readme.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert (ROOT / "README.md").read_text() == mod.build(), "run: python docs/build_readme.py"


def test_ci_runs_the_readme_commands():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    assert 'pip install torch==2.14.1 torchvision==0.29.1 && pip install -e ".[dev]"' in readme
    assert "python -m pytest" in readme
    assert "pip install torch==2.14.1 torchvision==0.29.1" in ci and 'pip install -e ".[dev]"' in ci
    assert ci.strip().splitlines()[-1] == "python -m pytest"
    assert (ROOT / "configs" / "benchmark" / "quick.yaml").is_file()
