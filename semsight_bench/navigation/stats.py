"""Confidence intervals over navigation episodes.

Methods (fixed, so that numbers in different runs mean the same thing):
- means of continuous per-episode values (Steps, SPL, Exploration Ratio) and paired differences:
  Student-t interval of the mean, ``mean +- t_{0.975, n-1} * s / sqrt(n)`` (s = sample std, ddof=1);
- proportions (Success rate): Wilson score interval, which stays inside [0, 1] and is sensible at 0% / 100%.
With a single episode (or none) no interval exists: the bounds are ``None``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats as _st

CONFIDENCE = 0.95


@dataclass(frozen=True)
class Interval:
    """A point estimate with its two-sided confidence interval (bounds None when undefined)."""

    mean: float
    low: float | None
    high: float | None
    n: int
    method: str

    @property
    def half_width(self) -> float | None:
        """Half the interval width (the '+-' figure), None when undefined."""
        if self.low is None or self.high is None:
            return None
        return (self.high - self.low) / 2.0

    def to_json(self) -> dict:
        return {"mean": self.mean, "low": self.low, "high": self.high, "n": self.n, "method": self.method}


def t_interval(values: Sequence[float] | np.ndarray, confidence: float = CONFIDENCE,
               bounds: tuple[float, float] | None = None) -> Interval:
    """Student-t interval of the mean of ``values``, clipped to ``bounds`` (the value range) if given."""
    x = np.asarray(values, dtype=np.float64).ravel()
    n = int(x.size)
    if n == 0:
        return Interval(float("nan"), None, None, 0, "t")
    mean = float(x.mean())
    if n < 2:
        return Interval(mean, None, None, n, "t")
    sem = float(x.std(ddof=1)) / math.sqrt(n)
    half = float(_st.t.ppf(0.5 + confidence / 2.0, n - 1)) * sem
    low, high = mean - half, mean + half
    if bounds is not None:
        low, high = max(bounds[0], low), min(bounds[1], high)
    return Interval(mean, low, high, n, "t")


def wilson_interval(successes: Sequence[bool] | np.ndarray, confidence: float = CONFIDENCE) -> Interval:
    """Wilson score interval of a success proportion."""
    s = np.asarray(successes, dtype=bool).ravel()
    n = int(s.size)
    if n == 0:
        return Interval(float("nan"), None, None, 0, "wilson")
    p = float(s.mean())
    if n < 2:
        return Interval(p, None, None, n, "wilson")
    z = float(_st.norm.ppf(0.5 + confidence / 2.0))
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return Interval(p, max(0.0, centre - half), min(1.0, centre + half), n, "wilson")


def paired_difference(a: Sequence[float], b: Sequence[float], confidence: float = CONFIDENCE) -> Interval:
    """Mean of ``a - b`` over paired episodes with its t-interval (a and b must align episode by episode)."""
    xa, xb = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if xa.shape != xb.shape:
        raise ValueError(f"paired_difference: shapes differ ({xa.shape} vs {xb.shape})")
    iv = t_interval(xa - xb, confidence)
    return Interval(iv.mean, iv.low, iv.high, iv.n, "paired-t")
