"""Load the predictor that steers the `semsight` policy: from a Lightning checkpoint or by class name.

Class resolution (``predictors.registry.resolve_predictor_class``): a checkpoint's top-level
``predictor_class`` entry ("module.ClassName") wins; otherwise ``model`` (a built-in class name or a
dotted path). Non-learned baselines (``learned = False``) need no checkpoint; one that declares
``needs_fitting`` (e.g. FrequencyPrior) is fitted with ``fit_baseline`` on the train split of ``data``.
Every problem is a one-line `UserError` naming the file or option.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

import torch

from datamodules import ExplorationDataModule
from predictors.registry import resolve_predictor_class
from semsight_bench.errors import UserError

EXPECTED_CHANNELS = 14


def _read_checkpoint(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise UserError(f"{path}: checkpoint not found")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=False)
    except (RuntimeError, EOFError, OSError, ValueError, zipfile.BadZipFile, ModuleNotFoundError,
            AttributeError) as exc:
        raise UserError(f"{path}: unreadable checkpoint ({type(exc).__name__}: "
                        f"{str(exc).splitlines()[0] if str(exc) else ''})") from exc
    except Exception as exc:  # pickle errors of a corrupt file come in many types
        raise UserError(f"{path}: unreadable checkpoint ({type(exc).__name__})") from exc
    if not isinstance(ckpt, dict) or "state_dict" not in ckpt:
        raise UserError(f"{path}: not a Lightning checkpoint (no 'state_dict' entry)")
    return ckpt


def load_predictor(ckpt: str | Path | None = None, model: str | None = None,
                   data_dir: str | Path | None = None, device: str = "auto") -> Any:
    """A predictor in eval mode on ``device`` ("cpu", "cuda" or "auto": cuda when available)."""
    if ckpt is None and model is None:
        raise UserError("semsight policy: needs a predictor: pass --ckpt model.ckpt and/or --model NAME")
    if ckpt is not None:
        path = Path(ckpt)
        raw = _read_checkpoint(path)
        stored = raw.get("predictor_class")
        if stored:
            cls = resolve_predictor_class(str(stored), f"{path}: predictor_class")
            if model is not None and resolve_predictor_class(model) is not cls:
                raise UserError(f"--model {model}: the checkpoint {path} holds a {stored}")
        elif model is not None:
            cls = resolve_predictor_class(model)
        else:
            raise UserError(f"{path}: checkpoint has no 'predictor_class' entry; name its class with --model "
                            "NAME")
        hp = raw.get("hyper_parameters") or {}
        if "in_channels" in hp and int(hp["in_channels"]) != EXPECTED_CHANNELS:
            raise UserError(f"{path}: trained with in_channels={hp['in_channels']}, navigation feeds "
                            f"{EXPECTED_CHANNELS}")
        try:
            net = cls.load_from_checkpoint(path, map_location="cpu", weights_only=False)
        except UserError:
            raise
        except (RuntimeError, KeyError, TypeError) as exc:
            raise UserError(f"{path}: cannot load into {cls.__name__} ({type(exc).__name__}: "
                            f"{str(exc).splitlines()[0]})") from exc
    else:
        cls = resolve_predictor_class(model)  # type: ignore[arg-type]
        if getattr(cls, "learned", True):
            raise UserError(f"--model {model}: a learned predictor needs its trained weights: pass --ckpt "
                            "model.ckpt")
        net = cls()
        if getattr(net, "needs_fitting", False):
            if data_dir is None:
                raise UserError(f"--model {model}: must be fitted: pass --data DIR (fits on its train split) "
                                "or --ckpt")
            net.fit_baseline(ExplorationDataModule(data_dir=str(data_dir)))
    channels = getattr(net, "in_channels", None)
    if channels is not None and int(channels) != EXPECTED_CHANNELS:
        raise UserError(f"predictor {cls.__name__}: the predictor takes {channels} input channels, "
                        f"navigation feeds {EXPECTED_CHANNELS}")
    return net.to(select_device(device)).eval()


def select_device(device: str = "auto") -> Any:
    """``torch.device`` for "cpu", "cuda" or "auto" (cuda when available); cuda without a GPU is refused."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device == "cuda" and not torch.cuda.is_available():
        raise UserError("--device cuda: no CUDA device is available (use --device cpu or auto)")
    if device not in ("cpu", "cuda"):
        raise UserError(f"--device: expected cpu, cuda or auto, got {device!r}")
    return torch.device(device)
