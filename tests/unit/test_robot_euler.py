"""Euler tours for any limb count: ``agents.gaits.euler`` is already general in its
``n_states`` argument (Hierholzer on the complete digraph of 1..n states); these tests hold
it to that for 2, 3 and 4 limbs and check the three-limb robot's shipped tours."""

from __future__ import annotations

import numpy as np
import pytest
from support import REFERENCE

from agents.gaits.euler import euler_circuit, is_euler_circuit, tour_edges, tours
from common.robot import load_robot, n_primitives, n_states

THREE_LIMB = REFERENCE / "three_limb"


def _is_circuit_by_hand(states, limbs: int) -> bool:
    """Every ordered pair of distinct states exactly once, closed: checked without the
    module's own ``is_euler_circuit``."""
    s = n_states(limbs)
    edges = tour_edges(states)
    want = sorted((i, j) for i in range(1, s + 1) for j in range(1, s + 1) if i != j)
    return states[0] == states[-1] and sorted(edges) == want


@pytest.mark.parametrize("limbs", [1, 2, 3, 4])
def test_circuits_for_any_limb_count(limbs):
    s = n_states(limbs)
    for seed in range(6):
        c = euler_circuit(seed, n_states=s)
        assert len(c) == n_primitives(limbs) + 1
        assert all(1 <= v <= s for v in c)
        assert _is_circuit_by_hand(c, limbs)
        assert is_euler_circuit(c, n_states=s)
    reps = tours(repeats=3, seed=7, n_states=s)
    assert reps == tours(repeats=3, seed=7, n_states=s)  # deterministic
    assert all(is_euler_circuit(t, n_states=s) for t in reps)
    if limbs >= 2:
        assert len({tuple(t) for t in reps}) == 3  # different seeds, different tours


def test_robot_description_sizes_the_tour():
    for name, length in (("terresoro4", 241), ("terresoro3", 57)):
        robot = load_robot(name)
        c = euler_circuit(0, n_states=robot.n_states)
        assert len(c) == length and is_euler_circuit(c, n_states=robot.n_states)


def test_not_a_circuit_is_refused():
    c = euler_circuit(3, n_states=8)
    assert not is_euler_circuit(c[:-1], n_states=8)  # not closed
    assert not is_euler_circuit(c, n_states=16)  # the wrong digraph
    swapped = c[:]
    swapped[5], swapped[6] = swapped[6], swapped[5]
    assert not is_euler_circuit(swapped, n_states=8)


def test_shipped_three_limb_state_orders_are_euler_circuits():
    path = THREE_LIMB / "euler_tours" / "state_orders.npz"
    if not path.exists():
        pytest.skip(f"three-limb reference data not found at {path} (set TERRESORO_REFERENCE)")
    with np.load(path) as data:
        orders = np.asarray(data["state_orders"])
    assert orders.shape == (10, 57)
    robot = load_robot("terresoro3")
    for row in orders:
        states = [int(v) for v in row]
        assert is_euler_circuit(states, n_states=robot.n_states)
        assert _is_circuit_by_hand(states, robot.limbs)
