"""Bilinear resizing as matrix products equals F.interpolate(align_corners=False), values and gradients."""

import pytest
import torch
import torch.nn.functional as F

from predictors.upsample import interpolation_matrix, resize_bilinear


@pytest.mark.parametrize("size_in,size_out", [((16, 16), (256, 256)), ((5, 7), (40, 21)), ((8, 12), (3, 5)),
                                               ((1, 4), (6, 8)), ((9, 9), (9, 18))])
def test_resize_equals_interpolate_values_and_gradients(size_in, size_out):
    g = torch.Generator().manual_seed(0)
    x = torch.randn(2, 3, *size_in, dtype=torch.float64, generator=g)
    a, b = x.clone().requires_grad_(), x.clone().requires_grad_()
    ours = resize_bilinear(a, size_out)
    ref = F.interpolate(b, size=size_out, mode="bilinear", align_corners=False)
    assert ours.shape == ref.shape and ours.is_contiguous()
    assert torch.allclose(ours, ref, atol=1e-12)
    up = torch.randn(ref.shape, dtype=torch.float64, generator=g)
    (ours * up).sum().backward()
    (ref * up).sum().backward()
    assert torch.allclose(a.grad, b.grad, atol=1e-12)


def test_rows_of_the_interpolation_matrix_sum_to_one():
    a = interpolation_matrix(37, 5, torch.float64)
    assert a.shape == (37, 5) and (a >= 0).all()
    assert torch.allclose(a.sum(dim=1), torch.ones(37, dtype=torch.float64))
    with pytest.raises(ValueError, match="sizes"):
        interpolation_matrix(0, 4)


def test_channels_last_float32_and_autocast_inputs():
    g = torch.Generator().manual_seed(1)
    x = torch.randn(2, 10, 16, 16, generator=g).contiguous(memory_format=torch.channels_last)
    ref = F.interpolate(x, size=(64, 64), mode="bilinear", align_corners=False)
    out = resize_bilinear(x, (64, 64))
    assert out.dtype == torch.float32 and torch.allclose(out, ref, atol=1e-5)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        low = resize_bilinear(x.bfloat16(), (64, 64))
    assert low.dtype == torch.bfloat16 and torch.allclose(low.float(), ref, atol=0.05)
    assert resize_bilinear(x, (16, 16)) is x


def test_matrices_first_built_in_inference_mode_still_serve_backward():
    """Lightning validates (inference mode) before it trains: the cached matrices must work for both."""
    x = torch.randn(1, 2, 3, 5)
    with torch.inference_mode():
        first = resize_bilinear(x, (11, 13))
    xg = x.clone().requires_grad_()
    out = resize_bilinear(xg, (11, 13))
    out.sum().backward()
    assert torch.equal(out.detach(), first) and xg.grad is not None
