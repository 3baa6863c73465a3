"""BatchedPredictor's P_q source (the target head or channel q of the global head) and its P_blocked map."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from semsight_bench.navigation.runner import BatchedPredictor


class FixedHeads(nn.Module):
    """Global channel c is the constant c - 5; the target map is the constant 2."""

    def __init__(self) -> None:
        super().__init__()
        self.dummy = nn.Parameter(torch.zeros(()))

    def forward(self, x, q):
        b, _, h, w = x.shape
        g = (torch.arange(10, dtype=torch.float32) - 5).view(1, 10, 1, 1).expand(b, 10, h, w)
        return g, torch.full((b, 1, h, w), 2.0)


class FakeAgent:
    def __init__(self, q: int) -> None:
        self.q, self.t = q, 0
        self.labels = np.zeros((16, 16), np.uint8)
        self.explored = np.zeros((16, 16), bool)

    def trajectory(self):
        return np.array([[8.0, 8.0]], np.float32)


@pytest.mark.parametrize("source,expected", [("target", lambda q: 2.0), ("global", lambda q: q - 5.0)])
def test_pq_source_selects_the_head(source, expected):
    pred = BatchedPredictor(FixedHeads(), batch_size=2, pq_source=source)
    maps = pred([FakeAgent(0), FakeAgent(3), FakeAgent(5)])
    sig = lambda v: 1 / (1 + np.exp(-v))  # noqa: E731
    for q, (m, blocked) in zip((0, 3, 5), maps, strict=True):
        assert m.shape == blocked.shape == (16, 16)
        np.testing.assert_allclose(m, sig(expected(q)), rtol=1e-6)
        # wall is channel 7 (logit 2), outside channel 9 (logit 4): their sum clipped to 1
        np.testing.assert_allclose(blocked, min(1.0, sig(2.0) + sig(4.0)), rtol=1e-6)


def test_blocked_is_the_sum_of_wall_and_outside_probabilities():
    class LowWalls(FixedHeads):
        def forward(self, x, q):
            g, t = super().forward(x, q)
            return g - 8.0, t  # wall logit -6, outside -4

    (_, blocked), = BatchedPredictor(LowWalls(), pq_source="target")([FakeAgent(1)])
    sig = lambda v: 1 / (1 + np.exp(-v))  # noqa: E731
    np.testing.assert_allclose(blocked, sig(-6.0) + sig(-4.0), rtol=1e-5)


def test_unknown_pq_source_is_refused():
    with pytest.raises(ValueError, match="pq_source"):
        BatchedPredictor(FixedHeads(), pq_source="middle")


class ConvHeads(nn.Module):
    """A 1x1 convolution: its output dtype shows whether autocast was on."""

    def __init__(self) -> None:
        super().__init__()
        torch.manual_seed(0)
        self.conv = nn.Conv2d(14, 11, 1)
        self.dtypes: list[torch.dtype] = []

    def forward(self, x, q):
        out = self.conv(x)
        self.dtypes.append(out.dtype)
        return out[:, :10], out[:, 10:]


def test_bf16_precision_runs_the_forward_pass_under_autocast():
    agents = [FakeAgent(0), FakeAgent(2)]
    for a in agents:
        a.labels[4:9, 3:12] = 1
        a.explored[2:10, 2:14] = True
    net = ConvHeads()
    full = BatchedPredictor(net, pq_source="target", precision="32-true")(agents)
    half = BatchedPredictor(net, pq_source="target", precision="bf16-mixed")(agents)
    assert net.dtypes == [torch.float32, torch.bfloat16]
    for (p32, b32), (p16, b16) in zip(full, half, strict=True):
        assert p16.dtype == np.float32 and b16.dtype == np.float32
        np.testing.assert_allclose(p16, p32, atol=0.02)
        np.testing.assert_allclose(b16, b32, atol=0.03)
    with pytest.raises(ValueError, match="precision"):
        BatchedPredictor(net, precision="16-mixed")


def test_navigation_config_names_a_bad_precision():
    from semsight_bench.errors import UserError
    from semsight_bench.navigation.config import NavigationConfig

    assert NavigationConfig(precision="bf16-mixed").validate().precision == "bf16-mixed"
    with pytest.raises(UserError, match="--precision: expected one of auto, 32-true, bf16-mixed"):
        NavigationConfig(precision="fp16").validate()


def test_a_model_that_pools_its_input_gets_the_pooled_encoding_and_the_same_maps():
    """A net with ``input_downsample`` is given the agents' states encoded already pooled
    (`encode_input(pool=k)`, bit for bit `F.avg_pool2d` of the full encoding): the same P_q and
    P_blocked, bit for bit, as through the full input; with test-time augmentation the full input."""
    from predictors import PSPNet
    from semsight_bench.encoding import encode_input

    rng = np.random.default_rng(0)
    agents = []
    for q in (0, 3):
        a = FakeAgent(q)
        a.labels, a.explored = (rng.integers(0, 10, (64, 64)).astype(np.uint8), rng.random((64, 64)) < 0.5)
        a.trajectory = lambda: np.array([[20.0, 30.0], [21.0, 31.0]], np.float32)
        a.t = 1
        agents.append(a)
    full = encode_input(agents[0].labels, agents[0].trajectory(), 1, agents[0].explored)
    pooled = encode_input(agents[0].labels, agents[0].trajectory(), 1, agents[0].explored, pool=4)
    assert torch.equal(torch.from_numpy(pooled), torch.nn.functional.avg_pool2d(torch.from_numpy(full), 4))
    torch.manual_seed(0)
    model = PSPNet(encoder_name="resnet18", encoder_depth=3, psp_out_channels=16, input_downsample=4,
                   channels_last=True).eval()
    predictor = BatchedPredictor(model, batch_size=2, precision="32-true")
    assert predictor.input_pooling() == 4
    shapes = []
    model.net.register_forward_pre_hook(lambda _, args: shapes.append(tuple(args[0].shape)))
    model.input_pooling = lambda: 1  # as a predictor that does not pool: the full input
    through_full = predictor(agents)
    del model.input_pooling
    through_pooled = predictor(agents)
    assert shapes == [(2, 14, 64, 64), (2, 14, 16, 16)]
    for (p_full, b_full), (p_pooled, b_pooled) in zip(through_full, through_pooled, strict=True):
        assert p_pooled.shape == (64, 64)
        np.testing.assert_array_equal(p_pooled, p_full)
        np.testing.assert_array_equal(b_pooled, b_full)
    model.tta = True
    assert predictor.input_pooling() == 1
