"""Pose uncertainty along gait motions: first-order propagation on SE(2)'s Lie algebra.

The paper models each motion primitive, and so each gait cycle, as ``w ~ N(mu, Sigma)`` in
the body frame of the cycle's start (Sec. "Gait Synthesis"; the library keeps ``mu`` and
``Sigma`` of ``(dx, dy, dtheta)`` per cycle). Here a pose is ``g = g_bar * exp(eps)`` with
``eps ~ N(0, P)`` in the body frame of the mean pose ``g_bar`` (a right perturbation), and a
gait cycle is ``w = mu * exp(eta)``, ``eta ~ N(0, Sigma_eta)``; to first order
``Sigma_eta = M Sigma M^T`` with ``M = diag(R(mu_theta)^T, 1)``. One cycle then gives

    g_bar' = g_bar * mu,    P' = Ad(mu^-1) P Ad(mu^-1)^T + Sigma_eta,

with ``mu = exp(xi * Q)``, the lattice's own exponential. A fraction ``f`` of a cycle moves by
``exp(f xi Q)`` and adds ``f Sigma_eta``. The world-frame position covariance of ``g`` is
``R(theta) P_xy R(theta)^T``; the ellipse ``(p - p_bar)^T S^-1 (p - p_bar) <= k^2`` with
``k^2 = -2 ln(risk)`` (the chi-square quantile with 2 degrees of freedom) holds ``1 - risk``
of the positions.

No Zenoh and no planner state here: plain functions on NumPy arrays.
"""

from __future__ import annotations

import math

import numpy as np

from agents.planner.plan import step_libraries
from common import se2
from common.gaits import Gait

__all__ = [
    "adjoint",
    "cycle_noise",
    "ellipse_scale",
    "chi2_quantile",
    "pose_covariance",
    "propagate",
    "predict_covariance",
    "position_covariance",
    "largest_position_std",
    "mahalanobis2",
    "ellipse_points",
]


def ellipse_scale(risk: float) -> float:
    """k with P(|z| > k) = risk for a 2-D standard normal z: ``sqrt(-2 ln risk)``."""
    if not 0.0 < risk < 1.0:
        raise ValueError(f"planner risk must be in (0, 1), got {risk}")
    return math.sqrt(-2.0 * math.log(risk))


def chi2_quantile(p: float, dof: int) -> float:
    """The ``p`` quantile of the chi-square distribution with ``dof`` degrees of freedom."""
    from scipy.stats import chi2

    return float(chi2.ppf(p, dof))


def pose_covariance(std) -> np.ndarray:
    """Diagonal 3x3 covariance of a measured pose from ``[std_xy, std_theta]`` (m, rad) or
    three standard deviations."""
    s = [float(v) for v in std]
    if len(s) == 2:
        s = [s[0], s[0], s[1]]
    if len(s) != 3 or not all(math.isfinite(v) and v >= 0 for v in s):
        raise ValueError(f"planner pose_std must be 2 or 3 numbers >= 0 (m, rad), got {std!r}")
    return np.diag(np.square(s))


def adjoint(g) -> np.ndarray:
    """Ad_g of SE(2) for twists (v_x, v_y, omega): ``[[R, (y, -x)^T], [0, 1]]``, (..., 3, 3)."""
    g = np.asarray(g, dtype=float)
    c, s = np.cos(g[..., 2]), np.sin(g[..., 2])
    out = np.zeros(g.shape[:-1] + (3, 3))
    out[..., 0, 0] = c
    out[..., 0, 1] = -s
    out[..., 1, 0] = s
    out[..., 1, 1] = c
    out[..., 0, 2] = g[..., 1]
    out[..., 1, 2] = -g[..., 0]
    out[..., 2, 2] = 1.0
    return out


def cycle_noise(gait: Gait) -> np.ndarray:
    """Sigma_eta: the gait's per-cycle covariance as a right perturbation of its mean."""
    c, s = math.cos(gait.mean[2]), math.sin(gait.mean[2])
    m = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # diag(R(mu_theta)^T, 1)
    q = m @ gait.cov @ m.T
    return 0.5 * (q + q.T)


def propagate(p: np.ndarray, rel, q: np.ndarray) -> np.ndarray:
    """Covariance after moving by ``rel`` (mean motion, body frame) with added noise ``q``:
    ``Ad(rel^-1) P Ad(rel^-1)^T + q``; ``rel`` and ``q`` may be stacks (..., 3) / (..., 3, 3)."""
    a = adjoint(se2.inverse(rel))
    return a @ p @ np.swapaxes(a, -1, -2) + q


def along_gait(gait: Gait, cycles) -> tuple[np.ndarray, np.ndarray]:
    """For each (possibly fractional) cycle count s: the mean motion ``exp(s xi Q)`` and the
    covariance Q(s) it accumulates from a certain start (P = 0), (n, 3) and (n, 3, 3)."""
    s = np.asarray(cycles, dtype=float).ravel()
    rel = se2.exp(np.outer(s * gait.period, gait.twist))
    noise = cycle_noise(gait)
    n_max = int(math.floor(s.max())) if len(s) else 0
    full = np.zeros((n_max + 1, 3, 3))  # Q after whole cycles
    one = gait.displacement(1.0)
    for n in range(1, n_max + 1):
        full[n] = propagate(full[n - 1], one, noise)
    whole = np.floor(s).astype(int)
    frac = s - whole
    part = se2.exp(np.outer(frac * gait.period, gait.twist))
    q = propagate(full[whole], part, frac[:, None, None] * noise)
    return rel, q


def predict_covariance(p0, steps: list[tuple[str, int]], library, restarts=()) -> np.ndarray:
    """P after every cycle of ``steps`` from ``p0`` (body frame of each predicted pose):
    (1 + total cycles, 3, 3), aligned with :func:`agents.planner.plan.predict`. At the cycle
    indices in ``restarts`` P starts again from ``p0`` (a measured pose there). ``library``:
    one :class:`GaitLibrary`, or one per step (a plan across surfaces)."""
    p0 = np.asarray(p0, dtype=float)
    again = set(int(v) for v in restarts)
    p = p0
    out = [p]
    for (name, n), lib in zip(steps, step_libraries(library, steps), strict=True):
        gait = lib[name]
        noise = cycle_noise(gait)
        # Ad(mu^-1) once per step (what propagate computes every cycle: the same numbers).
        a = adjoint(se2.inverse(gait.displacement(1.0)))
        at = np.swapaxes(a, -1, -2)
        for _ in range(int(n)):
            if len(out) - 1 in again:
                p = p0
            p = a @ p @ at + noise
            out.append(p)
    return np.array(out)


def position_covariance(pose, p) -> np.ndarray:
    """World-frame 2x2 covariance of the position of ``pose * exp(eps)``, eps ~ N(0, p)."""
    pose = np.asarray(pose, dtype=float)
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    r = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    return r @ np.asarray(p)[..., :2, :2] @ np.swapaxes(r, -1, -2)


def largest_position_std(p) -> np.ndarray:
    """sqrt of the largest eigenvalue of the 2x2 position block (rotation-invariant): the
    radius of the circle around the 1-sigma ellipse."""
    p = np.asarray(p, dtype=float)
    a, b, c = p[..., 0, 0], p[..., 0, 1], p[..., 1, 1]
    lam = 0.5 * (a + c) + np.sqrt(np.maximum(0.25 * (a - c) ** 2 + b * b, 0.0))
    return np.sqrt(np.maximum(lam, 0.0))


def mahalanobis2(measured, predicted, p) -> float:
    """Squared Mahalanobis distance of ``measured`` from ``predicted * exp(eps)``,
    eps ~ N(0, p): ``e^T p^-1 e`` with ``e = log(predicted^-1 measured)`` (3 dof)."""
    e = se2.log(se2.between(np.asarray(predicted, float), np.asarray(measured, float)))
    p = np.asarray(p, dtype=float)
    # A degenerate direction (zero variance) gets a floor instead of dividing by zero.
    floor = 1e-12 + 1e-9 * float(np.trace(p))
    return float(e @ np.linalg.solve(p + floor * np.eye(3), e))


def ellipse_points(center, cov2, k: float, n: int = 36) -> np.ndarray:
    """(n, 2) points of the ellipse ``(p - c)^T cov2^-1 (p - c) = k^2``."""
    w, v = np.linalg.eigh(0.5 * (np.asarray(cov2) + np.asarray(cov2).T))
    t = np.linspace(0.0, 2.0 * math.pi, n, endpoint=True)
    unit = np.stack([np.cos(t), np.sin(t)], axis=1)
    return np.asarray(center)[:2] + k * (unit * np.sqrt(np.clip(w, 0.0, None))) @ v.T
