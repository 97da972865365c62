"""Arun's least-squares rigid fit in the plane (paper, Sec. "Localization", [arun1987least]).

Given body-frame marker positions ``p_i`` and measured world positions ``p'_i`` related by
``p'_i = R p_i + t + n_i``, the least-squares ``R, t`` come from the SVD of the cross
covariance ``H = sum (p_i - p_c)(p'_i - p'_c)^T = U Lambda V^T``: ``R = V U^T``, and when
``det(R) = -1`` (a reflection, e.g. nearly collinear or noisy points) the last column of V
is negated so that R is a proper rotation. Then ``t = p'_c - R p_c``.

In the plane this solution has a closed form: the proper rotation ``R(theta)`` that
minimises ``sum |q'_i - R q_i|^2`` (``q = p - p_c``, ``q' = p' - p'_c``) maximises
``trace(R H) = cos(theta) (H_00 + H_11) + sin(theta) (H_01 - H_10)``, so
``theta = atan2(H_01 - H_10, H_00 + H_11)``: the same rotation as ``V U^T`` with the
reflection fix (a test checks the two agree). :func:`planar_fit` computes it with plain
floats, for the localizer's per-frame fits of two to four markers, where numpy's per-call
overhead would cost more than the arithmetic; :func:`rigid_fit` is the SVD form.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["rigid_fit", "RigidFit", "planar_fit", "PlanarFit"]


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


class PlanarFit:
    """Result of :func:`planar_fit`: ``theta``, ``tx``, ``ty`` (pose of the body frame),
    per-point ``residuals`` (m, a list) and their ``rms``."""

    __slots__ = ("theta", "tx", "ty", "residuals", "rms", "c", "s")

    def __init__(self, theta: float, tx: float, ty: float, residuals: list[float]):
        self.theta = theta
        self.tx = tx
        self.ty = ty
        self.c = math.cos(theta)
        self.s = math.sin(theta)
        self.residuals = residuals
        n = len(residuals)
        self.rms = math.sqrt(sum(r * r for r in residuals) / n) if n else 0.0

    def apply(self, x: float, y: float) -> tuple[float, float]:
        """The world position of body point (x, y)."""
        return self.c * x - self.s * y + self.tx, self.s * x + self.c * y + self.ty


def planar_fit(body, world) -> PlanarFit:
    """Arun's least-squares SE(2) fit in closed form (see the module doc), on sequences of
    (x, y) pairs of plain floats: ``body`` onto ``world``, n >= 2 pairs."""
    n = len(body)
    bx = sum(p[0] for p in body) / n
    by = sum(p[1] for p in body) / n
    wx = sum(q[0] for q in world) / n
    wy = sum(q[1] for q in world) / n
    dot = cross = 0.0
    for (px, py), (qx, qy) in zip(body, world, strict=True):
        px -= bx
        py -= by
        qx -= wx
        qy -= wy
        dot += px * qx + py * qy  # H_00 + H_11
        cross += px * qy - py * qx  # H_01 - H_10
    theta = math.atan2(cross, dot)
    c, s = math.cos(theta), math.sin(theta)
    tx = wx - (c * bx - s * by)
    ty = wy - (s * bx + c * by)
    res = [
        math.hypot(c * px - s * py + tx - qx, s * px + c * py + ty - qy)
        for (px, py), (qx, qy) in zip(body, world, strict=True)
    ]
    return PlanarFit(theta, tx, ty, res)
