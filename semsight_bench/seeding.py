"""Seed derivation shared by dataset generation, streaming data and navigation episode lists.

Every random stream in the project is derived from a (base seed, purpose, index) triple through
NumPy's SeedSequence, so the same seed always gives the same floorplans, episodes and shards,
independent of worker count or order of execution.
"""

from __future__ import annotations

import zlib

import numpy as np


def derive_seed(base_seed: int, purpose: str, *index: int) -> int:
    """A 63-bit seed for one (purpose, index...) stream of ``base_seed``; stable across runs and platforms."""
    seq = np.random.SeedSequence([int(base_seed) & 0xFFFFFFFF, zlib.crc32(purpose.encode()),
                                  *[int(i) & 0xFFFFFFFF for i in index]])
    return int(seq.generate_state(2, dtype=np.uint32).astype(np.uint64)
               @ np.array([1 << 31, 1], dtype=np.uint64)) & ((1 << 63) - 1)


def rng_for(base_seed: int, purpose: str, *index: int) -> np.random.Generator:
    """A NumPy Generator for one (purpose, index...) stream of ``base_seed``."""
    return np.random.default_rng(derive_seed(base_seed, purpose, *index))
