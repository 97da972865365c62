"""SE(2) poses and se(2) twists.

A pose ``g = (x, y, theta)`` is a planar rigid transform: metres and radians, theta
counter-clockwise from +x and wrapped to (-pi, pi]. A twist ``xi = (v_x, v_y, omega)`` is an
element of the Lie algebra se(2) in body coordinates; the paper writes a gait's per-cycle
motion as ``g = exp(xi * Q)`` with Q its period, so ``xi = log(g) / Q``.

Every function accepts a single pose of shape (3,) or a stack of shape (..., 3) and returns
NumPy arrays of the same leading shape. No function here knows about messages or the bus.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "wrap",
    "compose",
    "inverse",
    "between",
    "transform_points",
    "exp",
    "log",
    "to_matrix",
    "from_matrix",
    "identity",
]

# Below this |theta| the closed forms lose precision; their Taylor series are used instead.
_SMALL = 1e-6


def wrap(theta):
    """Wrap an angle (or array of angles) to (-pi, pi]."""
    t = np.asarray(theta, dtype=float)
    w = np.mod(t + math.pi, 2.0 * math.pi) - math.pi
    # np.mod maps +pi to -pi; the convention here keeps +pi and excludes -pi.
    w = np.where(w <= -math.pi, w + 2.0 * math.pi, w)
    if np.ndim(w) == 0:
        return float(w)
    return w


def identity() -> np.ndarray:
    """The identity pose (0, 0, 0)."""
    return np.zeros(3)


def _as_pose(g) -> np.ndarray:
    a = np.asarray(g, dtype=float)
    if a.shape[-1:] != (3,):
        raise ValueError(f"a pose has 3 components (x, y, theta), got shape {a.shape}")
    return a


def compose(a, b) -> np.ndarray:
    """Group product ``a * b``: pose ``b`` expressed in frame ``a``, mapped to the world."""
    a = _as_pose(a)
    b = _as_pose(b)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    y = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    return np.stack([x, y, wrap(a[..., 2] + b[..., 2])], axis=-1)


def inverse(g) -> np.ndarray:
    """Group inverse ``g^-1`` such that ``compose(g, inverse(g))`` is the identity."""
    g = _as_pose(g)
    c, s = np.cos(g[..., 2]), np.sin(g[..., 2])
    x = -(c * g[..., 0] + s * g[..., 1])
    y = -(-s * g[..., 0] + c * g[..., 1])
    return np.stack([x, y, wrap(-g[..., 2])], axis=-1)


def between(a, b) -> np.ndarray:
    """Relative pose ``a^-1 * b``: where ``b`` lies in the body frame of ``a``."""
    return compose(inverse(a), b)


def transform_points(g, points) -> np.ndarray:
    """Map body-frame points of shape (N, 2) into the frame that ``g`` is expressed in."""
    g = _as_pose(g)
    p = np.asarray(points, dtype=float)
    if p.shape[-1:] != (2,):
        raise ValueError(f"points have 2 components (x, y), got shape {p.shape}")
    c, s = math.cos(float(g[2])), math.sin(float(g[2]))
    rot = np.array([[c, -s], [s, c]])
    return p @ rot.T + g[:2]


def _v_coefficients(theta):
    """A = sin(t)/t and B = (1 - cos(t))/t, the entries of SE(2)'s left Jacobian V."""
    t = np.asarray(theta, dtype=float)
    small = np.abs(t) < _SMALL
    safe = np.where(small, 1.0, t)
    a = np.where(small, 1.0 - t * t / 6.0, np.sin(safe) / safe)
    b = np.where(small, t / 2.0 - t**3 / 24.0, (1.0 - np.cos(safe)) / safe)
    return a, b


def exp(xi) -> np.ndarray:
    """Exponential map se(2) -> SE(2), exact: ``exp((v_x, v_y, omega))``.

    Follows the constant twist for unit time, so ``exp(xi * n * Q)`` is the pose after n
    periods of a gait with twist xi and period Q.
    """
    xi = _as_pose(xi)
    a, b = _v_coefficients(xi[..., 2])
    vx, vy = xi[..., 0], xi[..., 1]
    x = a * vx - b * vy
    y = b * vx + a * vy
    return np.stack([x, y, wrap(xi[..., 2])], axis=-1)


def log(g) -> np.ndarray:
    """Logarithm SE(2) -> se(2), the inverse of :func:`exp` for |theta| < pi.

    At theta = pi the twist with omega = +pi is returned (the principal branch).
    """
    g = _as_pose(g)
    t = wrap(g[..., 2])
    half = np.asarray(t, dtype=float) / 2.0
    small = np.abs(half) < _SMALL
    safe = np.where(small, 1.0, half)
    # V^-1 = [[h cot h, h], [-h, h cot h]] with h = theta / 2.
    hcot = np.where(small, 1.0 - half * half / 3.0, safe * np.cos(safe) / np.sin(safe))
    x, y = g[..., 0], g[..., 1]
    vx = hcot * x + half * y
    vy = -half * x + hcot * y
    return np.stack([vx, vy, np.asarray(t, dtype=float)], axis=-1)


def to_matrix(g) -> np.ndarray:
    """Homogeneous 3x3 matrix of a pose."""
    x, y, t = (float(v) for v in _as_pose(g))
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


def from_matrix(m) -> np.ndarray:
    """Pose of a homogeneous 3x3 (or 2x3) rigid transform matrix."""
    m = np.asarray(m, dtype=float)
    return np.array([m[0, 2], m[1, 2], math.atan2(m[1, 0], m[0, 0])])
