"""How well the trials of one table agree: edges trusted, per-axis agreement, outliers.

For a table learned from Euler-tour trials (``Primitives.all_samples``: every trial, those
left out too, (T, m, 3)), per surface:

- an edge is *trusted* when at least ``MIN_TRIALS`` of the used trials have a trusted
  sample of it (a held slot, a skipped transition or a sample far from the other trials'
  median untrusts a trial's sample: :mod:`agents.gaits.raw_tours`);
- the *agreement* per axis: the correlation over the edges two trials share of their dx
  (dy, dtheta) samples, for every pair of used trials; its median over the pairs;
- *outliers*: the trials :func:`agents.gaits.learn.learn` left out (median correlation with
  the others below the threshold), named with their score.
"""

from __future__ import annotations

import itertools

import numpy as np

__all__ = ["MIN_TRIALS", "pair_correlations", "surface_report"]

MIN_TRIALS = 3
AXES = ("dx", "dy", "dtheta")


def pair_correlations(samples) -> np.ndarray:
    """(T, T, 3) per-axis correlation of every pair of trials over their common edges (NaN
    on the diagonal and for pairs with fewer than 5 common edges)."""
    s = np.asarray(samples, dtype=float)
    t = len(s)
    out = np.full((t, t, 3), np.nan)
    for a, b in itertools.combinations(range(t), 2):
        ok = np.isfinite(s[a]).all(axis=1) & np.isfinite(s[b]).all(axis=1)
        if ok.sum() < 5:
            continue
        for k in range(3):
            out[a, b, k] = out[b, a, k] = np.corrcoef(s[a, ok, k], s[b, ok, k])[0, 1]
    return out


def surface_report(prim, min_trials: int = MIN_TRIALS) -> dict:
    """The report (module docstring) of a learned table, JSON-ready."""
    trials = list(prim.trials)
    every = prim.all_samples if prim.all_samples is not None else prim.samples
    used = [k for k, t in enumerate(trials) if t.get("used", True)]
    m = prim.n_edges
    untrusted = []
    for e in np.flatnonzero(prim.n < min_trials):
        i, j = prim.edge(int(e) + 1)
        untrusted.append(
            {"from": i, "to": j, "n": int(prim.n[e]),
             "why": f"{int(prim.n[e])} trusted sample(s) of {len(used)} trial(s)"}
        )  # fmt: skip
    axis = {k: None for k in AXES}
    pairs = []
    if every is not None and len(used) >= 2:
        corr = pair_correlations(np.asarray(every)[used])
        iu = np.triu_indices(len(used), 1)
        for k, name in enumerate(AXES):
            v = corr[..., k][iu]
            v = v[np.isfinite(v)]
            axis[name] = round(float(np.median(v)), 3) if len(v) else None
        for a, b in zip(*iu, strict=True):
            pairs.append(
                {"a": trials[used[a]]["source"], "b": trials[used[b]]["source"]}
                | {n: _r(corr[a, b, k]) for k, n in enumerate(AXES)}
            )
    outliers = [t["source"] for t in trials if not t.get("used", True) or t.get("reason")]
    return {
        "surface": prim.surface,
        "edges": m,
        "min_trials": min_trials,
        "edges_trusted": int((prim.n >= min_trials).sum()),
        "untrusted_edges": untrusted,
        "axis_agreement": axis,
        "trial_agreement": {t["source"]: t.get("agreement") for t in trials},
        "outliers": outliers,
        "pairs": pairs,
    }


def _r(v: float) -> float | None:
    return round(float(v), 3) if np.isfinite(v) else None
