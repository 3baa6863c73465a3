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
import pkgutil
import sys
from pathlib import Path

from predictors.base import ForesightPredictor, NonLearnedPredictor, class_path
from predictors.copy_observed import CopyObserved
from predictors.frequency_prior import FrequencyPrior
from predictors.layout_prior import LayoutPrior
from predictors.observed_only import ObservedOnly
from predictors.pspnet import PSPNet
from predictors.unet import UNet
from semsight_bench.errors import UserError

BUILTIN_PREDICTORS: tuple[type[ForesightPredictor], ...] = (CopyObserved, FrequencyPrior, LayoutPrior,
                                                            ObservedOnly, PSPNet, UNet)
#: modules of the package that define no predictor of their own (not scanned for new ones)
_SUPPORT_MODULES = {"base", "copy_observed", "frequency_prior", "fused_loss", "kernels", "layout_prior",
                    "loss", "observed_only", "pspnet", "registry", "smp_net", "tta", "unet", "upsample",
                    "writer"}


def _discover() -> dict[str, type[ForesightPredictor]]:
    """Import the package's other modules (one file, one class: a user's predictor dropped into
    ``predictors/``) and collect the ForesightPredictor subclasses they define; ``_*`` modules are skipped."""
    found: dict[str, type[ForesightPredictor]] = {}
    package = __name__.rpartition(".")[0]
    # the package's own search path (set before its __init__ imports this module; a test may extend it)
    search = getattr(sys.modules.get(package), "__path__", None) or [str(Path(__file__).parent)]
    for info in pkgutil.iter_modules(search):
        if info.name.startswith("_") or info.name in _SUPPORT_MODULES:
            continue
        module = importlib.import_module(f"{package}.{info.name}")
        for obj in vars(module).values():
            if (isinstance(obj, type) and issubclass(obj, ForesightPredictor)
                    and obj.__module__ == module.__name__):
                found[obj.__name__] = obj
    return found


DISCOVERED_PREDICTORS = _discover()


def available() -> dict[str, type[ForesightPredictor]]:
    """Concrete predictor classes of the ``predictors`` package by class name (what ``--model`` accepts)."""
    out = {cls.__name__: cls for cls in BUILTIN_PREDICTORS}
    out.update({k: v for k, v in DISCOVERED_PREDICTORS.items() if v is not NonLearnedPredictor})
    return out


def resolve_predictor_class(name: str, where: str = "--model") -> type[ForesightPredictor]:
    """The predictor class named ``name``; ``where`` names the option/field in the one-line error."""
    if not isinstance(name, str) or not name.strip():
        raise UserError(f"{where}: expected a predictor class name or dotted path, got {name!r}")
    name = name.strip()
    builtins = available()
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

__all__ = ["BUILTIN_PREDICTORS", "DISCOVERED_PREDICTORS", "available", "class_path",
           "resolve_predictor_class"]
