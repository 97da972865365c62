"""95% confidence intervals for the evaluator's figures.

- a rate (successes out of n runs): the Wilson score interval, which stays inside [0, 1]
  and is not empty at 0 or n successes;
- a mean: mean +- t_{0.975, n-1} s / sqrt(n) (Student t).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["wilson", "mean_interval", "Z95"]

Z95 = 1.959963984540054


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float, float]:
    """(rate, low, high) of ``successes`` out of ``n`` (NaNs when n is 0)."""
    if n <= 0:
        return math.nan, math.nan, math.nan
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return p, max(0.0, centre - half), min(1.0, centre + half)


def mean_interval(values) -> tuple[float, float, float]:
    """(mean, low, high) of ``values``; the interval is the mean itself for one value and
    NaN for none. Infinite values (e.g. no obstacle ever near) are left out."""
    from scipy.stats import t

    v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
    if len(v) == 0:
        return math.nan, math.nan, math.nan
    m = float(v.mean())
    if len(v) == 1:
        return m, m, m
    half = float(t.ppf(0.975, len(v) - 1)) * float(v.std(ddof=1)) / math.sqrt(len(v))
    return m, m - half, m + half
