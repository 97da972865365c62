"""A synthetic three-limb robot for the simulator's, the localizer's and the evaluator's
tests, until the motion models learned from the real three-limb tours land
(``agents/sim/models/terresoro3_<surface>.json``).

:func:`synthetic_table` is an 8-state primitives table (56 edges, the primitives format of
``common/primitives.py``) with a structure a gait can use: curling limb k pushes the hub
6 mm along limb k's direction (limb 1 along +x, the others 120 degrees apart), relaxing it
pulls 2 mm back, and every edge turns the body by 0.05 rad per step up in state number
(``sign(j - i)``), plus a small seeded per-edge change. So ``1 5`` (limb 1 curls and
relaxes) moves about 4 mm along +x a cycle and does not turn, its limb rotations ``1 3`` and
``1 2`` move the same along 120 and 240 degrees, and ``1 2 4 8`` turns about 0.1 rad a
cycle. :func:`hand_library` is the gait library of those gaits, their mean motion composed
from the table's means (the BILP does not take 8 states yet).
"""

from __future__ import annotations

import math

import numpy as np

from common import se2
from common.gaits import Gait, GaitLibrary
from common.primitives import Primitives
from common.robot import load_robot

CURL, RELAX, TURN = 0.006, 0.002, 0.05
SPREAD = np.diag([0.0005, 0.0005, 0.01]) ** 2  # per-edge covariance
GAITS = {"R": [1, 2, 4, 8], "T1": [1, 5], "T2": [1, 3], "T3": [1, 2]}


def synthetic_table(seed: int = 0, surface: str = "synthetic") -> Primitives:
    """The 56-edge table of the module doc (SI units, body frame of the 'from' state)."""
    robot = load_robot("terresoro3")
    rng = np.random.default_rng([seed, 0x3A])
    m = robot.n_primitives
    mean = np.zeros((m, 3))
    for e in range(m):
        i, j = robot.primitive_of(e + 1)
        bi, bj = robot.state_bits(i), robot.state_bits(j)
        d = np.zeros(2)
        for k, (a, b) in enumerate(zip(bi, bj, strict=True)):
            u = np.array([math.cos(2 * math.pi * k / 3), math.sin(2 * math.pi * k / 3)])
            d += (CURL if b > a else -RELAX if b < a else 0.0) * u
        mean[e] = [*d, TURN * np.sign(j - i)]
        mean[e] += rng.normal(0, [0.0002, 0.0002, 0.002])
    cov = np.repeat(SPREAD[None], m, axis=0)
    return Primitives(
        mean,
        cov,
        np.full(m, 5),
        trials=[{"source": f"synthetic seed {seed}", "used": True, "reason": ""}],
        provenance={"source": "tests/support/three_limb.py (synthetic)"},
        robot="terresoro3",
        surface=surface,
    )


def cycle_motion(table: Primitives, states) -> np.ndarray:
    """The per-cycle motion of a gait composed from the table's edge means, as the firmware
    runs a cycle (the edge into the first state, then each following edge)."""
    g = se2.identity()
    s = list(states)
    for k in range(len(s)):
        g = se2.compose(g, table.mean[table.label(s[k - 1], s[k]) - 1])
    return g


def hand_library(table: Primitives, name: str = "three-limb-synthetic") -> GaitLibrary:
    """R, T1..T3 of :data:`GAITS` with the motion the table predicts for a cycle."""
    tt = load_robot("terresoro3").transition_time
    gaits = []
    for label, states in GAITS.items():
        k = len(states)
        gaits.append(
            Gait(
                name=label,
                label=label,
                role="rotation" if label == "R" else "translation",
                states=tuple(states),
                period=tt * k,
                mean=cycle_motion(table, states),
                cov=SPREAD * k,
                note="composed from the synthetic three-limb table's means",
            )
        )
    return GaitLibrary(
        name=name, gaits={g.name: g for g in gaits}, description="synthetic three-limb library"
    )
