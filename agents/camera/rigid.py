"""Arun's least-squares rigid fit in the plane (paper, Sec. "Localization", [arun1987least]).

Given body-frame marker positions ``p_i`` and measured world positions ``p'_i`` related by
``p'_i = R p_i + t + n_i``, the least-squares ``R, t`` come from the SVD of the cross
covariance ``H = sum (p_i - p_c)(p'_i - p'_c)^T = U Lambda V^T``: ``R = V U^T``, and when
``det(R) = -1`` (a reflection, e.g. nearly collinear or noisy points) the last column of V
is negated so that R is a proper rotation. Then ``t = p'_c - R p_c``.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["rigid_fit", "RigidFit"]


class RigidFit:
    """Result of :func:`rigid_fit`: ``theta`` and ``t`` (pose of the body frame), the
    per-point residuals (m) and their RMS."""

    __slots__ = ("theta", "t", "residuals", "rms", "R")

    def __init__(self, R: np.ndarray, t: np.ndarray, residuals: np.ndarray):
        self.R = R
        self.t = t
        self.theta = math.atan2(R[1, 0], R[0, 0])
        self.residuals = residuals
        self.rms = float(math.sqrt(float(np.mean(residuals**2)))) if len(residuals) else 0.0


def rigid_fit(body: np.ndarray, world: np.ndarray) -> RigidFit:
    """Least-squares SE(2) transform taking ``body`` (n, 2) onto ``world`` (n, 2), n >= 2."""
    p = np.asarray(body, dtype=float)
    q = np.asarray(world, dtype=float)
    pc = p.mean(axis=0)
    qc = q.mean(axis=0)
    Hm = (p - pc).T @ (q - qc)
    U, _, Vt = np.linalg.svd(Hm)
    R = Vt.T @ U.T
    if np.linalg.det(R) < 0:  # reflection: flip the axis of the smallest singular value
        V = Vt.T.copy()
        V[:, 1] = -V[:, 1]
        R = V @ U.T
    t = qc - R @ pc
    res = np.linalg.norm(p @ R.T + t - q, axis=1)
    return RigidFit(R, t, res)
