"""Test-time augmentation over D4: the group elements, the average, and the predictor flag."""

from __future__ import annotations

import torch

from predictors import PSPNet
from predictors.tta import D4, apply_element, dihedral_average, group_elements, undo_element
from tests.helpers import TINY_PSP, synthetic_batch


def _ramp(b: int, h: int, w: int) -> torch.Tensor:
    return torch.arange(b * 3 * h * w, dtype=torch.float32).view(b, 3, h, w)


def test_each_element_is_undone_and_the_eight_are_distinct():
    x = _ramp(2, 5, 5)
    images = set()
    for k, flip in D4:
        y = apply_element(x, k, flip)
        assert torch.equal(undo_element(y, k, flip), x)
        images.add(tuple(y.flatten().tolist()))
    assert len(D4) == 8 and len(images) == 8
    assert group_elements(5, 5) == D4
    assert [e for e in group_elements(4, 6)] == [(0, False), (2, False), (0, True), (2, True)]


def test_a_pointwise_net_is_unchanged_and_a_position_dependent_one_is_averaged():
    x = torch.randn(2, 14, 6, 6)
    q = torch.zeros(2, dtype=torch.long)
    # equivariant under every element
    pointwise = lambda t, _q: (t[:, :10] * 2.0, t[:, :1] - 1.0)  # noqa: E731
    g, t = dihedral_average(pointwise, x, q)
    assert torch.allclose(g, x[:, :10] * 2.0) and torch.allclose(t, x[:, :1] - 1.0)

    column = torch.arange(6, dtype=torch.float32).view(1, 1, 1, 6)
    biased = lambda t, _q: (t[:, :10] + column, t[:, :1] + column)  # noqa: E731 - adds the column index
    g, t = dihedral_average(biased, x, q)
    # the average of the column index over D4 (turned back) is the mean index 2.5 everywhere
    assert torch.allclose(g, x[:, :10] + 2.5) and torch.allclose(t, x[:, :1] + 2.5)
    narrow = x[..., :4].contiguous()  # 6 x 4: only the four shape-keeping elements
    column4 = torch.arange(4, dtype=torch.float32).view(1, 1, 1, 4)
    g, _ = dihedral_average(lambda t, _q: (t[:, :10] + column4, t[:, :1]), narrow, q)
    assert torch.allclose(g, narrow[:, :10] + 1.5)


def test_predictor_flag_averages_outside_training_only():
    torch.manual_seed(0)
    model = PSPNet(**TINY_PSP, tta=True)
    calls = []
    inner = model.net.forward
    model.net.forward = lambda x, q: calls.append(tuple(x.shape)) or inner(x, q)
    batch = synthetic_batch(n=2, size=64)
    model.train()
    model(batch["x"], batch["query"])
    assert len(calls) == 1
    model.eval()
    calls.clear()
    with torch.no_grad():
        g, t = model(batch["x"], batch["query"])
        model.tta = False
        g1, _ = model(batch["x"], batch["query"])
    assert len(calls) == 9 and g.shape == g1.shape == (2, 10, 64, 64) and t.shape == (2, 1, 64, 64)
    assert not torch.allclose(g, g1)  # an untrained net is not equivariant: the average differs
    assert model.hparams.tta is True  # saved with the checkpoint
