"""common.robot: the shipped descriptions, validation, and the derived helpers, checked
against today's four-limb functions and the three-limb README's conventions."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from agents.gaits.synthesis import rotate_limbs as rotate_limbs_4
from agents.sim.render import MARKER_LAYOUT
from common import gaits, primitives
from common.gaits import STATE_DURATION, load_library
from common.robot import (
    DEFAULT_ROBOT,
    Robot,
    RobotError,
    direction_turn_deg,
    load_robot,
    n_primitives,
    n_states,
    primitive_label,
    primitive_of,
    robot_from_dict,
    rotate_limbs,
    state_bits,
    state_of,
    symmetric_gaits,
)

FOUR = load_robot("terresoro4")
THREE = load_robot("terresoro3")


def test_shipped_descriptions():
    assert load_robot().name == DEFAULT_ROBOT == "terresoro4"
    assert (FOUR.limbs, FOUR.n_states, FOUR.n_primitives) == (4, 16, 240)
    assert (THREE.limbs, THREE.n_states, THREE.n_primitives) == (3, 8, 56)
    assert FOUR.transition_time == STATE_DURATION == 0.45
    assert THREE.transition_time == 0.55
    assert FOUR.dialects == ("legacy", "v1") and THREE.dialects == ("v1",)
    np.testing.assert_allclose(FOUR.markers(), MARKER_LAYOUT)
    assert FOUR.marker_symmetry == 1 and FOUR.marker_count == 4
    assert THREE.marker_count == 6 and THREE.marker_symmetry == 3
    assert FOUR.direction_turn_deg == 90.0 and THREE.direction_turn_deg == 120.0
    assert list(THREE.states) == list(range(1, 9))
    assert load_robot(FOUR.source) == FOUR  # by path too


def test_three_limb_layout_is_what_the_readme_measures():
    """About 52 px (at 1.1582 mm/px) between the outer markers, 3-fold symmetric, centred."""
    pts = THREE.markers()
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    assert d.max() / 1.1582e-3 == pytest.approx(52, abs=1.0)
    np.testing.assert_allclose(pts.mean(axis=0), 0.0, atol=1e-4)
    assert "Median over every frame" in THREE.markers_measured


def test_four_limb_helpers_agree_with_todays_functions():
    for s in range(1, 17):
        assert state_bits(s, 4) == FOUR.state_bits(s) == gaits.state_bits(s)
        assert state_of(gaits.state_bits(s)) == FOUR.state_of(gaits.state_bits(s))
        assert FOUR.state_of(gaits.state_bits(s)) == gaits.state_number(gaits.state_bits(s)) == s
    assert n_primitives(4) == primitives.N_EDGES and n_states(4) == primitives.N_STATES
    for i, j in itertools.permutations(range(1, 17), 2):
        assert FOUR.primitive_label(i, j) == primitives.edge_label(i, j)
    for label in range(1, 241):
        assert FOUR.primitive_of(label) == primitives.edge_of(label)
    for states in ([3, 15, 1], [16, 7, 5, 11, 14], list(range(1, 17))):
        for k in range(-5, 9):
            assert FOUR.rotate_limbs(states, k) == rotate_limbs_4(states, k)


def test_four_limb_symmetric_gaits_are_the_published_library():
    """T2..T4 of the published library are T1 = 3 15 1 rotated, turned 90 deg each."""
    lib = load_library("published")
    t = FOUR.symmetric_gaits(list(lib["T1"].states))
    assert t == [list(lib[f"T{k}"].states) for k in (1, 2, 3, 4)]
    for k in range(4):  # the published means point along +x, +y, -x, -y (within 20 deg)
        dx, dy = lib[f"T{k + 1}"].mean[:2]
        off = math.degrees(math.atan2(dy, dx)) - k * direction_turn_deg(4)
        assert abs((off + 180) % 360 - 180) < 20


def test_three_limb_conventions_of_the_readme():
    """State m is dec2bin(m-1, 3), limb 1 the most significant bit; label
    7(i-1) + (j-1) - [j > i] + 1; 56 labels, each pair once."""
    assert THREE.state_bits(1) == (0, 0, 0)
    assert THREE.state_bits(5) == (1, 0, 0)
    assert THREE.state_bits(8) == (1, 1, 1)
    assert [THREE.state_bits(m) for m in range(1, 9)] == [
        tuple(int(c) for c in format(m - 1, "03b")) for m in range(1, 9)
    ]
    assert all(THREE.state_of(THREE.state_bits(m)) == m for m in range(1, 9))
    labels = {}
    for i, j in itertools.permutations(range(1, 9), 2):
        labels[(i, j)] = THREE.primitive_label(i, j)
        assert labels[(i, j)] == 7 * (i - 1) + (j - 1) - (j > i) + 1
        assert THREE.primitive_of(labels[(i, j)]) == (i, j)
    assert sorted(labels.values()) == list(range(1, 57))
    assert THREE.primitive_label(1, 2) == 1 and THREE.primitive_label(8, 7) == 56


def test_three_limb_rotations():
    """Gait A = 6 3 (101, 010) rotated right: 110 001 = 7 2, then 011 100 = 4 5; three
    rotations give the gait back."""
    assert THREE.symmetric_gaits([6, 3]) == [[6, 3], [7, 2], [4, 5]]
    assert THREE.rotate_limbs([6, 3], 3) == [6, 3]
    for s in range(1, 9):
        b = THREE.state_bits(s)
        assert THREE.state_bits(THREE.rotate_limbs([s], 1)[0]) == (b[2], b[0], b[1])
    assert symmetric_gaits([1, 8], 3) == [[1, 8]] * 3


def test_other_limb_counts():
    for n in (1, 2, 5, 6):
        s = n_states(n)
        assert s == 2**n and n_primitives(n) == s * (s - 1)
        got = {primitive_label(i, j, n) for i, j in itertools.permutations(range(1, s + 1), 2)}
        assert got == set(range(1, n_primitives(n) + 1))
        assert all(primitive_of(primitive_label(i, j, n), n) == (i, j) for i, j in [(1, s), (s, 1)])
        assert rotate_limbs(list(range(1, s + 1)), n, n) == list(range(1, s + 1))


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: state_bits(0, 3), r"state 0 is not in 1\.\.8"),
        (lambda: state_bits(9, 3), r"state 9 is not in 1\.\.8"),
        (lambda: state_of([1, 0, 2]), "must be 3 values of 0 or 1"),
        (lambda: state_of([1, 0], 3), "must be 3 values"),
        (lambda: primitive_label(2, 2, 3), "the states must differ"),
        (lambda: primitive_of(57, 3), r"label 57 is not in 1\.\.56"),
        (lambda: n_states(0), r"limb count 0 is not in 1\.\.8"),
        (lambda: n_states(2.5), "not an integer"),
    ],
)
def test_helpers_refuse_what_does_not_fit(call, match):
    with pytest.raises(RobotError, match=match):
        call()


GOOD = """
format = "terresoro-robot"
version = 1
name = "mine"
limbs = 3
transition_time = 0.5
dialects = ["v1"]

[markers]
count = 3
layout = [[0.03, 0.0], [-0.015, 0.026], [-0.015, -0.026]]
symmetry = 3
"""


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "robot.toml"
    p.write_text(text)
    return p


def test_a_description_of_ones_own(tmp_path):
    r = load_robot(_write(tmp_path, GOOD))
    assert isinstance(r, Robot) and r.name == "mine" and r.n_primitives == 56
    assert r.source == str(tmp_path / "robot.toml")


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ("limbs = 3", "limbs = 0", r"key 'limbs': must be an integer in 1\.\.8, got 0"),
        ("limbs = 3", "limbs = 3.0", "key 'limbs': must be an integer"),
        ("limbs = 3", "", "key 'limbs': missing"),
        ('name = "mine"', 'nam = "mine"', "key 'nam': unknown key"),
        ("version = 1", "version = 2", "key 'version': must be 1"),
        ("transition_time = 0.5", "transition_time = -1", "key 'transition_time'"),
        ('dialects = ["v1"]', 'dialects = ["v2"]', "key 'dialects': 'v2' is not a known"),
        ('dialects = ["v1"]', 'dialects = ["legacy"]', "four-limb sketch; this robot has 3"),
        ('dialects = ["v1"]', "dialects = []", "key 'dialects': must be a non-empty list"),
        ("count = 3", "count = 4", "key 'markers.layout': has 3 points but markers.count is 4"),
        ("symmetry = 3", "symmetry = 2", r"key 'markers.symmetry': the layout turned by 180 deg"),
        ("symmetry = 3", "colour = 3", "key 'markers.colour': unknown key"),
        ("[0.03, 0.0]", "[0.03]", "key 'markers.layout': must be a list of"),
        ("[0.03, 0.0]", "[-0.015, 0.026]", "key 'markers.layout': two markers are less"),
        ("[markers]", "[marker]", "key 'marker': unknown key"),
        ("limbs = 3", "limbs = ", "not valid TOML"),
    ],
)
def test_bad_descriptions_name_file_key_and_reason(tmp_path, old, new, match):
    assert old in GOOD
    p = _write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(RobotError, match=match) as err:
        load_robot(p)
    assert str(p) in str(err.value)


def test_unknown_names_list_the_shipped_ones():
    with pytest.raises(
        RobotError, match=r"'terresoro5' not found.*shipped: terresoro3, terresoro4"
    ):
        load_robot("terresoro5")
    with pytest.raises(RobotError, match="must be a table"):
        robot_from_dict([], "x")
