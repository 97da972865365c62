"""``common.figures``: the scene drawn where the world says, saved as PNG, PDF or SVG."""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET

import cv2
import numpy as np
import pytest
from PIL import Image
from support import ROOT
from support.pixels import WHITE, near, rgb

from common.figures import (
    COLORS,
    draw_goal,
    draw_path,
    draw_pose,
    draw_world,
    figure_format,
    new_figure,
    save_figure,
    to_rgb,
)
from common.world import Grid, Obstacle, Polygon, WorldMap


def _world() -> WorldMap:
    occ = np.zeros((10, 20), bool)
    occ[2:4, 15:18] = True  # cells of 5 cm from (0, 0): x 0.75-0.9, y 0.1-0.2
    return WorldMap(
        name="mixed",
        width=1.0,
        height=0.5,
        obstacles=[
            Obstacle(0.2, 0.25, 0.05, 0.1, angle=0.3),
            Polygon(((0.4, 0.1), (0.6, 0.1), (0.5, 0.3))),
        ],
        grid=Grid(occ, 0.05),
        start=(0.1, 0.4, 0.0),
        goal=(0.9, 0.4),
        goal_radius=0.05,
    )


def test_draw_world_puts_every_kind_of_obstacle_where_it_is():
    world = _world()
    fig = new_figure(6, 4, dpi=100)
    ax = fig.add_subplot()
    draw_world(ax, world.to_message())  # the message draws as the map does
    path = np.array([[0.05, 0.45], [0.35, 0.45], [0.65, 0.38]])
    draw_path(ax, path, color=COLORS["measured"], width=3)
    draw_goal(ax, world.goal, world.goal_radius)
    img = to_rgb(fig)
    assert img.shape == (400, 600, 3)
    assert ax.get_xlim() == (0.0, 1.0) and ax.get_ylim() == (0.0, 0.5)
    red = rgb("obstacle")
    assert near(img, ax, 0.2, 0.25, red)  # the rotated rectangle's centre
    assert near(img, ax, 0.5, 0.17, red)  # inside the triangle
    assert near(img, ax, 0.82, 0.15, red)  # an occupied grid cell
    assert near(img, ax, 0.82, 0.3, WHITE, tol=5)  # a free cell next to them
    assert near(img, ax, 0.3, 0.1, WHITE, tol=5)  # free floor between obstacles
    # The path is drawn along its segments, not just somewhere.
    for u in np.linspace(0.05, 0.95, 10):
        for a, b in zip(path[:-1], path[1:], strict=True):
            x, y = a + u * (b - a)
            assert near(img, ax, x, y, rgb("measured"), r=1), (x, y)
    assert near(img, ax, 0.9, 0.4, rgb("goal"), r=1)  # the X at the goal
    assert near(img, ax, 0.9, 0.45, rgb("goal"), r=1)  # its acceptance circle, r = 5 cm
    assert near(img, ax, 0.9, 0.425, WHITE, tol=5)  # inside the circle, off the X


def test_draw_pose_arrow_points_along_theta():
    fig = new_figure(4, 4, dpi=100)
    ax = fig.add_subplot()
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    draw_pose(ax, (0.5, 0.5, np.pi / 2), color=COLORS["start"], length=0.3)
    img = to_rgb(fig)
    assert near(img, ax, 0.5, 0.7, rgb("start"), r=1)  # along +y
    assert near(img, ax, 0.7, 0.5, WHITE, tol=5)  # not along +x
    assert near(img, ax, 0.5, 0.3, WHITE, tol=5)


def test_save_figure_png_pdf_svg(tmp_path):
    fig = new_figure(5, 3, dpi=80)
    ax = fig.add_subplot()
    draw_world(ax, _world())
    draw_path(ax, [[0.1, 0.1], [0.9, 0.4]], gid="the-path")
    png = save_figure(fig, tmp_path / "deep" / "f.png")  # parents created
    img = cv2.imread(str(png))
    assert img.shape == (240, 400, 3)
    assert np.array_equal(img[..., ::-1], to_rgb(fig))  # the same pixels as drawn
    with Image.open(png) as im:
        assert im.info["dpi"] == pytest.approx((80, 80), abs=0.01)
    pdf = save_figure(fig, tmp_path / "f.PDF").read_bytes()  # extension case ignored
    assert pdf.startswith(b"%PDF-") and pdf.rstrip().endswith(b"%%EOF")
    root = ET.parse(save_figure(fig, tmp_path / "f.svg")).getroot()
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    assert root.get("width") == "360pt" and root.get("height") == "216pt"  # 5 x 3 in
    ids = {e.get("id") for e in root.iter()}
    assert "the-path" in ids and "axes_1" in ids


def test_save_figure_refuses_unknown_extension_and_unwritable_path(tmp_path):
    fig = new_figure(2, 2)
    for name in ("f.jpg", "f", "f.png.bak"):
        with pytest.raises(ValueError, match=r"unknown figure format.*\.png, \.pdf or \.svg"):
            save_figure(fig, tmp_path / name)
    assert not list(tmp_path.iterdir())
    assert figure_format("a/b.Svg") == "svg"
    (tmp_path / "file").write_text("")
    with pytest.raises(OSError, match="cannot write figure to .*file/f.png"):
        save_figure(fig, tmp_path / "file" / "f.png")
    with pytest.raises(TypeError, match="WorldMap or a World message"):
        draw_world(fig.add_subplot(), {"width": 1})
    with pytest.raises(ValueError, match="must be positive"):
        new_figure(0, 3)


@pytest.mark.system
def test_importing_the_plot_code_does_not_import_matplotlib():
    code = (
        "import sys, agents.cli, agents.recorder.plot, agents.planner.draw, agents.demo.demo\n"
        "print('matplotlib' in sys.modules)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"
