"""Predictors: LightningModules mapping (x, q) -> (global logits, target logits).

Every ``ForesightPredictor`` subclass defined in a module of this package is exported here by
class name, so ``semsight-bench fit --model <ClassName>`` finds it. Built-ins are imported
explicitly; any other module dropped into ``predictors/`` (one file, one class) is discovered
automatically (modules whose name starts with ``_`` are skipped).
"""

from __future__ import annotations

import importlib
import pkgutil

from predictors.base import ForesightPredictor, NonLearnedPredictor
from predictors.copy_observed import CopyObserved
from predictors.frequency_prior import FrequencyPrior
from predictors.layout_prior import LayoutPrior
from predictors.loss import MaskedLossMixin
from predictors.observed_only import ObservedOnly
from predictors.pspnet import PSPNet
from predictors.registry import resolve_predictor_class
from predictors.unet import UNet
from predictors.writer import PredictionWriter

_BUILTIN_MODULES = {"base", "copy_observed", "frequency_prior", "layout_prior", "loss", "observed_only", "pspnet", "registry", "smp_net",
                    "unet", "writer"}


def _discover() -> dict[str, type[ForesightPredictor]]:
    """Import the package's other modules and collect the ForesightPredictor subclasses they define."""
    found: dict[str, type[ForesightPredictor]] = {}
    for info in pkgutil.iter_modules(__path__):
        if info.name.startswith("_") or info.name in _BUILTIN_MODULES:
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        for obj in vars(module).values():
            if (isinstance(obj, type) and issubclass(obj, ForesightPredictor)
                    and obj.__module__ == module.__name__):
                found[obj.__name__] = obj
    return found


_DISCOVERED = _discover()
globals().update(_DISCOVERED)


def available() -> dict[str, type[ForesightPredictor]]:
    """Concrete predictor classes by name (what ``--model`` accepts)."""
    return {
        name: obj for name, obj in globals().items()
        if isinstance(obj, type) and issubclass(obj, ForesightPredictor)
        and obj not in (ForesightPredictor, NonLearnedPredictor)
    }


__all__ = ["ForesightPredictor", "NonLearnedPredictor", "MaskedLossMixin", "PredictionWriter", "available",
           "resolve_predictor_class",
           "CopyObserved", "FrequencyPrior", "LayoutPrior", "ObservedOnly", "PSPNet", "UNet", *sorted(_DISCOVERED)]
