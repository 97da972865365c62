"""The planner's speed shortcuts across surfaces leave every number as it was (issue 25):
the distance to the nearest slower cell (:func:`agents.planner.expansion.near_slower`)
that lets an expansion skip the excess-time sum. (The best-first open list's argmin per pop
is checked by the plans themselves: ``benchmarks/plan_fingerprint.py`` and the pinned plans.)"""

from __future__ import annotations

import dataclasses

import numpy as np
from support.surface_libraries import libraries, renamed

from agents.planner import expansion
from agents.planner.expansion import SearchGrid, near_slower
from agents.planner.planner import Planner
from common.gaits import load_library
from common.world import load_world


def test_near_slower_is_a_slower_cell_within_the_chessboard_radius():
    rng = np.random.default_rng(3)
    slow = rng.choice([1.0, 1.25, 2.0], size=(17, 23), p=[0.7, 0.2, 0.1])
    rows, cols = np.indices(slow.shape)
    for radius in (0, 1, 3, 8):
        near = near_slower(slow, radius)
        for r in range(slow.shape[0]):
            for c in range(slow.shape[1]):
                ball = np.maximum(abs(rows - r), abs(cols - c)) <= radius
                assert near[r, c] == bool((slow[ball] > slow[r, c]).any()), (radius, r, c)


def _surface_planner(speed=0.6):
    from common.world_surfaces import region_from_table

    pub = load_library("published")
    libs = libraries(renamed(pub, "mat"), renamed(pub, "carpet", speed))
    w = load_world("world2")
    rect = [0.35 * w.width, 0.25 * w.height, 0.65 * w.width, 0.75 * w.height]
    region = region_from_table({"surface": "carpet", "rect": rect}, "test patch")
    return Planner(dataclasses.replace(w, surface="mat", surfaces=[region]), libs), w


def test_the_excess_shortcut_skips_only_where_every_sample_is_on_no_slower_cell():
    """At poses all over the floor, every heading: the excess with the shortcut equals the
    full sum (the shortcut's table replaced by zeros, which never skips)."""
    p, w = _surface_planner()
    slow = p._slowness(p.surface_map)[0]
    cgo = p.cost_to_go(w.goal[:2])
    grid = SearchGrid(p.costmap, cgo, p.costmap.threshold, False, slow)
    full = SearchGrid(p.costmap, cgo, p.costmap.threshold, False, slow)
    full.near = lambda prim: np.ones(grid.slow.shape, dtype=bool)
    prim = p._lattice(p.surface_map, "paper")
    rng = np.random.default_rng(5)
    skipped = summed = 0
    for _ in range(400):
        g = np.array([rng.uniform(0, w.width), rng.uniform(0, w.height), rng.uniform(-3, 3)])
        here = prim.at(g[0], g[1])
        a = expansion.expand(g, here, grid, False)
        b = expansion.expand(g, here, full, False)
        assert np.array_equal(a.score, b.score)
        skipped += a.score is a.cgo
        summed += b.score is not b.cgo
    assert skipped and summed  # both branches were taken
