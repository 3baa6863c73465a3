"""Closed-loop navigation to a target room class, protocol v2 (docs/navigation.md), as a library.

Entry point: ``run_navigation(data_dir, split, config, predictor=None, episodes_file=None, out=None)``
with a `NavigationConfig` (its ``rule``: a `MassPerCostRule` or `FrontierRankRule`). The names below are
loaded on first use (PEP 562), so importing a light submodule (``navigation.config`` for the flags of
`navigate --help`) does not load the world, the planners and SciPy.
"""

from __future__ import annotations

import importlib
from typing import Any

#: exported name -> the submodule that defines it (the rest is imported from the submodules)
_EXPORTS = {
    "run_navigation": "api",
    "FrontierRankRule": "config",
    "MassPerCostRule": "config",
    "NavigationConfig": "config",
    "format_table": "metrics",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    globals()[name] = value
    return value
