"""The run-length recursion of :class:`agents.planner.surface_filter.SurfaceFilter`:
Bayesian online change-point detection (Adams and MacKay 2007) over labelled segments,
each segment's gait models tracked by a Kalman random walk.

A hypothesis ``(r, s)``: the current segment began ``r`` cycles ago on surface ``s``. Inside
a segment every gait ``g`` of ``s`` has a mean ``m`` and its uncertainty ``P``, started at
the library's model ``(mu_sg, P0)`` when the segment began and updated by each cycle of ``g``
in it:

    predict   P- = P + Q_sg                       (the model drifts, per cycle of g)
    evidence  x ~ N(m, P- + R_sg + F)             (R the cycle noise, F the floor)
    update    K = P- (P- + R + F)^-1,  m += K (x - m),  P = (I - K) P-

Per cycle, with hazard ``h`` and ``q`` the prior of a new segment's surface (the map's):

    growth  w'(r+1, s) = w(r, s) (1 - h) N(x; m_rs, P-_rs + R_s + F)
    change  w'(0, s')  = h q(s') N(x; mu_s', P0_s' + R_s' + F)

normalised. The surface posterior is ``sum_r w(r, s)``. Run lengths past ``max_run`` are
merged into the last slot (its models are the older ones: a long segment has forgotten its
start anyway through ``Q``). With ``Q = 0`` and ``P0 = 0`` the models never move: the
fixed-model filter (an HMM whose transition is ``(1-h) I + h q``), kept as the baseline.
"""

from __future__ import annotations

import numpy as np

__all__ = ["RunLengths"]


class RunLengths:
    """The hypotheses' weights ``w`` (H, S), means ``m`` (H, S, G, 3) and uncertainties
    ``P`` (H, S, G, 3, 3); ``mean0``/``P0``/``noise``/``drift`` per (S, G); ``known`` (S, G)
    whether surface s has a model of gait g."""

    def __init__(self, mean0, p0, noise, drift, known, max_run: int):
        self.mean0 = np.asarray(mean0, float)
        self.p0 = np.asarray(p0, float)
        self.noise = np.asarray(noise, float)
        self.drift = np.asarray(drift, float)
        self.known = np.asarray(known, bool)
        self.h = int(max_run) + 1
        s, g = self.known.shape
        self.w = np.zeros((self.h, s))
        self.m = np.zeros((self.h, s, g, 3))
        self.P = np.zeros((self.h, s, g, 3, 3))
        self.fresh_ll = np.full(s, np.nan)

    def reset(self, p: np.ndarray) -> None:
        """One fresh segment per surface, weighted ``p``."""
        self.w[:] = 0.0
        self.w[0] = p
        self.m[:] = self.mean0[None]
        self.P[:] = self.p0[None]

    def surface_probabilities(self) -> np.ndarray:
        return self.w.sum(axis=0)

    def map_run_length(self) -> int:
        """The most probable run length (cycles since the segment began)."""
        return int(np.argmax(self.w.sum(axis=1)))

    def update(
        self, g: int, x: np.ndarray, hazard: float, q: np.ndarray, scale: float = 1.0
    ) -> np.ndarray:
        """One cycle of gait index ``g`` that moved by ``x``, every model's cycle noise
        ``R + F`` times ``scale`` (the noise the filter measures, ``surface_filter``);
        returns the predictive log-likelihood of each surface's growing hypotheses (H, S),
        NaN where unknown. The cycle's log-likelihood under each surface's library model (a
        new segment's) is left in ``fresh_ll`` (S,), NaN where unknown."""
        known = self.known[:, g]
        R = self.noise[None, :, g] * float(scale)
        # the growing hypotheses: predict, evidence, update (batched over H x S)
        m, P = self.m[:, :, g], self.P[:, :, g] + self.drift[None, :, g]
        ll, m2, P2 = _kalman(m, P, R, x)
        # the new segment of each surface: its model starts at the library's
        ll0, m0, P0 = _kalman(self.mean0[None, :, g], self.p0[None, :, g], R, x)
        self.fresh_ll = np.where(known, ll0[0], np.nan)
        ll, ll0 = _fill_unknown(ll, known), _fill_unknown(ll0, known)
        c = max(np.nanmax(ll[self.w > 0]) if (self.w > 0).any() else -np.inf, ll0.max())
        grow = self.w * (1.0 - hazard) * np.exp(ll - c)
        new = hazard * q * self.w.sum() * np.exp(ll0[0] - c)
        self._shift(grow, new, g, m2, P2, m0[0], P0[0], known)
        total = self.w.sum()
        if not total > 0 or not np.isfinite(total):  # every hypothesis underflowed
            self.reset(q)
        else:
            self.w /= total
        return ll

    def drift_only(self, hazard: float, q: np.ndarray) -> None:
        """A cycle no surface has evidence from (an unknown gait): segments may still end."""
        grow = self.w * (1.0 - hazard)
        new = hazard * q * self.w.sum()
        self._shift(grow, new, None, None, None, None, None, None)
        self.w /= self.w.sum()

    def _shift(self, grow, new, g, m2, P2, m0, P0, known) -> None:
        last = grow[-1] + grow[-2]  # merged: run lengths past max_run stay in the last slot
        if g is not None:
            upd = known[None, :, None]
            self.m[:, :, g] = np.where(upd, m2, self.m[:, :, g])
            self.P[:, :, g] = np.where(upd[..., None], P2, self.P[:, :, g])
        self.w[1:] = grow[:-1]
        self.w[-1] = last
        self.m[1:] = self.m[:-1].copy()
        self.P[1:] = self.P[:-1].copy()
        self.w[0] = new
        self.m[0] = self.mean0
        self.P[0] = self.p0
        if g is not None:
            self.m[0, :, g] = np.where(known[:, None], m0, self.mean0[:, g])
            self.P[0, :, g] = np.where(known[:, None, None], P0, self.p0[:, g])


def _kalman(m, P, R, x):
    """Predictive log-likelihood of ``x`` under N(m, P + R) and the updated (m, P), batched
    over the leading axes; the heading's innovation is wrapped."""
    S = P + R
    d = x - m
    d[..., 2] = np.remainder(d[..., 2] + np.pi, 2 * np.pi) - np.pi
    Sinv, det = _inv3(S)
    maha = np.einsum("...i,...ij,...j->...", d, Sinv, d)
    ll = -0.5 * (maha + np.log(det) + 3 * np.log(2 * np.pi))
    K = P @ Sinv
    m2 = m + np.einsum("...ij,...j->...i", K, d)
    P2 = P - K @ P
    P2 = 0.5 * (P2 + np.swapaxes(P2, -1, -2))
    return ll, m2, P2


def _inv3(S):
    """Inverse and determinant of symmetric positive definite 3x3 matrices (batched): the
    cofactors in closed form, several times faster than ``np.linalg.inv`` + ``slogdet`` on
    the few hundred small matrices of one update."""
    a, b, c = S[..., 0, 0], S[..., 0, 1], S[..., 0, 2]
    e, f, i = S[..., 1, 1], S[..., 1, 2], S[..., 2, 2]
    A = e * i - f * f
    B = c * f - b * i
    C = b * f - c * e
    det = a * A + b * B + c * C
    E = a * i - c * c
    F = b * c - a * f
    I_ = a * e - b * b
    inv = np.stack([np.stack([A, B, C], -1), np.stack([B, E, F], -1), np.stack([C, F, I_], -1)], -2)
    return inv / det[..., None, None], det


def _fill_unknown(ll: np.ndarray, known: np.ndarray) -> np.ndarray:
    """A surface with no model of the gait: as likely as the others on average (no
    evidence for or against it), not as the worst, which would favour a library holding it."""
    if known.all():
        return ll
    fill = ll[..., known].mean(axis=-1, keepdims=True)
    return np.where(known, ll, fill)
