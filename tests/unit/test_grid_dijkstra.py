"""The compiled Dijkstra of the cost-to-go: SciPy's distances to the bit, and the fallback."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.planner import grid_dijkstra as gd
from agents.planner.costmap import build_costmap
from agents.planner.wavefront import Wavefront
from common.world import load_world

WORLDS = ["world1", "world2", "world3", "world4", "narrow1", "narrow2", "narrow3"]

needs_cc = pytest.mark.skipif(
    not gd.available(), reason=f"the compiled Dijkstra is not available: {gd.why_not()}"
)


def both(cm, goal, slowness=None):
    a = Wavefront(cm, slowness=slowness, compiled=True).cost_to_go(goal)
    b = Wavefront(cm, slowness=slowness, compiled=False).cost_to_go(goal)
    return a, b


@needs_cc
@pytest.mark.parametrize("name", WORLDS)
def test_compiled_cost_to_go_is_scipys_to_the_bit(name):
    w = load_world(name)
    cm = build_costmap(w, 0.005)
    a, b = both(cm, w.goal[:2])
    assert np.isfinite(a).sum() > 1000
    assert a.tobytes() == b.tobytes()


@needs_cc
@pytest.mark.parametrize("resolution", [0.0037, 0.01])
def test_compiled_cost_to_go_with_slowness_is_scipys_to_the_bit(resolution):
    rng = np.random.default_rng(5)
    w = load_world("world3")
    cm = build_costmap(w, resolution)
    free = np.argwhere(~cm.occupied)
    patchy = np.where(rng.random(cm.shape) < 0.3, 1 / 0.6, 1.0)  # a carpet in patches
    smooth = 1.0 + 3.0 * rng.random(cm.shape)  # every cell its own factor
    for slow in (patchy, smooth):
        for r, c in free[rng.integers(len(free), size=3)]:
            goal = tuple(float(v) for v in cm.centre_of(r, c))
            a, b = both(cm, goal, slow)
            assert a.tobytes() == b.tobytes()


@needs_cc
def test_occupied_or_off_grid_source_reaches_nothing():
    cm = build_costmap(load_world("world1"), 0.01)
    r, c = np.argwhere(cm.occupied)[0]
    straight, diagonal = cm.resolution, math.sqrt(2.0) * cm.resolution
    assert np.isinf(gd.grid_dijkstra(~cm.occupied, (int(r), int(c)), straight, diagonal)).all()
    assert np.isinf(gd.grid_dijkstra(~cm.occupied, (-1, 5), straight, diagonal)).all()
    with pytest.raises(ValueError, match="slowness has shape"):
        gd.grid_dijkstra(~cm.occupied, (0, 0), straight, diagonal, np.ones((3, 3)))


def test_without_a_compiler_scipy_gives_the_same_cost_to_go(monkeypatch, tmp_path):
    cm = build_costmap(load_world("world2"), 0.01)
    goal = load_world("world2").goal[:2]
    expected = Wavefront(cm, compiled=False).cost_to_go(goal)
    monkeypatch.setattr(gd, "_state", {})
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(gd, "_cache_dirs", lambda: [tmp_path / "cache"])
    monkeypatch.setenv("CC", "no-such-compiler-here")
    assert not gd.available()
    assert "no-such-compiler-here" in gd.why_not()
    with pytest.raises(OSError, match="not available"):
        gd.grid_dijkstra(~cm.occupied, (3, 3), 0.01, 0.014)
    got = Wavefront(cm).cost_to_go(goal)  # falls back to SciPy
    assert got.tobytes() == expected.tobytes()


def test_no_cc_asks_for_scipy(monkeypatch):
    monkeypatch.setattr(gd, "_state", {})
    monkeypatch.setenv("TERRESORO_NO_CC", "1")
    assert not gd.available()
    assert "TERRESORO_NO_CC" in gd.why_not()
