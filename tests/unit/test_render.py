"""The overhead-scene renderer: determinism, geometry through the homography, colours that
the camera's default HSV ranges separate, curled limbs, a tether that really occludes."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from agents.sim.render import (
    DEFAULT_CALIBRATION,
    MARKER_LAYOUT,
    CameraModel,
    RenderError,
    marker_points,
    render_frame,
)
from common.config import CameraSection
from common.world import Polygon, WorldMap, load_world


@pytest.fixture(scope="module")
def world():
    return load_world("world1")


def _mask(img, low, high):
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    return cv2.inRange(hsv, np.array(low, np.uint8), np.array(high, np.uint8))


def test_deterministic_for_a_seed(world):
    cam = CameraModel.default()
    a = render_frame(world, (1.0, 0.5, 0.3), 5, cam, np.random.default_rng(42))
    b = render_frame(world, (1.0, 0.5, 0.3), 5, cam, np.random.default_rng(42))
    c = render_frame(world, (1.0, 0.5, 0.3), 5, cam, np.random.default_rng(43))
    assert a.shape == (480, 640, 3) and a.dtype == np.uint8
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)  # noise differs


def test_shipped_camera_file_matches_the_layout_constant():
    data = json.loads(DEFAULT_CALIBRATION.read_text())
    assert data["marker_layout"] == [list(p) for p in MARKER_LAYOUT]
    cam = CameraModel.default()
    assert (cam.width, cam.height) == (640, 480)
    # The floor's corners are inside the image; the homography has perspective.
    corners = cam.world_to_pixel([[0, 0], [2.0412288, 0], [2.0412288, 1.1481912], [0, 1.1481912]])
    assert np.all(corners >= 0) and np.all(corners[:, 0] < 640) and np.all(corners[:, 1] < 480)
    assert abs(cam.H[2, 0]) + abs(cam.H[2, 1]) > 1e-6
    np.testing.assert_allclose(cam.pixel_to_world(cam.world_to_pixel([[0.3, 0.7]])), [[0.3, 0.7]])


def test_markers_obstacles_and_goal_where_the_homography_puts_them(world):
    cam = CameraModel.default()
    cfg = CameraSection()
    pose = (1.3, 0.4, -0.7)
    img = render_frame(world, pose, 1, cam, np.random.default_rng(0), tether=False)
    blue = _mask(img, cfg.marker_hsv_low, cfg.marker_hsv_high)
    n, _, stats, cents = cv2.connectedComponentsWithStats(blue)
    assert n - 1 == 4
    truth = cam.world_to_pixel(marker_points(pose))
    for c in cents[1:]:
        assert np.min(np.linalg.norm(truth - c, axis=1)) < 0.5
    pink = _mask(img, cfg.obstacle_hsv_low, cfg.obstacle_hsv_high)
    for ob in world.obstacles:
        u, v = cam.world_to_pixel([[ob.cx, ob.cy]])[0].round().astype(int)
        assert pink[v, u] == 255
    green = _mask(img, cfg.goal_hsv_low, cfg.goal_hsv_high)
    u, v = cam.world_to_pixel([world.goal])[0].round().astype(int)
    assert green[v, u] == 255
    # Nothing orange, pink or green passes for a marker.
    assert np.count_nonzero(blue) < 200


def test_polygon_obstacles_are_drawn_and_detected():
    from agents.camera.calibration import load_calibration
    from agents.camera.world_detect import detect_world

    ell = Polygon(((0.8, 0.2), (1.0, 0.2), (1.0, 0.8), (0.6, 0.8), (0.6, 0.65), (0.8, 0.65)))
    w = WorldMap("ell", 2.0412288, 1.1481912, [ell], goal=(1.6, 0.5))
    cam = CameraModel.default()
    img = render_frame(w, (0.3, 0.3, 0.0), 1, cam, np.random.default_rng(0), tether=False)
    seen = detect_world(img, load_calibration(), CameraSection())
    # The camera's occupancy grid holds the L (arm and bar) but not its notch.
    assert seen.in_obstacle(0.9, 0.4) and seen.in_obstacle(0.7, 0.72)
    assert not seen.in_obstacle(0.7, 0.4)


def test_curled_limbs_are_drawn_curled(world):
    cam = CameraModel.default()
    orange = ([5, 150, 150], [22, 255, 255])
    pose = (1.0, 0.6, 0.0)
    relaxed = render_frame(world, pose, 1, cam, np.random.default_rng(0), tether=False)
    # State 9 = 1000: only limb 1 (along body +x) curled.
    curled = render_frame(world, pose, 9, cam, np.random.default_rng(0), tether=False)
    a, b = _mask(relaxed, *orange), _mask(curled, *orange)
    assert np.count_nonzero(b) < np.count_nonzero(a)
    tip = cam.world_to_pixel([[pose[0] + 0.10, pose[1]]])[0].round().astype(int)
    assert a[tip[1], tip[0]] == 255 and b[tip[1], tip[0]] == 0
    side = cam.world_to_pixel([[pose[0], pose[1] + 0.10]])[0].round().astype(int)
    assert a[side[1], side[0]] == 255 and b[side[1], side[0]] == 255  # limb 2 unchanged


def test_tether_occludes_markers(world):
    cam = CameraModel.default()
    cfg = CameraSection()
    pose = (0.8, 0.5, 0.2)
    mk = marker_points(pose)
    img = render_frame(
        world, pose, 1, cam, np.random.default_rng(0), tether_via=[tuple(mk[0])], tether_width=0.02
    )
    blue = _mask(img, cfg.marker_hsv_low, cfg.marker_hsv_high)
    u, v = cam.world_to_pixel(mk[:1])[0].round().astype(int)
    assert blue[v - 2 : v + 3, u - 2 : u + 3].max() == 0  # marker 0 hidden
    u, v = cam.world_to_pixel(mk[2:3])[0].round().astype(int)
    assert blue[v, u] == 255  # marker 2 still visible
    # The tether reaches the image edge.
    dark = cv2.inRange(img, (0, 0, 0), (40, 40, 40))
    edge = np.concatenate([dark[0], dark[-1], dark[:, 0], dark[:, -1]])
    assert edge.max() == 255


def test_other_resolutions_and_bad_input(world):
    cam = CameraModel.default().scaled(1920, 1080)
    img = render_frame(world, (1.0, 0.5, 0.0), 1, cam, np.random.default_rng(0))
    assert img.shape == (1080, 1920, 3)
    with pytest.raises(RenderError, match="pose"):
        render_frame(world, (1.0, float("nan"), 0.0), 1, cam)
    with pytest.raises(ValueError, match="state 17"):
        render_frame(world, (1.0, 0.5, 0.0), 17, cam)
    with pytest.raises(RenderError, match="3x3"):
        CameraModel(640, 480, np.eye(2))
    bare = render_frame(None, (0.2, 0.2, 0.0), 1, CameraModel.default())
    assert bare.shape == (480, 640, 3)
