"""Gait library: the shipped published library, twists, validation that names the fault."""

from __future__ import annotations

import json

import numpy as np
import pytest

from common import se2
from common.gaits import GaitError, load_library, state_bits, state_number

PUBLISHED = load_library("published")


def test_published_library_matches_the_reference_table():
    lib = PUBLISHED
    assert lib.rotation.name == "B" and lib.rotation.label == "R"
    assert [g.name for g in lib.translations] == ["G", "I", "J", "K"]
    assert [g.label for g in lib.translations] == ["T1", "T2", "T3", "T4"]
    assert lib["T1"] is lib["G"]
    # Twists of the README's table (cm/s, cm/s, rad/s), rounded as printed there.
    table = {
        "B": (0.254, 0.276, 0.084),
        "G": (0.481, -0.029, 0.034),
        "I": (0.023, 0.266, 0.045),
        "J": (-0.196, -0.064, 0.039),
        "K": (-0.042, -0.362, 0.031),
    }
    for name, (vx, vy, w) in table.items():
        xi = lib[name].twist
        np.testing.assert_allclose(xi * [100, 100, 1], [vx, vy, w], atol=1.5e-3)
        # exp(xi Q) gives the per-cycle motion back exactly.
        np.testing.assert_allclose(lib[name].displacement(1.0), lib[name].mean, atol=1e-12)
    assert lib["B"].states == (16, 7, 5, 11, 14) and lib["B"].period == pytest.approx(2.25)


def test_rotated_limbs_relation_of_the_translation_gaits():
    # I, J and K are G with its limb bits rotated right by one, two and three places.
    def rotate(state, k):
        b = state_bits(state)
        return state_number(b[-k:] + b[:-k])

    g = PUBLISHED["G"].states
    for k, name in ((1, "I"), (2, "J"), (3, "K")):
        assert tuple(rotate(s, k) for s in g) == PUBLISHED[name].states


def test_round_trip_through_toml(tmp_path):
    path = tmp_path / "lib.toml"
    PUBLISHED.save(path)
    back = load_library(path)
    for g in PUBLISHED:
        h = back[g.name]
        assert h.states == g.states and h.label == g.label and h.role == g.role
        np.testing.assert_array_equal(h.mean, g.mean)
        np.testing.assert_array_equal(h.cov, g.cov)


def _write(tmp_path, text, name="bad.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


GOOD = """
name = "t"
[[gait]]
name = "R"
role = "rotation"
states = [16, 7, 5]
motion = [0.0, 0.0, 0.2]
[[gait]]
name = "T"
role = "translation"
states = [3, 15, 1]
motion = [0.006, 0.0, 0.0]
"""


@pytest.mark.parametrize(
    "change, message",
    [
        (("[16, 7, 5]", "[16, 7, 17]"), "state 17 is not a state number"),
        (("[3, 15, 1]", "[3, 3, 1]"), "state 3 follows itself"),
        (("[3, 15, 1]", "[3, 15, 3]"), "last to first"),
        (("[3, 15, 1]", "[3]"), "at least 2 states"),
        (('role = "rotation"', 'role = "spin"'), "role 'spin'"),
        (('role = "rotation"', 'role = "translation"'), "exactly one rotation gait"),
        (("motion = [0.0, 0.0, 0.2]", "motion = [0.0, 0.2]"), "3 finite numbers"),
        (
            (
                "motion = [0.0, 0.0, 0.2]",
                "motion = [0.0, 0.0, 0.2]\ncovariance = "
                "[[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]",
            ),
            "not symmetric",
        ),
        (
            (
                "motion = [0.0, 0.0, 0.2]",
                "motion = [0.0, 0.0, 0.2]\ncovariance = "
                "[[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]",
            ),
            "not positive semi-definite",
        ),
        (('name = "T"', 'name = "T"\nspeed = 3'), "unknown keys"),
    ],
)
def test_validation_names_what_is_wrong(tmp_path, change, message):
    text = GOOD.replace(*change, 1)
    with pytest.raises(GaitError, match=message) as e:
        load_library(_write(tmp_path, text))
    assert "bad.toml" in str(e.value)


def test_good_library_and_json_form(tmp_path):
    lib = load_library(_write(tmp_path, GOOD, "good.toml"))
    assert lib.rotation.name == "R" and lib["T"].period == pytest.approx(3 * 0.45)
    data = {
        "name": "j",
        "gait": [
            {"name": "R", "role": "rotation", "states": [16, 7, 5], "motion": [0, 0, 0.2]},
            {"name": "T", "role": "translation", "states": [3, 15, 1], "motion": [0.01, 0, 0]},
        ],
    }
    lib = load_library(_write(tmp_path, json.dumps(data), "lib.json"))
    assert lib.name == "j" and len(lib) == 2
    with pytest.raises(GaitError, match="not valid JSON"):
        load_library(_write(tmp_path, "{", "broken.json"))
    with pytest.raises(GaitError, match="not found"):
        load_library("no-such-library")


def test_displacement_composes():
    g = PUBLISHED["G"]
    five = g.displacement(5)
    step = g.displacement(1)
    acc = np.zeros(3)
    for _ in range(5):
        acc = se2.compose(acc, step)
    np.testing.assert_allclose(acc, five, atol=1e-12)
