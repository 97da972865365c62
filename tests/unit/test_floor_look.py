"""Each floor look stays clear of the camera's HSV ranges (agents/sim/floor_look.py): the
look's own pixels are in no default range (marker, obstacle, goal of
``common.config.CameraSection``; the orange body as the renderer's tests segment it) with a
margin in saturation, and on frames with the sensor's noise the camera segments nothing on
the bare floor: no marker blob, no obstacle cell, no goal."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from agents.camera.calibration import load_calibration
from agents.camera.markers import find_blobs
from agents.camera.world_detect import detect_world
from agents.sim.floor_look import LOOKS, FloorLook, floor_look
from agents.sim.render import COLORS, CameraModel, render_frame
from common.config import CameraSection
from common.world import WorldMap

CFG = CameraSection()
RANGES = {
    "marker": (CFG.marker_hsv_low, CFG.marker_hsv_high),
    "obstacle": (CFG.obstacle_hsv_low, CFG.obstacle_hsv_high),
    "goal": (CFG.goal_hsv_low, CFG.goal_hsv_high),
    "body": ([5, 150, 150], [22, 255, 255]),  # tests/unit/test_render.py's orange
}
SHIPPED = [n for n in LOOKS if n]
OTHERS = ["ice", "tape", "concrete", "grass", "blue_foam"]  # names not in the table


def _world(surface: str) -> WorldMap:
    return WorldMap("floor", 2.0412288, 1.1481912, surface=surface)


def _floor(surface: str, **kw) -> np.ndarray:
    """A frame of the whole floor of ``surface``: the robot off the image, no tether."""
    return render_frame(_world(surface), (-5.0, -5.0, 0.0), 1, CameraModel.default(),
                        kw.pop("rng", np.random.default_rng(0)), tether=False, **kw)  # fmt: skip


def _in_range(img: np.ndarray) -> dict[str, int]:
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    return {
        k: int(np.count_nonzero(cv2.inRange(hsv, np.uint8(lo), np.uint8(hi))))
        for k, (lo, hi) in RANGES.items()
    }


def test_the_ranges_checked_are_the_cameras_defaults():
    # The lowest saturation any range accepts: a floor under it by a margin passes none.
    assert min(lo[1] for lo, _ in RANGES.values()) == 80
    assert CFG.marker_hsv_low == [100, 120, 60] and CFG.goal_hsv_low == [45, 80, 60]


@pytest.mark.parametrize("name", SHIPPED + OTHERS)
def test_a_looks_own_pixels_are_in_no_range(name):
    """The static scene (no sensor noise, no flicker): no pixel in any range, saturation at
    most 65 (every range asks 80 or more), on the floor and in its darker surround."""
    img = _floor(name, noise=0.0, flicker=0.0)
    assert _in_range(img) == dict.fromkeys(RANGES, 0)
    sat = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)[..., 1]
    assert sat.max() <= 65, f"{name}: saturation up to {sat.max()}"


@pytest.mark.parametrize("name", SHIPPED)
def test_the_shipped_looks_stay_out_of_every_range_under_sensor_noise(name):
    """With the renderer's sensor noise and flicker, three frames each: at most a stray
    pixel or three a frame in a range, as on the mat of before (whose darkest noise pixels
    reach the goal's range about once a frame), never a blob (below)."""
    for seed in range(3):
        got = _in_range(_floor(name, rng=np.random.default_rng(seed)))
        assert max(got.values()) <= 3, (name, seed, got)


@pytest.mark.parametrize("name", SHIPPED + OTHERS)
def test_the_camera_segments_nothing_on_a_bare_floor(name):
    cal = load_calibration()
    for seed in range(2):
        img = _floor(name, rng=np.random.default_rng(seed))
        assert find_blobs(img, CFG.marker_hsv_low, CFG.marker_hsv_high) == []
        seen = detect_world(img, cal, CFG)
        assert not seen.grid.occupied.any() and seen.goal is None, name


def test_the_checks_bite_a_floor_at_the_markers_blue():
    """A look the camera would take for markers fails the checks above: a saturated blue."""
    from agents.sim import floor_look as fl

    blue = FloorLook((200, 110, 40), 6.0, 8, 2.5, multiplicative=True)
    try:
        fl.LOOKS["blue_tiles"] = blue
        img = _floor("blue_tiles")
        assert _in_range(img)["marker"] > 1000
        assert find_blobs(img, CFG.marker_hsv_low, CFG.marker_hsv_high, max_area=1e7)
    finally:
        del fl.LOOKS["blue_tiles"]


def test_other_names_get_muted_looks_of_their_own():
    looks = {n: floor_look(n) for n in OTHERS}
    assert len({lk.bgr for lk in looks.values()}) >= 4  # names tell apart, mostly
    for n, lk in looks.items():
        hsv = cv2.cvtColor(np.uint8([[lk.bgr]]), cv2.COLOR_BGR2HSV)[0, 0]
        assert hsv[1] <= 35 and 100 <= hsv[2] <= 160, (n, hsv)
    assert floor_look("black_mat") is floor_look("default") is floor_look("")
    assert floor_look("black_mat").bgr == COLORS["mat"]  # the renderer's mat colour of before
