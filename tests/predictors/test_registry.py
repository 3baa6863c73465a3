"""The one predictor-class resolver, and that jsonargparse (used by fit/test/predict) resolves
the same way."""

from __future__ import annotations

import sys

import pytest
from jsonargparse import ArgumentParser

import predictors
from predictors import ForesightPredictor, NonLearnedPredictor, resolve_predictor_class
from predictors.base import check_net_outputs
from predictors.registry import class_path
from semsight_bench.errors import UserError


def _jsonargparse_class(name: str) -> type:
    parser = ArgumentParser(exit_on_error=False)
    parser.add_subclass_arguments(ForesightPredictor, "model", fail_untyped=False)
    cfg = parser.parse_object({"model": {"class_path": name}})
    module, _, cls = cfg.model.class_path.rpartition(".")  # jsonargparse's resolution, as a full import path
    return getattr(__import__(module, fromlist=[cls]), cls)


@pytest.fixture
def user_module(tmp_path, monkeypatch):
    (tmp_path / "my_preds.py").write_text(
        "from predictors import CopyObserved\n\nclass MyCopy(CopyObserved):\n    pass\n\n"
        "class NotAPredictor:\n    pass\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    yield "my_preds"
    sys.modules.pop("my_preds", None)


def test_builtins_by_name_and_by_dotted_path():
    assert resolve_predictor_class("PSPNet") is predictors.PSPNet
    assert resolve_predictor_class("predictors.pspnet.PSPNet") is predictors.PSPNet
    assert resolve_predictor_class(class_path(predictors.UNet)) is predictors.UNet
    assert set(predictors.available()) >= {"PSPNet", "UNet", "ObservedOnly", "CopyObserved", "FrequencyPrior"}


def test_user_class_by_dotted_path(user_module):
    cls = resolve_predictor_class(f"{user_module}.MyCopy")
    assert cls.__name__ == "MyCopy" and issubclass(cls, ForesightPredictor)


@pytest.mark.parametrize("name", ["CopyObserved", "predictors.copy_observed.CopyObserved", "my_preds.MyCopy"])
def test_jsonargparse_resolves_the_same_class(name, user_module):
    assert _jsonargparse_class(name) is resolve_predictor_class(name)


@pytest.mark.parametrize("name, message", [
    ("NoSuchNet", "unknown predictor 'NoSuchNet'; built-ins: CopyObserved"),
    ("nosuchmodule.Net", "cannot import module 'nosuchmodule'"),
    ("my_preds.Missing", "module 'my_preds' has no class 'Missing'"),
    ("my_preds.NotAPredictor", "is not a ForesightPredictor subclass"),
    ("", "expected a predictor class name"),
])
def test_errors_name_the_field(name, message, user_module):
    with pytest.raises(UserError) as err:
        resolve_predictor_class(name, "models[2].class")
    assert str(err.value).startswith("models[2].class:") and message in str(err.value)


def test_a_subclass_that_forgets_its_net_gets_a_clear_error():
    import torch

    class Forgot(ForesightPredictor):
        pass

    with pytest.raises(UserError, match="Forgot: assign self.net"):
        Forgot()(torch.zeros(1, 14, 8, 8), torch.zeros(1, dtype=torch.long))


def test_net_output_contract_is_checked():
    import torch

    x = torch.zeros(2, 14, 8, 8)
    check_net_outputs("Ok", x, (torch.zeros(2, 10, 8, 8), torch.zeros(2, 1, 8, 8)))
    with pytest.raises(UserError, match="must return a tuple"):
        check_net_outputs("Bad", x, torch.zeros(2, 10, 8, 8))
    with pytest.raises(UserError, match=r"target_logits has shape \(2, 6, 8, 8\), expected \(2, 1, 8, 8\)"):
        check_net_outputs("Bad", x, (torch.zeros(2, 10, 8, 8), torch.zeros(2, 6, 8, 8)))


def test_fitted_baselines_declare_their_fitting_step():
    assert predictors.FrequencyPrior.needs_fitting and not predictors.CopyObserved.needs_fitting
    assert predictors.CopyObserved().fitted
    assert not predictors.FrequencyPrior().fitted

    class Declares(NonLearnedPredictor):
        needs_fitting = True

    with pytest.raises(NotImplementedError, match="fit_baseline is not implemented"):
        Declares().fit_baseline(None)
