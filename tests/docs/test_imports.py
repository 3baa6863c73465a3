"""Every module of the three installed packages imports: an undeclared dependency fails here."""

import importlib
import pkgutil

import pytest

PACKAGES = ("semsight_bench", "predictors", "datamodules")


def _modules() -> list[str]:
    names = []
    for top in PACKAGES:
        pkg = importlib.import_module(top)
        names.append(top)
        names += [m.name for m in pkgutil.walk_packages(pkg.__path__, top + ".")
                  if not m.name.endswith("__main__")]
    return names


@pytest.mark.parametrize("name", _modules())
def test_module_imports(name):
    importlib.import_module(name)
