"""Learning the edge weights from trials: per edge mean, covariance (ddof 1) and count.

Paper, Sec. "Gait Synthesis": each edge e of the state digraph gets the weight
``w_e = N(mu_e, Sigma_e)`` from its samples over the Euler-tour trials (the paper: five).
A trial is one tour (one recording of it, or its pieces over a resumed run); its samples
form a (240, 3) array, NaN where the trial has no trusted sample of the edge.

A trial that disagrees with the others (a shifted alignment, a different robot, a damaged
run: the reference README's trial 3 correlates 0.1-0.4 with the others, against 0.86-0.94
among the others) is found by :func:`agents.gaits.outliers.trial_agreement` (with three
trials or more) and left out unless ``keep_all``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from agents.gaits.outliers import AGREEMENT_THRESHOLD, trial_agreement
from agents.gaits.segment import Sample
from common.primitives import (
    N_EDGES,
    Primitives,
    PrimitivesError,
    edge_label,
    states_of_edges,
)

__all__ = [
    "LearnError",
    "Trial",
    "trials_from_samples",
    "learn",
    "MIN_AGREEMENT",
]

MIN_AGREEMENT = AGREEMENT_THRESHOLD


class LearnError(ValueError):
    """Inputs that cannot be learned from; the text names what is wrong."""


@dataclass
class Trial:
    """One trial: ``samples`` (m, 3) SI body-frame motions (m = N_s (N_s - 1): 240 for the
    paper's robot, 56 for the three-limb one), NaN = no (trusted) sample; ``source`` names
    it; ``notes`` say what happened (untrusted edges, repeats)."""

    source: str
    samples: np.ndarray
    notes: list[str] = field(default_factory=list)
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        s = np.asarray(self.samples, dtype=float)
        ok = s.ndim == 2 and s.shape[1] == 3
        if ok:
            try:
                states_of_edges(s.shape[0])
            except PrimitivesError:
                ok = False
        if not ok:
            raise LearnError(
                f"trial {self.source}: samples must be (240, 3) (or (m, 3), m = N_s (N_s - 1), "
                f"for another robot: 56 for three limbs), got {s.shape}"
            )
        half = np.isfinite(s).any(axis=1) & ~np.isfinite(s).all(axis=1)
        if half.any():
            raise LearnError(
                f"trial {self.source}: edge label {int(np.flatnonzero(half)[0]) + 1} has a "
                f"partly missing sample (NaN in some of dx, dy, dtheta)"
            )
        self.samples = s

    @property
    def n_edges(self) -> int:
        return int(np.isfinite(self.samples).all(axis=1).sum())


def trials_from_samples(
    samples: Sequence[Sample], source: str = "", n_states: int = 16
) -> list[Trial]:
    """Group samples by trial into (m, 3) arrays (m = N_s (N_s - 1): 240 for 16 states); a
    repeated edge in a trial keeps its first sample (a tour has each edge once; the repeats
    are counted in the notes)."""
    by: dict[str, Trial] = {}
    repeats: dict[str, int] = {}
    for s in samples:
        if not all(np.isfinite(s.motion)):
            raise LearnError(f"{s.trial}: transition {s.i} -> {s.j} has a non-finite motion")
        t = by.get(s.trial)
        if t is None:
            name = f"{source}:{s.trial}" if source else s.trial
            m = N_EDGES if n_states == 16 else n_states * (n_states - 1)
            t = by[s.trial] = Trial(name, np.full((m, 3), np.nan))
        e = edge_label(s.i, s.j, n_states) - 1
        if np.isfinite(t.samples[e, 0]):
            repeats[s.trial] = repeats.get(s.trial, 0) + 1
            continue
        t.samples[e] = s.motion
    for k, n in repeats.items():
        by[k].notes.append(f"{n} repeated transition(s) ignored (first sample kept)")
    return list(by.values())


def learn(
    trials: Sequence[Trial],
    *,
    keep_all: bool = False,
    min_agreement: float = MIN_AGREEMENT,
    provenance: dict | None = None,
    robot: str = "terresoro4",
    surface: str = "",
) -> Primitives:
    """The primitives table of ``trials`` (module doc): disagreeing trials are reported in
    ``trials`` with ``used: false`` and the reason, and left out unless ``keep_all``.
    ``robot`` and ``surface`` name whose motion on what floor the table holds."""
    if not trials:
        raise LearnError("no trials to learn from")
    sizes = {t.samples.shape[0] for t in trials}
    if len(sizes) > 1:
        raise LearnError(f"trials of different robots (edges per trial: {sorted(sizes)})")
    for t in trials:
        if t.n_edges == 0:
            raise LearnError(f"trial {t.source} has no usable transition")
    scores: list = [None] * len(trials)
    if len(trials) >= 3:
        scores = [float(v) for v in trial_agreement(np.stack([t.samples for t in trials]))]
    report, used = [], []
    for t, score in zip(trials, scores, strict=True):
        reason = ""
        if score is not None and score < min_agreement:
            reason = (
                f"disagrees with the other trials (median correlation {score:.2f} < "
                f"{min_agreement:g})" + ("; kept (--keep-all)" if keep_all else "; left out")
            )
        use = keep_all or not reason
        entry = {"source": t.source, "used": use, "reason": reason, "edges": t.n_edges}
        if score is not None:
            entry["agreement"] = round(score, 3)
        if t.notes:
            entry["notes"] = list(t.notes)
        entry.update(t.info)
        report.append(entry)
        if use:
            used.append(t.samples)
    if not used:
        raise LearnError("every trial disagrees with the others: nothing left to learn from")
    try:
        prim = Primitives.from_samples(
            np.stack(used), report, dict(provenance or {}), robot=robot, surface=surface
        )
    except PrimitivesError as e:
        raise LearnError(str(e)) from None
    prim.all_samples = np.stack([t.samples for t in trials])
    return prim
