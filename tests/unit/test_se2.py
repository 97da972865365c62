"""SE(2) group and exponential map: property tests."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from common import se2

coord = st.floats(-10, 10, allow_nan=False)
angle = st.floats(-math.pi + 1e-9, math.pi, allow_nan=False)
pose = st.tuples(coord, coord, angle).map(np.array)
# Twists with |omega| < pi so that log(exp(xi)) is on the principal branch.
twist = st.tuples(coord, coord, st.floats(-3.1, 3.1, allow_nan=False)).map(np.array)
tiny = st.tuples(coord, coord, st.floats(-1e-7, 1e-7, allow_nan=False)).map(np.array)


def close(a, b, tol=1e-9):
    a, b = np.asarray(a), np.asarray(b)
    d = a - b
    d[..., 2] = se2.wrap(d[..., 2])
    return np.allclose(d, 0, atol=tol)


@settings(max_examples=300, deadline=None)
@given(pose)
def test_exp_log_roundtrip(g):
    assert close(se2.exp(se2.log(g)), g, 1e-8)


@settings(max_examples=300, deadline=None)
@given(twist)
def test_log_exp_roundtrip(xi):
    assert np.allclose(se2.log(se2.exp(xi)), xi, atol=1e-8)


@settings(max_examples=200, deadline=None)
@given(tiny)
def test_small_angle_limit_is_smooth(xi):
    # Near omega = 0 the series and the closed form must agree with pure translation.
    g = se2.exp(xi)
    assert np.allclose(g[:2], xi[:2], atol=1e-6 * (1 + np.abs(xi[:2]).max()))
    assert close(se2.exp(se2.log(g)), g, 1e-9)


@settings(max_examples=300, deadline=None)
@given(pose)
def test_inverse(g):
    assert close(se2.compose(g, se2.inverse(g)), se2.identity())
    assert close(se2.compose(se2.inverse(g), g), se2.identity())


@settings(max_examples=300, deadline=None)
@given(pose, pose, pose)
def test_associativity(a, b, c):
    assert close(se2.compose(se2.compose(a, b), c), se2.compose(a, se2.compose(b, c)), 1e-8)


@settings(max_examples=100, deadline=None)
@given(pose, pose)
def test_matrix_agrees_with_compose(a, b):
    m = se2.to_matrix(a) @ se2.to_matrix(b)
    assert close(se2.from_matrix(m), se2.compose(a, b), 1e-9)


def test_wrap_convention():
    assert se2.wrap(math.pi) == math.pi
    assert se2.wrap(-math.pi) == math.pi
    assert abs(se2.wrap(3 * math.pi) - math.pi) < 1e-12
    assert abs(se2.wrap(0.5 - 4 * math.pi) - 0.5) < 1e-12


def test_exp_of_pure_rotation_and_translation():
    assert close(se2.exp([1.0, 0.0, 0.0]), [1.0, 0.0, 0.0])
    # Quarter turn while moving forward at 1 m/s for unit time: an arc of radius 2/pi.
    r = 2 / math.pi
    assert close(se2.exp([1.0, 0.0, math.pi / 2]), [r, r, math.pi / 2], 1e-12)


def test_transform_points_and_between():
    g = np.array([1.0, 2.0, math.pi / 2])
    pts = se2.transform_points(g, [[1.0, 0.0], [0.0, 1.0]])
    assert np.allclose(pts, [[1.0, 3.0], [0.0, 2.0]])
    a, b = np.array([0.3, -0.2, 0.4]), np.array([1.0, 1.5, -2.0])
    assert close(se2.compose(a, se2.between(a, b)), b)


def test_vectorised_stacks():
    gs = np.array([[0.0, 0.0, 0.1], [1.0, 2.0, -0.3], [3.0, -1.0, 2.0]])
    out = se2.exp(se2.log(gs))
    assert out.shape == (3, 3) and close(out, gs, 1e-9)
