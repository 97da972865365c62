"""Trials that disagree with the others: a damaged Euler-tour trial, found by correlation.

A trial whose per-edge motions correlate poorly with every other trial's (the reference
``motion_primitives.npz`` trial 3: 0.1-0.4 per axis against 0.86-0.94 among the other
four, its edges shifted by two) inflates every variance. :func:`disagreeing_trials` scores
each trial by the median, over the other trials, of its per-axis correlation averaged over
the three axes, and names those below a threshold.
"""

from __future__ import annotations

import numpy as np

__all__ = ["trial_agreement", "disagreeing_trials", "AGREEMENT_THRESHOLD"]

AGREEMENT_THRESHOLD = 0.6


def trial_agreement(samples) -> np.ndarray:
    """Per trial: median over the other trials of the mean per-axis correlation (T,)."""
    s = np.asarray(samples, dtype=float)
    if s.ndim != 3 or s.shape[0] < 3 or s.shape[2] != 3:
        raise ValueError(f"need (trials >= 3, edges, 3) samples to compare, got {s.shape}")
    t = s.shape[0]
    corr = np.ones((t, t))
    for a in range(t):
        for b in range(a + 1, t):
            ok = np.all(np.isfinite(s[a]) & np.isfinite(s[b]), axis=1)
            r = [np.corrcoef(s[a, ok, k], s[b, ok, k])[0, 1] for k in range(3)]
            corr[a, b] = corr[b, a] = float(np.nanmean(r))
    return np.array([np.median(np.delete(corr[a], a)) for a in range(t)])


def disagreeing_trials(samples, threshold: float = AGREEMENT_THRESHOLD) -> list[int]:
    """0-based indices of the trials whose agreement is below ``threshold``."""
    return [int(k) for k in np.flatnonzero(trial_agreement(samples) < threshold)]
