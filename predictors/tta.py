"""Test-time augmentation over the symmetries of the square: flips and quarter turns.

Training augments with rotations in [-180, 180] degrees and horizontal flips
(``datamodules.augment``), so a trained predictor should map a turned or mirrored map to the
turned or mirrored prediction; it does so only approximately. Averaging its logits over the
eight elements of the dihedral group D4 (each applied to the input, undone on the output) removes
the part of the error that is not equivariant, at eight times the inference cost and with no
retraining. A non-square input is only flipped (the four elements that keep its shape).
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor

#: (quarter turns k, flip the last axis) for each element; the first is the identity.
D4: tuple[tuple[int, bool], ...] = tuple((k, f) for f in (False, True) for k in range(4))


def apply_element(t: Tensor, k: int, flip: bool) -> Tensor:
    """g(t) for (B,C,H,W) ``t``: mirror the columns (if ``flip``), then ``k`` anticlockwise quarter turns."""
    if flip:
        t = torch.flip(t, dims=(-1,))
    return torch.rot90(t, k, dims=(-2, -1)) if k % 4 else t


def undo_element(t: Tensor, k: int, flip: bool) -> Tensor:
    """g^-1(t): the inverse of ``apply_element(., k, flip)``."""
    if k % 4:
        t = torch.rot90(t, -k, dims=(-2, -1))
    return torch.flip(t, dims=(-1,)) if flip else t


def group_elements(height: int, width: int) -> tuple[tuple[int, bool], ...]:
    """All of D4 for a square input; the shape-preserving four (0/2 turns, with/without flip) otherwise."""
    return D4 if height == width else tuple(e for e in D4 if e[0] % 2 == 0)


def dihedral_average(
    net: Callable[[Tensor, Tensor], tuple[Tensor, Tensor]], x: Tensor, query: Tensor
) -> tuple[Tensor, Tensor]:
    """Mean over the group of g^-1(net(g(x), query)) for both outputs (global and target logits).

    Logits are averaged (in float32), not probabilities: the result is again a logit map, so the
    argmax, the sigmoid target map and every metric read it as they read one pass.
    """
    elements = group_elements(x.shape[-2], x.shape[-1])
    sums: list[Tensor] | None = None
    for k, flip in elements:
        outs = net(apply_element(x, k, flip), query)
        outs = [undo_element(o, k, flip).float() for o in outs]
        sums = outs if sums is None else [s + o for s, o in zip(sums, outs, strict=True)]
    assert sums is not None
    n = float(len(elements))
    return sums[0] / n, sums[1] / n
