"""Best-first's closed set: one pose's bin in Python floats is the vectorized bin."""

from __future__ import annotations

import math

import numpy as np

from agents.planner.best_first import _ClosedSet
from agents.planner.costmap import build_costmap
from common.world import load_world


def test_a_poses_bin_is_the_vectorized_bin():
    cm = build_costmap(load_world("world1"), 0.005)
    rng = np.random.default_rng(11)
    closed = _ClosedSet(cm, 0.01, 32)
    n = 20000
    # on and off the floor, headings across the wrap, and exactly on bin edges
    x = np.concatenate([rng.uniform(-0.3, 2.4, n), np.arange(0, 2.05, 0.01)])
    y = np.concatenate([rng.uniform(-0.3, 1.5, n), np.resize(np.arange(0, 1.15, 0.01), 205)])
    t = np.concatenate(
        [rng.uniform(-math.pi, math.pi, n), np.resize(np.linspace(-math.pi, math.pi, 33), 205)]
    )
    t[:5] = [math.pi, -math.pi, 0.0, math.pi / 16, -math.pi / 16]
    many = closed.keys(x, y, t)
    one = [closed.key_of(float(a), float(b), float(c)) for a, b, c in zip(x, y, t, strict=True)]
    assert many.tolist() == one
    assert many.min() >= 0 and many.max() < closed.table.size
