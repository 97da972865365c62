"""The symmetry check (``agents/gaits/symmetry.py``): a gait derived by rotating T1's limb
bits is replaced by the best cycle for its direction where it falls well short, per second;
kept on a symmetric robot."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.gaits.symmetry import SHORTFALL, check_rotated, replaced_labels, speed_along
from agents.gaits.synthesis import synthesize
from agents.sim.model import load_model
from agents.sim.variants import load_variant, model_primitives


def test_speed_along_is_progress_per_second():
    assert speed_along([0.01, 0.0, 0.0], 0.9, 0.0) == pytest.approx(0.01 / 0.9)
    assert speed_along([0.0, 0.01, 0.0], 2.0, 90.0) == pytest.approx(0.005)
    assert speed_along([0.01, 0.0, 0.0], 1.0, 180.0) == pytest.approx(-0.01)


def test_on_the_default_robot_every_rotated_gait_is_kept():
    prims = model_primitives(load_model("default"))
    result = synthesize(prims)
    before = {lb: list(result.by_label(lb).states) for lb in result.labels}
    reps = check_rotated(prims, result)
    assert [r.label for r in reps] == ["T2", "T3", "T4"] and not any(r.replace for r in reps)
    assert {lb: list(result.by_label(lb).states) for lb in result.labels} == before
    assert replaced_labels(result) == []


def test_on_an_asymmetric_variant_the_slow_rotation_is_solved_from_the_data():
    """variant:7919 (the issue's robot): T3 = 2 1, T1 with its limbs rotated, truly moves
    about 2 mm a cycle; the best cycle for its direction several times that."""
    prims = model_primitives(load_variant("variant:7919"))
    result = synthesize(prims)
    reps = {r.label: r for r in check_rotated(prims, result)}
    replaced = [lb for lb, r in reps.items() if r.replace]
    assert replaced and replaced == replaced_labels(result)
    for lb in replaced:
        r, g = reps[lb], result.by_label(lb)
        assert r.rotated_speed < SHORTFALL * r.solved_speed
        assert g.source == "BILP" and g is r.solved and g.states != r.rotated.states
        # Solved for the direction the rotated gait should have gone: T1's turned by k 90.
        assert math.isclose(g.expected_direction_deg, r.rotated.expected_direction_deg)
    # A measured shortfall replaces a gait the prediction kept.
    kept = [lb for lb, r in reps.items() if not r.replace]
    if kept:
        result = synthesize(prims)
        stopped = {lb: np.zeros(3) for lb in kept}
        again = check_rotated(prims, result, measured=stopped)
        assert all(r.replace for r in again if r.label in kept)


def test_a_replaced_gait_is_written_into_the_library_file_alone(tmp_path):
    """discover's after-characterization replacement rewrites one translation gait in the
    library file (a library of that one gait would be refused: it has no rotation gait)."""
    import dataclasses

    from agents.gaits.discover import _replace_gait
    from common.gaits import load_library

    lib = load_library("published")
    path = tmp_path / "library.toml"
    lib.save(path)
    t3 = lib["T3"]
    new = dataclasses.replace(t3, states=(8, 10, 3))
    _replace_gait(path, new)
    back = load_library(path)
    assert list(back["T3"].states) == [8, 10, 3]
    assert [g.states for g in back.gaits.values() if g.label != "T3"] == [
        g.states for g in lib.gaits.values() if g.label != "T3"
    ]
