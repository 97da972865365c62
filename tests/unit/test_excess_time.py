"""The compiled excess-time sum (issue 25) gives NumPy's doubles bit for bit, and the planner's
expansions across surfaces are the same with it and without it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from support.surface_libraries import libraries, renamed

from agents.planner import excess_time, expansion
from agents.planner.expansion import SearchGrid
from agents.planner.planner import Planner
from common.gaits import load_library
from common.world import load_world
from common.world_surfaces import region_from_table

pytestmark = pytest.mark.skipif(
    not excess_time.available(), reason=f"no compiled excess time: {excess_time.why_not()}"
)


def _numpy(cells, slow, s0, ds, step):
    with np.errstate(invalid="ignore"):  # inf - inf, inf * 0: NaN, as the planner's sum
        rate = np.maximum(slow[cells] - s0, 0.0) * ds
    return np.cumsum(rate, axis=-1)[..., step - 1 :: step]


@pytest.mark.parametrize("rows", [1, 3, 4, 7, 36])
def test_the_compiled_sum_is_numpys_bit_for_bit(rows):
    rng = np.random.default_rng(rows)
    slow = rng.choice([1.0, 1.25, 1.0 / 0.6, 2.5], size=500)
    cells = rng.integers(0, slow.size, size=(rows, 48))
    ds = rng.uniform(0.0, 0.004, size=(rows, 48))
    ds[0, :5] = 0.0  # a sample that does not move
    for s0 in (1.0, 1.25, 2.5):
        got = excess_time.excess_time(cells, slow, s0, ds, 4)
        want = _numpy(cells, slow, s0, ds, 4)
        assert got.shape == want.shape == (rows, 12)
        assert np.array_equal(got.view(np.int64), want.view(np.int64)), s0


def test_a_surface_of_speed_0_gives_numpys_infinities_and_nans():
    slow = np.array([1.0, np.inf, 2.0])
    cells = np.array([[0, 1, 2, 0], [2, 2, 0, 1]])
    ds = np.array([[0.1, 0.2, 0.0, 0.1], [0.1, 0.0, 0.1, 0.0]])
    for s0 in (1.0, np.inf):
        got = excess_time.excess_time(cells, slow, s0, ds, 2)
        want = _numpy(cells, slow, s0, ds, 2)
        np.testing.assert_array_equal(got, want)  # NaN where NumPy has NaN


def test_bad_arguments_are_refused_naming_the_reason():
    slow, ds = np.ones(10), np.ones((2, 8))
    with pytest.raises(ValueError, match="shape"):
        excess_time.excess_time(np.zeros((2, 4), dtype=int), slow, 1.0, ds, 4)
    with pytest.raises(ValueError, match="outside the slowness table"):
        excess_time.excess_time(np.full((2, 8), 10), slow, 1.0, ds, 4)
    with pytest.raises(ValueError, match="whole number"):
        excess_time.excess_time(np.zeros((2, 8), dtype=int), slow, 1.0, ds, 3)


def test_expansions_across_surfaces_are_the_same_with_and_without_it(monkeypatch):
    pub = load_library("published")
    w = load_world("world4")
    rect = [0.35 * w.width, 0.25 * w.height, 0.65 * w.width, 0.75 * w.height]
    region = region_from_table({"surface": "carpet", "rect": rect}, "test patch")
    world = dataclasses.replace(w, surface="mat", surfaces=[region])
    p = Planner(world, libraries(renamed(pub, "mat"), renamed(pub, "carpet", 0.6)))
    slow = p._slowness(p.surface_map)[0]
    cgo = p.cost_to_go(w.goal[:2])
    prim = p._lattice(p.surface_map, "paper")
    compiled = SearchGrid(p.costmap, cgo, p.costmap.threshold, False, slow)
    rng = np.random.default_rng(11)
    poses = [
        np.array([rng.uniform(0, w.width), rng.uniform(0, w.height), rng.uniform(-3, 3)])
        for _ in range(300)
    ]
    got = [expansion.expand(g, prim.at(g[0], g[1]), compiled, False) for g in poses]
    monkeypatch.setattr(expansion, "_bound", lambda prim, grid, near: None)
    plain = SearchGrid(p.costmap, cgo, p.costmap.threshold, False, slow)
    summed = 0
    for g, a in zip(poses, got, strict=True):
        b = expansion.expand(g, prim.at(g[0], g[1]), plain, False)
        assert b.prim is a.prim and np.array_equal(a.valid, b.valid)
        assert np.array_equal(a.score.view(np.int64), b.score.view(np.int64))
        summed += a.score is not a.cgo
    assert summed > 10  # many poses had a slower sample


def test_the_sum_at_a_position_reads_its_cell_and_skips_where_no_slower_cell_is_near():
    # a 3 x 4 grid, padded to 5 x 6: slowness 2 on the right half, near everywhere but
    # the top-left real cell
    h, w, res = 3, 4, 0.5
    slow = np.ones((h + 2, w + 2))
    slow[:, 3:] = 2.0
    near = np.ones((h + 2, w + 2), dtype=bool)
    near[1, 1] = False
    levels, level_of = excess_time.levels_of(slow.ravel())
    ds = np.full((2, 4), 0.1)
    kernel = excess_time.ExcessTime(levels, level_of, ds, 2)
    cells = np.zeros(3 + 8, dtype=np.intp)  # 3 rotation samples' cells first
    cells[3:] = [4, 5, 10, 11, 16, 17, 22, 23]
    out = np.empty(kernel.shape)
    at = kernel.bind(cells, 3, out, (near.ravel(), 0.0, 0.0, res, w, h))
    assert at(0.2, 0.2) == -1  # cell (0, 0): nothing near, nothing summed
    want = _numpy(cells[3:].reshape(2, 4), slow.ravel(), 1.0, ds, 2)
    assert at(0.7, 0.2) == 2 and np.array_equal(out, want)  # cell (0, 1), slowness 1
    assert at(1.7, 1.2) == 0  # cell (2, 3) is on the slow half: no slower sample
    assert at(-5.0, 9.0) == 2  # off the grid: the border cell (padded) beside it
    assert at(float("nan"), 0.0) == -2
