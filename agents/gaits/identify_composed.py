"""How wrong is a gait model composed from a surface's learned primitives, measured against
the same gait characterized on that surface; and the composed model widened by it.

Paper, Sec. "Gait Synthesis": a gait's cycle is predicted as the SE(2) product of its edges'
mean poses, with a first-order covariance ``Sigma`` (:func:`agents.gaits.prediction.
predict_gait`). The shipped three-limb library (``gaits/terresoro3.toml``) holds on each
surface the other surfaces' gaits (role ``other``) composed that way, and the surface
filter takes that ``Sigma`` as the spread of one cycle. On the real runs the composed mean
is off: the gait's cycles ``x_c`` (characterized, :mod:`agents.gaits.gait_cycles`) lie
from the composed mean ``mu`` by more than ``Sigma`` says. Per run

    NEES = mean_c (x_c - mu)^T Sigma^-1 (x_c - mu) / 3

(the normalized estimation error squared: 1 for a model whose covariance states its
error honestly; it counts the mean's error and the cycles' own noise, which is what the
filter's likelihood of one cycle needs). The widening is one scale ``k`` of the composed
covariance, ``Sigma' = k Sigma``, with ``k`` the mean NEES over the runs of gaits A and D on
the three surfaces (:data:`COMPOSED_SCALE`, measured by ``python
docs/make_surface_identification.py``): the moment-matched variance ratio. One scale for the
whole matrix, not per axis: it keeps the composed shape (the correlations, and a longer
gait's larger spread), and the six runs on one surface each (B, E, J, M, Q, T), not used for
``k``, measure nearly the same mean NEES (``docs/surfaces.md``). A scale below 1 is not
applied (a composed model is never made surer than its primitives say).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from agents.gaits.prediction import predict_gait
from common.primitives import Primitives

__all__ = [
    "COMPOSED_SCALE",
    "CompositionError",
    "composed_model",
    "composition_error",
    "composition_scale",
    "markdown_table",
]

# The mean NEES of the composed models of gaits A and D on the black mat, the carpet and
# the whiteboard (composition_scale over composition_error of the six runs; printed by
# docs/make_surface_identification.py, checked by tests/unit/test_identify_composed.py
# against the reference data). Rounded to a tenth so the shipped library does not change
# with the last digit of a refit.
COMPOSED_SCALE = 3.7


def composed_model(
    prim: Primitives, states, scale: float = COMPOSED_SCALE
) -> tuple[np.ndarray, np.ndarray]:
    """``(mean (3,), cov (3, 3))``: one cycle of ``states`` composed from ``prim``, its
    covariance symmetrized and multiplied by ``max(scale, 1)`` (``scale = 1``: the BILP's own
    prediction, as the library held it before the widening)."""
    if not (math.isfinite(scale) and scale > 0):
        raise ValueError(f"composed model: scale must be a number > 0, got {scale}")
    mean, cov = predict_gait(prim, states)
    return mean, max(float(scale), 1.0) * 0.5 * (cov + cov.T)


@dataclass
class CompositionError:
    """One gait run (characterized) against the gait composed from its surface's table
    (SI: m, m, rad per cycle)."""

    gait: str
    surface: str
    states: tuple[int, ...]
    measured: np.ndarray  # the cycles' mean
    measured_sd: np.ndarray  # the cycles' standard deviation (ddof 1)
    composed: np.ndarray  # the composed mean
    composed_sd: np.ndarray  # sqrt of the composed covariance's diagonal
    nees: float  # mean over the cycles of (x - mu)^T Sigma^-1 (x - mu) / 3

    @property
    def error(self) -> np.ndarray:
        """Composed minus characterized mean."""
        return self.composed - self.measured

    @property
    def error_in_spread(self) -> np.ndarray:
        """The error per axis in the characterized cycles' standard deviations."""
        return self.error / self.measured_sd

    def to_json(self) -> dict:
        """JSON-ready (SI)."""

        def f(v):
            return [float(a) for a in v]

        return {
            "gait": self.gait,
            "surface": self.surface,
            "states": list(self.states),
            "measured": f(self.measured),
            "measured_sd": f(self.measured_sd),
            "composed": f(self.composed),
            "composed_sd": f(self.composed_sd),
            "error": f(self.error),
            "error_in_spread": f(self.error_in_spread),
            "nees": self.nees,
        }


def composition_error(run, prim: Primitives) -> CompositionError:
    """``run`` (:class:`agents.gaits.gait_cycles.GaitCycles`) against its gait composed from
    ``prim`` (the table of the run's surface)."""
    mean, cov = predict_gait(prim, run.states)
    cov = 0.5 * (cov + cov.T)
    d = np.asarray(run.per_cycle, float) - mean
    d[:, 2] = np.remainder(d[:, 2] + math.pi, 2 * math.pi) - math.pi
    nees = float(np.mean(np.einsum("ci,ci->c", d, np.linalg.solve(cov, d.T).T))) / 3.0
    return CompositionError(
        run.gait,
        run.surface,
        tuple(run.states),
        np.asarray(run.mean, float),
        np.asarray(run.per_cycle, float).std(axis=0, ddof=1),
        mean,
        np.sqrt(np.clip(np.diag(cov), 0.0, None)),
        nees,
    )


def composition_scale(errors: list[CompositionError]) -> float:
    """The widening ``k``: the mean NEES of ``errors`` (module docstring), at least 1."""
    if not errors:
        raise ValueError("composition scale: no run given")
    return max(1.0, float(np.mean([e.nees for e in errors])))


def _v(v, unit=(1e3, 1e3, 1e3), fmt="{:.1f}") -> str:
    return " ".join(fmt.format(a * u) for a, u in zip(v, unit, strict=True))


def markdown_table(errors: list[CompositionError]) -> str:
    """One row per run: the characterized cycle (mean, sd), the composed mean's error, that
    error in the characterized sd and in the composed sd, the NEES (mm, mm, mrad)."""
    lines = [
        "| gait | surface | characterized (mm, mm, mrad) | sd | composed - characterized "
        "| error / sd | error / composed sd | NEES |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for e in errors:
        lines.append(
            f"| {e.gait} | {e.surface} | {_v(e.measured)} | {_v(e.measured_sd)} "
            f"| {_v(e.error)} | {_v(e.error_in_spread, (1, 1, 1))} "
            f"| {_v(e.error / e.composed_sd, (1, 1, 1))} | {e.nees:.2f} |"
        )
    return "\n".join(lines)
