"""95% confidence intervals for the evaluator's figures.

- a rate (successes out of n runs): the Wilson score interval, which stays inside [0, 1]
  and is not empty at 0 or n successes;
- a mean: mean +- t_{0.975, n-1} s / sqrt(n) (Student t);
- a median: between two order statistics (distribution-free, binomial).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["wilson", "mean_interval", "median_interval", "Z95"]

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


def median_interval(values, z: float = Z95) -> tuple[float, float, float]:
    """(median, low, high) of ``values``: the distribution-free interval between the order
    statistics ``x_(l)`` and ``x_(n+1-l)``, ``l`` the binomial(n, 1/2) quantile at
    ``Phi(-z)`` (at least 95% coverage at ``Z95``; the sample's range when ``n`` is small).
    NaNs for no value; infinite values are left out."""
    from scipy.stats import binom, norm

    v = np.sort(np.asarray([x for x in values if math.isfinite(x)], dtype=float))
    n = len(v)
    if n == 0:
        return math.nan, math.nan, math.nan
    low = max(1, int(binom.ppf(float(norm.cdf(-z)), n, 0.5)))
    return float(np.median(v)), float(v[low - 1]), float(v[n - low])
