"""The one resolver of predictor classes: a built-in by class name, anything else by dotted path.

``resolve_predictor_class("PSPNet")`` returns the built-in; ``resolve_predictor_class("mypkg.nets.MyNet")``
imports ``mypkg.nets`` and returns ``MyNet``. The benchmark YAML (``class:``), ``navigate``/``figures``
(``--model`` and a checkpoint's ``predictor_class``) and checkpoints written here all go through it.
``fit/validate/test/predict`` hand the same string to jsonargparse, whose subclass lookup follows the
same rule (a short name among the imported subclasses of ``ForesightPredictor``, or an import path);
``tests/test_registry.py`` checks that both give the same class.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from semsight_bench.errors import UserError

if TYPE_CHECKING:
    from predictors.base import ForesightPredictor


def class_path(cls: type) -> str:
    """The dotted import path of a class, as written into checkpoints (``predictors.pspnet.PSPNet``)."""
    return f"{cls.__module__}.{cls.__qualname__}"


def builtin_predictors() -> dict[str, type[ForesightPredictor]]:
    """Concrete predictor classes of the ``predictors`` package by class name."""
    import predictors

    return predictors.available()


def resolve_predictor_class(name: str, where: str = "--model") -> type[ForesightPredictor]:
    """The predictor class named ``name``; ``where`` names the option/field in the one-line error."""
    from predictors.base import ForesightPredictor

    if not isinstance(name, str) or not name.strip():
        raise UserError(f"{where}: expected a predictor class name or dotted path, got {name!r}")
    name = name.strip()
    builtins = builtin_predictors()
    if "." not in name:
        if name in builtins:
            return builtins[name]
        raise UserError(f"{where}: unknown predictor {name!r}; built-ins: {', '.join(sorted(builtins))} "
                        f"(or give a dotted path such as mypkg.nets.MyNet)")
    module_name, _, cls_name = name.rpartition(".")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise UserError(f"{where}: cannot import module {module_name!r} of predictor {name!r} "
                        f"({type(exc).__name__}: {exc})") from exc
    cls = getattr(module, cls_name, None)
    if not isinstance(cls, type):
        raise UserError(f"{where}: module {module_name!r} has no class {cls_name!r}")
    if not issubclass(cls, ForesightPredictor):
        raise UserError(f"{where}: {name} is not a ForesightPredictor subclass (see docs/predictors.md)")
    return cls
