"""Worlds: shipped files, geometry, rasterizing, messages, and bad files."""

import numpy as np
import pytest

from common.messages import World
from common.world import Grid, Obstacle, WorldError, WorldMap, load_world


@pytest.mark.parametrize("name", ["world1", "world2", "world3", "world4"])
def test_shipped_worlds_load_with_free_start_and_goal(name):
    w = load_world(name)
    assert 2.0 < w.width < 2.1 and 1.1 < w.height < 1.2  # 1920x1080 px at 1.06314 mm/px
    assert w.obstacles and w.start is not None and w.goal is not None
    assert not w.in_obstacle(w.start[0], w.start[1], margin=0.05)
    assert not w.in_obstacle(w.goal[0], w.goal[1], margin=0.05)


def test_rotated_rectangle_geometry():
    ob = Obstacle(1.0, 1.0, 0.2, 0.1, np.pi / 2)  # long side along y after the turn
    assert ob.contains(1.0, 1.19) and not ob.contains(1.19, 1.0)
    assert ob.contains(1.12, 1.0, margin=0.05)
    assert ob.distance(1.0, 1.0) == 0 and abs(ob.distance(1.3, 1.0) - 0.2) < 1e-12


def test_rasterize_agrees_with_exact_test():
    w = load_world("world2")
    g = w.rasterize(0.01)
    ys, xs = np.mgrid[0 : g.occupied.shape[0], 0 : g.occupied.shape[1]]
    cx, cy = (xs + 0.5) * 0.01, (ys + 0.5) * 0.01
    on_floor = (cx <= w.width) & (cy <= w.height)
    # Inside the floor the grid is the exact test; the floor's edge itself is not marked.
    assert np.array_equal(g.occupied[on_floor], w.in_obstacle(cx, cy)[on_floor])
    assert 0.05 < g.occupied.mean() < 0.5


def test_grid_world_broadcasts_and_round_trips_as_message():
    occ = np.zeros((20, 30), bool)
    occ[5:10, 10:20] = True
    w = WorldMap("g", 0.3, 0.2, grid=Grid(occ, 0.01), start=(0.02, 0.02, 0.0), goal=(0.25, 0.15))
    assert w.in_obstacle(0.15, 0.07) and not w.in_obstacle(0.05, 0.05)
    col = w.in_obstacle(np.array([[0.15], [0.05]]), np.array([0.07, 0.15]))
    assert col.shape == (2, 2) and col[0, 0] and not col[1, 1]
    back = WorldMap.from_message(World.decode(w.to_message().encode()))
    assert np.array_equal(back.grid.occupied, occ) and back.goal == (0.25, 0.15)


def test_file_round_trip(tmp_path):
    w = load_world("world3")
    f = tmp_path / "w.toml"
    f.write_text(w.to_toml())
    back = load_world(f)
    assert back.obstacles == w.obstacles and back.start == w.start


@pytest.mark.parametrize(
    "text, needle",
    [
        ("width = 1.0\n", "missing 'height'"),
        ("width = 1.0\nheight = 'tall'\n", "'height' must be a finite number"),
        ("width = 1.0\nheight = 1.0\nstart = [1, 2]\n", "'start' must be a list of 3"),
        ("width = 1.0\nheight = 1.0\n[[obstacle]]\ncx = 0.5\ncy = 0.5\nhalf_w = 0.1\n", "half_h"),
        ("width = 1.0\nheight = 1.0\ncolour = 'red'\n", "unknown keys"),
        ("width = [\n", "not valid TOML"),
    ],
)
def test_bad_world_files_name_file_and_field(tmp_path, text, needle):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(WorldError) as e:
        load_world(f)
    assert needle in str(e.value) and str(f) in str(e.value)


def test_unknown_world_lists_shipped_ones():
    with pytest.raises(WorldError, match="world1"):
        load_world("world99")
