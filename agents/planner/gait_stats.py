"""Running statistics of the gaits' measured cycles, and a library updated with them.

The paper measures each gait once, offline (120 cycles, Sec. "Gait Library"); the robot and
the floor then change. :class:`GaitStats` keeps, per gait, the running mean and covariance
(Welford's algorithm) of the measured per-cycle motion ``between(g_start, g_end)`` (dx, dy,
dtheta in the body frame of the cycle's start, the library's own coordinates), and
:meth:`GaitStats.library` blends them with the library's figures, each library gait counting
as ``prior_cycles`` cycles:

    mu = (n0 mu_lib + n mu_meas) / (n0 + n)
    Sigma = (n0 Sigma_lib + (n - 1) (S_meas - 2 R)) / (n0 + n - 1)

where ``R`` is the covariance of one pose measurement: the difference of two measured poses
carries it twice, so it is taken out (the result is kept positive semi-definite).

With a library per surface (issue 22) the statistics are kept per gait and surface, under
the key ``gait@surface`` (:func:`surface_key`): :meth:`GaitStats.library` with ``surface``
blends those of that surface into that surface's library, and :meth:`GaitStats.by_surface`
reports them per surface.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from common.gaits import GaitLibrary

__all__ = ["GaitStats", "surface_key"]


def surface_key(gait: str, surface: str) -> str:
    """The statistics key of ``gait`` measured on ``surface`` (``""``: the one library's,
    the gait's name alone)."""
    return f"{gait}@{surface}" if surface else gait


@dataclasses.dataclass
class _Running:
    n: int = 0
    mean: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    m2: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((3, 3)))

    def add(self, x: np.ndarray) -> None:
        self.n += 1
        d = x - self.mean
        self.mean = self.mean + d / self.n
        self.m2 = self.m2 + np.outer(d, x - self.mean)

    @property
    def cov(self) -> np.ndarray:
        if self.n < 2:
            return np.zeros((3, 3))
        c = self.m2 / (self.n - 1)
        return 0.5 * (c + c.T)


class GaitStats:
    """Per-gait running mean and covariance of measured cycles (see the module doc)."""

    def __init__(self, measurement_cov=None):
        self.r = np.zeros((3, 3)) if measurement_cov is None else np.asarray(measurement_cov)
        self._by_gait: dict[str, _Running] = {}

    def add(self, gait: str, delta) -> None:
        """One measured cycle of ``gait``: its motion (dx, dy, dtheta) in its start's frame."""
        x = np.asarray(delta, dtype=float)
        if x.shape != (3,) or not np.all(np.isfinite(x)):
            return
        self._by_gait.setdefault(gait, _Running()).add(x)

    def cycles(self, gait: str) -> int:
        r = self._by_gait.get(gait)
        return r.n if r else 0

    def mean(self, gait: str) -> np.ndarray:
        return self._by_gait[gait].mean.copy()

    def covariance(self, gait: str) -> np.ndarray:
        """Sample covariance less twice the measurement covariance (PSD)."""
        c = self._by_gait[gait].cov - 2.0 * self.r
        w, v = np.linalg.eigh(0.5 * (c + c.T))
        return (v * np.clip(w, 0.0, None)) @ v.T

    def report(self) -> dict[str, dict]:
        """Plain data per gait: cycles measured, mean (m, m, rad) and standard deviations."""
        out = {}
        for name, r in sorted(self._by_gait.items()):
            out[name] = {
                "cycles": r.n,
                "mean": [round(float(v), 6) for v in r.mean],
                "std": [round(float(v), 6) for v in np.sqrt(np.diag(self.covariance(name)))],
            }
        return out

    def by_surface(self) -> dict[str, dict[str, dict]]:
        """:meth:`report` per surface: ``{surface: {gait: figures}}`` of the keys
        ``gait@surface`` (a key without a surface is under ``""``)."""
        out: dict[str, dict[str, dict]] = {}
        for key, figures in self.report().items():
            gait, _, surface = key.partition("@")
            out.setdefault(surface, {})[gait] = figures
        return out

    def library(self, library: GaitLibrary, prior_cycles: int, surface: str = "") -> GaitLibrary:
        """``library`` with every measured gait's mean and covariance blended in; with
        ``surface``, the gaits measured on that surface (keys ``gait@surface``)."""
        n0 = max(0, int(prior_cycles))
        out = library
        for g in library:
            key = surface_key(g.name, surface)
            n = self.cycles(key)
            if n < 2:
                continue
            mean = (n0 * g.mean + n * self.mean(key)) / (n0 + n)
            cov = (n0 * g.cov + (n - 1) * self.covariance(key)) / (n0 + n - 1)
            note = f"{g.note}; blended with {n} measured cycles".lstrip("; ")
            out = out.with_gait(
                dataclasses.replace(g, mean=mean, cov=0.5 * (cov + cov.T), note=note)
            )
        return out
