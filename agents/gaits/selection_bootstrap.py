"""The selection's optimism measured by replaying it on simulated tours (a parametric
bootstrap), for the case cross-validation cannot see: every fold picks the same cycle.

:mod:`agents.gaits.holdout` predicts each fold's choice from the tour it left out. That is
unbiased on average over data sets, but not on *this* one when every fold chooses the gait
the BILP chose on all tours: the held-out draws are then the very draws that made the gait
look best, the fold's optimism reads near zero, and the prediction keeps its in-sample
optimism (issue 21: the default robot's R ``12 8``, 12.8 deg a cycle predicted after
cross-validation, 9.6 measured, 9.2 true; its edge 8 -> 12 learned 7.9 deg, true 5.3).

What the folds lack is a second draw of the competition. The bootstrap makes many: the
learned table is taken as the truth (edge means ``mu_e``, covariances ``Sigma_e``), and
each replicate b draws ``T`` new tours from it (one sample of N(mu_e, Sigma_e) per edge
and tour, missing where the real tour missed the edge), runs the whole selection on them
(the BILP, then the caller's ``adjust``, e.g. the symmetry check), and measures, for
each label L, how far the chosen gait's in-sample prediction lies from its motion under
the truth:

    o_b(L) = prod_{e in g_b} mean*_e  -  prod_{e in g_b} mu_e        (SE(2), per cycle)

The mean of o_b over the replicates is the bootstrap estimate of the selection's
optimism (Efron's bootstrap estimate of a statistic's bias, the statistic being the
predicted motion of the gait the selection picks): how much selecting among these many
competitors, at this noise, adds to the winner's apparent motion. It does not depend on
which cycle the real folds chose, so it is there when they all agree. The plug-in truth
holds the learned means, themselves spread by noise, so its top cycles stand further apart
than the robot's: the estimate is on the small side (an under-correction, measured in
``docs/gaits.md``), never a sign flip.
"""

from __future__ import annotations

import math

import numpy as np

from agents.gaits.holdout import HeldOut, replay_selection
from agents.gaits.synthesis import Synthesis, cycle_edges, predict_cycle
from common.primitives import Primitives

__all__ = ["bootstrap_optimism", "REPLICATES"]

REPLICATES = 8  # each one synthesis (~1 s on 16 states); the estimate's noise is reported


def _simulated_tours(prims: Primitives, rng: np.random.Generator) -> np.ndarray:
    """(T, m, 3) draws from the learned table, NaN where the real tours missed an edge."""
    s = prims.samples
    cov = np.nan_to_num(prims.cov) + 1e-15 * np.eye(3)
    chol = np.linalg.cholesky(cov)
    z = rng.standard_normal(s.shape)
    draws = np.nan_to_num(prims.mean)[None] + np.einsum("mij,tmj->tmi", chol, z)
    draws[~np.isfinite(s)] = np.nan
    return draws


def bootstrap_optimism(
    prims: Primitives,
    result: Synthesis,
    replicates: int = REPLICATES,
    seed: int = 0,
    adjust=None,
    say=None,
) -> dict[str, HeldOut]:
    """Per label of ``result``, the selection's optimism per cycle (SI: m, m, rad) as the
    bootstrap measures it (module doc), as a :class:`~agents.gaits.holdout.HeldOut` whose
    ``folds`` are the replicates and ``changed`` those that chose other states than
    ``result``. ``adjust(train, r)`` is what the caller did after the BILP (the symmetry
    check). Raises ValueError without per-tour samples (the draws keep their pattern)."""
    if prims.samples is None:
        raise ValueError("the bootstrap of the selection needs the table's per-tour samples")
    say = say or (lambda text: None)
    rng = np.random.default_rng([seed, 0xB007])
    diffs: dict[str, list[np.ndarray]] = {label: [] for label in result.labels}
    changed = dict.fromkeys(result.labels, 0)
    for b in range(replicates):
        _, r = replay_selection(_simulated_tours(prims, rng), prims, result, adjust)
        for label in result.labels:
            g = r.by_label(label)
            edges = cycle_edges(g.states, prims.n_states)
            truth, _ = predict_cycle(prims.mean, prims.cov, edges)
            o = _along(np.asarray(g.mean, dtype=float), truth, g.kind)
            if o is not None:
                diffs[label].append(o)
            changed[label] += list(g.states) != list(result.by_label(label).states)
        say(f"replicate {b + 1}/{replicates}: the selection replayed on simulated tours")
    out = {}
    for label, ds in diffs.items():
        a = np.array(ds) if ds else np.zeros((0,))
        opt = float(a.mean()) if len(a) else 0.0
        sd = float(a.std(ddof=1)) if len(a) >= 2 else 0.0
        g = result.by_label(label)
        out[label] = HeldOut(label, _world(opt, g.mean, g.kind), _world(sd, g.mean, g.kind, True),
                             len(a), changed[label])  # fmt: skip
    return out


def _along(predicted: np.ndarray, truth: np.ndarray, kind: str) -> float | None:
    """How much further the gait goes, as predicted, than under the truth, along what the
    selection rewards: a translation gait's progress along its own predicted direction (m),
    a rotation gait's turn in its own sense (rad). A replicate may pick another direction
    or sense than the real selection: measured so, its optimism still says how much the
    winner's motion is inflated."""
    if kind == "translation":
        n = math.hypot(predicted[0], predicted[1])
        if not n > 0:
            return None
        return float((predicted[:2] - truth[:2]) @ (predicted[:2] / n))
    d = math.remainder(predicted[2] - truth[2], 2 * math.pi)
    return float(math.copysign(1.0, predicted[2]) * d)


def _world(value: float, mean, kind: str, spread: bool = False) -> np.ndarray:
    """An optimism along the gait's own direction (or sense), as a motion per cycle in the
    gait's frame of ``mean`` (dx, dy, dtheta); ``spread``: a standard deviation (its size
    on the axes, unsigned)."""
    mean = np.asarray(mean, dtype=float)
    if kind == "translation":
        n = math.hypot(mean[0], mean[1])
        u = mean[:2] / n if n > 0 else np.zeros(2)
        xy = np.abs(u) * value if spread else u * value
        return np.array([xy[0], xy[1], 0.0])
    return np.array([0.0, 0.0, value if spread else math.copysign(value, mean[2])])
