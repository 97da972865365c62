"""Worlds: shipped files, geometry, rasterizing, messages, and bad files."""

import numpy as np
import pytest

from common.messages import World
from common.world import Grid, Obstacle, Polygon, WorldError, WorldMap, load_world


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


def test_polygon_geometry_against_a_rectangle():
    """A polygon with a rectangle's corners answers every test like the rectangle, and a
    non-convex one (an L) excludes its notch."""
    rect = Obstacle(1.0, 0.5, 0.2, 0.1, 0.3)
    poly = Polygon(tuple(map(tuple, rect.corners())))
    rng = np.random.default_rng(0)
    x, y = rng.uniform(0.6, 1.4, 2000), rng.uniform(0.2, 0.8, 2000)
    assert np.array_equal(poly.contains(x, y), rect.contains(x, y))
    np.testing.assert_allclose(poly.distance(x, y), rect.distance(x, y), atol=1e-12)
    grown = poly.contains(x, y, margin=0.05)
    assert np.array_equal(grown, rect.distance(x, y) <= 0.05)
    ell = Polygon(((0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)))
    assert ell.contains(0.5, 1.5) and ell.contains(1.5, 0.5) and not ell.contains(1.5, 1.5)
    assert ell.distance(1.5, 1.5) == pytest.approx(0.5)
    with pytest.raises(WorldError, match="zero area"):
        Polygon(((0, 0), (1, 1), (2, 2)))


POLY_WORLD = """width = 1.0
height = 0.8
goal = [0.9, 0.7]
[[polygon]]
points = [[0.2, 0.2], [0.5, 0.2], [0.35, 0.5]]
[grid]
image = "obstacles.png"
resolution = 0.01
origin = [0.5, 0.0]
"""


def test_world_file_with_polygons_and_an_obstacle_image(tmp_path):
    import cv2

    img = np.zeros((40, 50), np.uint8)
    img[0:10, 40:50] = 255  # image top-right: world x 0.9..1.0, y 0.3..0.4 (rows run down)
    cv2.imwrite(str(tmp_path / "obstacles.png"), img)
    f = tmp_path / "w.toml"
    f.write_text(POLY_WORLD)
    w = load_world(f)
    assert isinstance(w.obstacles[0], Polygon)
    assert w.in_obstacle(0.35, 0.3) and not w.in_obstacle(0.25, 0.45)  # inside / beside
    assert w.in_obstacle(0.95, 0.35) and not w.in_obstacle(0.95, 0.25)
    assert w.clearance(0.35, 0.1) == pytest.approx(0.1)
    # Through a message (the planner's input) and back through a file.
    back = WorldMap.from_message(World.decode(w.to_message().encode()))
    assert back.obstacles == w.obstacles and np.array_equal(back.grid.occupied, w.grid.occupied)
    (tmp_path / "copy").mkdir()
    again = load_world(w.save(tmp_path / "copy" / "w2.toml"))
    assert again.obstacles == w.obstacles
    assert np.array_equal(again.grid.occupied, w.grid.occupied)
    assert (again.grid.origin_x, again.grid.resolution) == (0.5, 0.01)
    with pytest.raises(WorldError, match="save"):
        w.to_toml()  # a grid cannot go into the text alone


@pytest.mark.parametrize(
    "edit, needle",
    [
        (("[[0.2, 0.2], [0.5, 0.2], [0.35, 0.5]]", "[[0.2, 0.2], [0.5, 0.2]]"), "at least 3"),
        (("[0.35, 0.5]]", "[0.35]]"), "vertex #3"),
        (("[0.35, 0.5]]", "[0.8, 0.2]]"), "zero area"),
        (('"obstacles.png"', '"missing.png"'), "not found"),
        (("resolution = 0.01", "resolution = 0"), "'resolution' must be > 0"),
        (("origin = [0.5, 0.0]", "origin = [0.5, 0.0]\noccupied = 'grey'"), "'occupied'"),
    ],
)
def test_bad_polygons_and_grid_images_name_file_and_field(tmp_path, edit, needle):
    import cv2

    cv2.imwrite(str(tmp_path / "obstacles.png"), np.zeros((4, 4), np.uint8))
    f = tmp_path / "bad.toml"
    f.write_text(POLY_WORLD.replace(*edit))
    with pytest.raises(WorldError) as e:
        load_world(f)
    assert needle in str(e.value) and str(f) in str(e.value)


def test_unreadable_grid_image_is_refused_with_path(tmp_path):
    (tmp_path / "obstacles.png").write_bytes(b"not a png")
    f = tmp_path / "w.toml"
    f.write_text(POLY_WORLD)
    with pytest.raises(WorldError, match="not an image OpenCV can read"):
        load_world(f)
