"""A gait's model on one surface from its measured cycles: the mean, the cycle-to-cycle
noise ``R`` and the drift ``Q`` of the mean per cycle (a local-level model).

Pure numpy. The real three-limb runs show that a gait's motion on one surface wanders within
a run far beyond its cycle-to-cycle noise (issue 22: gait H on the mat 0.67 cm a cycle in
cycles 1-10, 0.32 cm in 51-60, noise 0.06 cm). Take the per-cycle motion as

    x_c = mu_c + v_c,   v_c ~ N(0, R)        (cycle-to-cycle noise)
    mu_{c+1} = mu_c + w_c,   w_c ~ N(0, Q)   (the model's drift, a random walk)

then the variogram of the run is linear in the lag: ``Var(x_{c+k} - x_c) = 2 R + k Q``
(per axis). :func:`fit_drift` fits ``2 R`` and ``Q`` to the lags 1..``max_lag`` by least
squares, each clipped at zero, and takes the full ``R`` from the first differences
(``Cov(x_{c+1} - x_c) = 2 R + Q``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["DriftFit", "fit_drift", "MIN_CYCLES"]

MIN_CYCLES = 8  # fewer cycles say too little about the drift: the options' default is used


@dataclass(frozen=True)
class DriftFit:
    """``mean`` (3,), ``noise`` R (3, 3) and ``drift`` Q (3, 3, diagonal) per cycle, from
    ``cycles`` cycles (m, m, rad)."""

    mean: np.ndarray
    noise: np.ndarray
    drift: np.ndarray
    cycles: int


def _psd(c: np.ndarray, floor: float = 1e-12) -> np.ndarray:
    c = 0.5 * (c + c.T)
    w, v = np.linalg.eigh(c)
    return (v * np.maximum(w, floor)) @ v.T


def fit_drift(per_cycle, max_lag: int = 10) -> DriftFit:
    """The local-level model of one run's per-cycle motion ``per_cycle`` (n, 3) (module
    docstring); ``n >= MIN_CYCLES`` (ValueError otherwise)."""
    x = np.asarray(per_cycle, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"per-cycle motion must be (n, 3), got shape {x.shape}")
    n = len(x)
    if n < MIN_CYCLES:
        raise ValueError(f"{n} cycles: at least {MIN_CYCLES} are needed to fit the drift")
    lags = np.arange(1, max(2, min(max_lag, n // 3)) + 1)
    v = np.stack([np.var(x[k:] - x[:-k], axis=0) for k in lags])  # (lags, 3)
    a = np.stack([np.full(len(lags), 2.0), lags.astype(float)], axis=1)
    coef, *_ = np.linalg.lstsq(a, v, rcond=None)  # rows: R, Q per axis
    q = np.maximum(coef[1], 0.0)
    d1 = np.diff(x, axis=0)
    r = (np.cov(d1, rowvar=False, ddof=1) - np.diag(q)) / 2.0
    r = _psd(r, floor=1e-12)
    return DriftFit(x.mean(axis=0), r, np.diag(q), n)
