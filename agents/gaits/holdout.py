"""Selection bias of the gait BILP, and predictions from trials the selection did not see.

The BILP (:mod:`agents.gaits.synthesis`) picks, among many cycles, those whose *learned*
edge means ``mu_e`` look best; a learned mean is the true one plus noise, so the cycles
picked are those whose noise happened to help, and the SE(2) product of their learned means
(the gait's predicted motion per cycle, ``g.mean``) overstates what the robot does (issue
21: ``discover --sim`` on ``variant:3``, R predicted 12.8 deg a cycle, measured 9.0, true
8.6). A prediction from the same trials that chose the gait cannot see this.

Cross-validation over tours removes it at the root. With the learned table's ``T`` trials
(one per Euler tour, ``prims.samples`` of shape (T, m, 3)), for each tour k:

1. select: synthesize from the other ``T - 1`` tours (the same weights, robot, surface
   and broken limb): gaits ``g_k`` (R, T1..TN);
2. predict: the SE(2) product over ``g_k``'s edges of tour k's own draws, a prediction the
   selection did not see, and compare it with ``g_k``'s in-sample prediction.

The optimism of a label L is the mean over folds of (in-sample - held-out) motion per cycle:
what selecting on noisy means adds, measured on this robot's data. The library's gait (the
one chosen on all ``T`` tours) is then predicted as its in-sample motion minus that
optimism (:func:`debias`), with an interval that holds the per-cycle spread over the tours
and the optimism's standard error. Unbiased is not exact: one-tour folds are noisy (on
variant:3 over 12 seeded sets of five tours, R's bias +1.5 -> -0.1 deg a cycle, its rms
error 1.8 -> 2.1 deg; T1's bias +0.29 -> +0.07 cm, rms 0.34 -> 0.29 cm); skipping an axis
whose optimism the folds cannot tell from zero was tried and left half the bias. When
every fold picks the library's cycle the folds' optimism is zero by construction (in the
linear approximation the mean over folds of mean_-k - x_k is nil), and
:mod:`agents.gaits.selection_bootstrap` measures it instead (``apply_holdout(..., boot=)``).
The folds select on
``T - 1`` tours, so the correction is a little larger than the optimism of ``T``. Cost: T more syntheses (a few seconds for 16 states).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from agents.gaits.synthesis import Synthesis, cycle_edges, synthesize
from common import se2
from common.primitives import Primitives

__all__ = ["HeldOut", "holdout", "debias", "apply_holdout", "replay_selection", "MIN_TRIALS"]

MIN_TRIALS = 3  # two to select on (each edge needs a variance), one to predict


@dataclass
class HeldOut:
    """One label's cross-validated prediction (SI units: m, m, rad per cycle)."""

    label: str
    optimism: np.ndarray  # mean over folds of in-sample - held-out motion (3,)
    spread: np.ndarray  # standard deviation of that difference over the folds (3,)
    folds: int  # folds that predicted this label (every edge of g_k measured in tour k)
    changed: int  # folds whose g_k differs from the gait chosen on every tour

    def to_json(self) -> dict:
        return {
            "optimism": [float(v) for v in self.optimism],
            "spread": [float(v) for v in self.spread],
            "folds": self.folds,
            "changed": self.changed,
        }


def _product(draws: np.ndarray) -> np.ndarray:
    g = se2.identity()
    for w in draws:
        g = se2.compose(g, w)
    return g


def replay_selection(samples: np.ndarray, prims: Primitives, result: Synthesis, adjust=None):
    """The whole selection (the BILP with ``result``'s weights, robot, surface and broken
    limb, then ``adjust``: the symmetry check) run again on per-tour ``samples`` of
    ``prims``' robot: what cross-validation and the bootstrap replay. Returns
    ``(table, synthesis)``."""
    train = Primitives.from_samples(samples, robot=prims.robot, surface=prims.surface)
    r = synthesize(train, result.weights, robot=result.robot, surface=result.surface,
                   broken_limb=result.broken_limb)  # fmt: skip
    if adjust is not None:
        adjust(train, r)
    return train, r


def holdout(prims: Primitives, result: Synthesis, say=None, adjust=None) -> dict[str, HeldOut]:
    """Leave-one-tour-out predictions of the labels of ``result`` (synthesized from
    ``prims`` with its weights, robot, surface and broken limb). ``adjust(train, r)``:
    what the caller did to ``result`` after the BILP, done to each fold's ``r`` too (e.g.
    :func:`agents.gaits.symmetry.check_rotated`), so the folds repeat the whole selection.
    Raises ValueError when ``prims`` has no per-trial samples or fewer than
    :data:`MIN_TRIALS` trials."""
    s = prims.samples
    if s is None or s.shape[0] < MIN_TRIALS:
        have = 0 if s is None else s.shape[0]
        raise ValueError(
            f"cross-validation over tours needs the per-tour samples of at least {MIN_TRIALS} "
            f"tours (the table has {have})"
        )
    say = say or (lambda text: None)
    diffs: dict[str, list[np.ndarray]] = {label: [] for label in result.labels}
    changed = dict.fromkeys(result.labels, 0)
    for k in range(s.shape[0]):
        _, r = replay_selection(np.delete(s, k, axis=0), prims, result, adjust)
        for label in result.labels:
            g = r.by_label(label)
            edges = cycle_edges(g.states, prims.n_states)
            held = s[k, edges]
            if not np.isfinite(held).all():
                continue  # tour k missed an edge of this gait: no held-out prediction
            d = np.asarray(g.mean, dtype=float) - _product(held)
            d[2] = math.remainder(d[2], 2 * math.pi)
            diffs[label].append(d)
            changed[label] += list(g.states) != list(result.by_label(label).states)
        say(f"fold {k + 1}/{s.shape[0]}: selected on the other tours, predicted tour {k + 1}")
    out = {}
    for label, ds in diffs.items():
        a = np.array(ds) if ds else np.zeros((0, 3))
        opt = a.mean(axis=0) if len(a) else np.zeros(3)
        sd = a.std(axis=0, ddof=1) if len(a) >= 2 else np.zeros(3)
        out[label] = HeldOut(label, opt, sd, len(a), changed[label])
    return out


def debias(mean, cov, held: HeldOut, trials: int) -> tuple[np.ndarray, np.ndarray]:
    """The gait's motion per cycle predicted without selection bias, and the variance of
    that prediction (diagonal, 3): in-sample ``mean`` minus the optimism; the variance is
    that of a mean of ``trials`` cycles (``cov``: per-cycle spread) plus the optimism's
    standard error over the folds."""
    opt, var = held.optimism, np.diagonal(np.asarray(cov, dtype=float)) / max(trials, 1)
    if held.folds >= 2:
        var = var + held.spread**2 / held.folds
    return np.asarray(mean, dtype=float) - opt, var


def apply_holdout(
    result: Synthesis, held: dict[str, HeldOut], trials: int, boot: dict[str, HeldOut] | None = None
) -> list[str]:
    """Predict the library's gaits without selection bias, in place: a gait the BILP chose
    (``source`` BILP: R, T1, and with a broken limb T2..TN) gets :func:`debias`'s mean and
    variance, its in-sample mean kept in ``in_sample``; a gait derived by rotating T1's limb
    bits was not selected on its own edges (its in-sample bias is measured near zero, and
    one-tour folds would only add their noise): its mean stays, with the variance of a
    mean of ``trials`` cycles. With ``boot`` (:func:`agents.gaits.selection_bootstrap.
    bootstrap_optimism`) the optimism taken off is the bootstrap's, which sees the
    selection's optimism when every fold picks the same cycle; the folds' is reported beside
    it. Returns one line per gait saying what it did."""
    lines = []
    for label in result.labels:
        g = result.by_label(label)
        base_var = np.diagonal(np.asarray(g.cov, dtype=float)) / max(trials, 1)
        h = held.get(label)
        b = (boot or {}).get(label)
        if g.source != "BILP" or h is None or not (h.folds or (b is not None and b.folds)):
            g.predicted_var = base_var
            why = "derived by symmetry" if g.source != "BILP" else "no held-out tour"
            lines.append(f"{label}: in-sample prediction kept ({why})")
            continue
        used = b if b is not None and b.folds else h
        g.in_sample = np.array(g.mean, dtype=float)
        g.mean, g.predicted_var = debias(g.mean, g.cov, used, trials)
        g.prediction = (
            "the primitives' means less the selection's optimism, "
            + (f"bootstrapped over {b.folds} replays of the selection" if used is b
               else f"cross-validated over {h.folds} tours")
        )  # fmt: skip
        o = h.optimism
        line = (
            f"{label}: optimism of the selection ({o[0] * 100:+.2f}, {o[1] * 100:+.2f}) cm, "
            f"{math.degrees(o[2]):+.1f} deg a cycle over {h.folds} folds "
            f"({h.changed} chose other states)"
        )
        if used is b:
            o = b.optimism
            line += (
                f"; bootstrapped ({o[0] * 100:+.2f}, {o[1] * 100:+.2f}) cm, "
                f"{math.degrees(o[2]):+.1f} deg over {b.folds} replays ({b.changed} chose "
                f"other states): taken off"
            )
        lines.append(line)
    return lines
