"""What the surface filter measures of its own inputs (:mod:`agents.planner.surface_filter`):
the scale of every model's cycle noise (:class:`NoiseScale`) and how far the map's surface
is to be believed under the robot (:class:`MapTrust`). Both are plain recursions over the
cycles the filter uses, kept apart from the filter's change-point recursion."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["MapTrust", "NoiseScale"]


class NoiseScale:
    """The scale ``lambda`` of every model's cycle noise, measured: the variance ratio of
    the cycle-to-cycle differences of each gait against what the models say of them.

    Two cycles of gait ``g``, two of its cycles apart, on a surface whose model holds noise
    ``R + F`` and drift ``Q`` differ by ``d = x_c - x_(c-2)`` with ``E[d d^T] = 2 lambda (R
    + F) + 2 Q`` (the variogram at lag 2, as :mod:`agents.planner.surface_drift` fits it).
    Not lag 1: two cycles in a row share the pose between them, whose error enters them
    with opposite signs and would count three times where a cycle holds it twice. So
    ``u = lambda d^T (2 lambda (R + F) + 2 Q)^-1 d / 3`` has mean ``lambda`` at the true
    ratio (its fixed point). The difference needs no model of the mean: neither the drift nor a
    model that is a little off (a library characterized elsewhere) is counted as noise, and
    the tracked models, which follow part of the noise, do not hide it. The model is the
    most probable surface's, the same ``lambda`` then scales every surface's models, so it
    favours none. ``lambda`` is the mean of ``u`` over the last cycles (forgetting ``1 -
    1/cycles``) with ``prior`` cycles at 1: the inverse-gamma posterior mean of a variance
    ratio with that many pseudo-cycles, ``(prior + sum u) / (prior + n)``. ``u`` is capped
    at 4 lambda (a chi-square with 3 degrees of freedom passes 12 once in 140): the one
    difference that straddles a change of floor that went unseen, or a slip, moves it
    little; the differences are taken between cycles on the same most probable surface only
    (the robot that walks along a patch's edge crosses it again and again, and the cycles on
    either side differ by the surfaces, not by noise). Held in
    ``[1, scale_max]``: the library's noise is the least the filter assumes (as before)."""

    def __init__(self, cycles: float, prior: float, high: float, free: float = 0.0):
        self.rho, self.prior, self.high, self.free = 1.0 - 1.0 / cycles, prior, high, free
        self.reset()

    def reset(self) -> None:
        self.n = 0.0
        self.total = 0.0
        self.measured = 1.0
        self.value = 1.0
        self.last: dict[int, list[np.ndarray]] = {}
        self.where: dict[int, int] = {}

    def update(
        self, g: int, x: np.ndarray, surface: int, noise: np.ndarray, drift: np.ndarray
    ) -> float:
        """One used cycle of gait index ``g`` that moved by ``x``; ``noise`` (``R + F``) and
        ``drift`` (``Q``) of the model of it on ``surface``, the most probable one."""
        seen = self.last.get(g)
        if seen is None or self.where.get(g) != surface:
            seen = self.last[g] = []  # another surface: its cycles are no noise of this one
            self.where[g] = surface
        seen.append(x)
        if len(seen) < 3:
            return self.value
        d = x - seen.pop(0)
        d[2] = math.remainder(d[2], 2 * math.pi)
        lam = self.measured
        c = 2.0 * (lam * noise + drift)
        u = min(lam * float(d @ np.linalg.solve(c, d)) / 3.0, 4.0 * lam)
        self.n = self.rho * self.n + 1.0
        self.total = self.rho * self.total + u
        lam = (self.prior + self.total) / (self.prior + self.n)
        self.measured = float(min(max(lam, 1.0), self.high))
        self.value = self.measured if self.measured > self.free else 1.0
        return self.value


class MapTrust:
    """How far the map's surface is to be believed: the probability that the map is right
    under the robot, from 1, measured on the cycles.

    A cycle agrees with the map by ``a = min(1, L_map / max_s L_s)``, the likelihood of the
    map's surface's library model (a new segment's, ``N(mu_s, P0_s + lambda (R_s + F))``:
    the tracked models of a long segment have learnt the floor under them, whatever their
    label) against the best surface's (1 when the map's surface explains the cycle
    as well as any, which is also the case where two surfaces cannot be told apart: no
    evidence against the map). The reliability is the mean of ``a`` over the last cycles
    (forgetting ``1 - 1/cycles``) with ``prior`` cycles at 1, the Beta posterior mean of a
    map right with prior ``Beta(prior, 0)`` and fractional counts. Where the map is wrong
    (a floor other than the map says) the cycles fit the map's surface worse, and the
    map's pull on a new segment's surface (``map_weight``, which would have the new
    segment be the map's surface) fades, so the surface the motion says is not held back
    by ``log 1/q`` nats; where the map is right it stays 1 (the filter before)."""

    def __init__(self, cycles: float, prior: float):
        self.rho, self.prior = 1.0 - 1.0 / cycles, prior
        self.reset()

    def reset(self) -> None:
        self.n = 0.0
        self.agree = 0.0
        self.value = 1.0

    def update(self, ll: np.ndarray, surfaces: list[str], prior) -> float:
        """One used cycle with the map's surface ``prior`` (a name; else no update)."""
        if not isinstance(prior, str) or prior not in surfaces or not np.isfinite(ll).any():
            return self.value
        own = ll[surfaces.index(prior)]
        a = 1.0 if not np.isfinite(own) else math.exp(min(0.0, own - np.nanmax(ll)))
        self.n = self.rho * self.n + 1.0
        self.agree = self.rho * self.agree + a
        self.value = (self.prior + self.agree) / (self.prior + self.n)
        return self.value
