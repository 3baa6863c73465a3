"""Fixtures for the whole suite (a folder's own fixtures are in its conftest.py; plain helpers in
tests/helpers.py)."""

from pathlib import Path

import numpy as np
import pytest


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)


@pytest.fixture(scope="module")
def navigation_dataset(tmp_path_factory) -> Path:
    """A tiny generated dataset for `navigate` and the navigation callback: 6 procedural layouts (the default
    preset on its smallest drawing board, 256 px), 2 per shard, 20-step episodes, centred frame."""
    from semsight_bench.dataset.generate import GenerateConfig, generate_dataset
    from semsight_bench.sim import SimConfig

    out = tmp_path_factory.mktemp("navdata")
    cfg = GenerateConfig(layouts=6, layouts_per_shard=2, splits=(0.34, 0.33, 0.33),
                         sim=SimConfig(max_steps=20, frame_every=2, num_frames=10).to_dict(), procedural={},
                         frame={"kind": "centred", "canvas": 256})
    generate_dataset(cfg, out, progress=False)
    return out
