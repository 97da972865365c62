"""The renderer draws the floor layer of a world's surfaces (issue 22): a world without
regions renders as before, byte for byte; the floor layer's regions (``both`` and ``floor``,
not ``map``-only) show their looks, with their boundaries where the homography puts them;
the cached static scene is keyed by the surfaces."""

from __future__ import annotations

import dataclasses
import hashlib
import os
import subprocess
import sys

import cv2
import numpy as np
import pytest
from support import ROOT

from agents.sim import floor_look
from agents.sim.render import CameraModel, render_frame
from common.robot import load_robot
from common.world import Obstacle, WorldMap, load_world
from common.world_surfaces import Layer, SurfaceRegion

R3 = load_robot("terresoro3")

# SHA-256 of frames rendered by agents/sim/render.py as of commit 9bb2089 (before the floor
# layer was drawn), with the same calls as _golden_frames: the mat must keep its bytes.
# Made with these versions: another OpenCV or numpy may round a blur or a draw otherwise.
BEFORE_VERSIONS = {"opencv": "5.1.0", "numpy": "2.4.6"}
BEFORE = {
    "world1": "2b5a289a44016320bc2a4522a462bec58229f45f87341a77f6b23e4d0bdefc10",
    "world1 surface=default": "2b5a289a44016320bc2a4522a462bec58229f45f87341a77f6b23e4d0bdefc10",
    "world1 surface=black_mat, three limbs": (
        "a4714628e2712b5eea4f3c4a22b88d3f3db2560574eb92d87822656ba115c908"
    ),
    "strip3 without its regions, three limbs": (
        "470fac23a22a8746125a504377da587a5c89bb597624edb2dd4c8075e29ff829"
    ),
    "no world": "bf48a55eb3e1fc3f1e1f11dd3e01e53a1a1eed113904a8dd5614f4864303a7f5",
}


def _golden_frames() -> dict[str, np.ndarray]:
    cam = CameraModel.default()
    w1 = load_world("world1")
    strip = dataclasses.replace(load_world("strip3"), surfaces=[])
    rng = np.random.default_rng
    return {
        "world1": render_frame(w1, (1.0, 0.5, 0.3), 5, cam, rng(42)),
        "world1 surface=default": render_frame(
            dataclasses.replace(w1, surface="default"), (1.0, 0.5, 0.3), 5, cam, rng(42)
        ),
        "world1 surface=black_mat, three limbs": render_frame(
            dataclasses.replace(w1, surface="black_mat"),
            (0.9, 0.6, -0.4),
            3,
            cam,
            rng(7),
            robot=R3,
        ),  # fmt: skip
        "strip3 without its regions, three limbs": render_frame(
            strip, (0.7, 0.574, 0.0), 3, cam, rng(7), robot=R3
        ),
        "no world": render_frame(None, (0.4, 0.4, 1.0), 1, cam, rng(1)),
    }


def test_a_world_without_regions_renders_as_before_byte_for_byte():
    now = {"opencv": cv2.__version__, "numpy": np.__version__}
    if now != BEFORE_VERSIONS:
        pytest.skip(f"the pinned frames were made with {BEFORE_VERSIONS}, this is {now}")
    got = {k: hashlib.sha256(v.tobytes()).hexdigest() for k, v in _golden_frames().items()}
    assert got == BEFORE


def _floor_frame(world, cam=None, seed=0, **kw):
    """A frame of the floor alone: the robot off the image, no tether."""
    cam = cam or CameraModel.default()
    return render_frame(world, (-5.0, -5.0, 0.0), 1, cam, np.random.default_rng(seed),
                        tether=False, **kw)  # fmt: skip


def _hsv_at(img, cam, pts, r=4):
    """Median HSV in a (2r+1)^2 pixel box around each world point."""
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    out = []
    for u, v in np.round(cam.world_to_pixel(pts)).astype(int):
        out.append(np.median(hsv[v - r : v + r + 1, u - r : u + r + 1].reshape(-1, 3), axis=0))
    return np.array(out)


def _is_mat(hsv) -> bool:
    return hsv[2] < 95


def _is_whiteboard(hsv) -> bool:
    return hsv[2] > 170 and hsv[1] < 20


def _is_carpet(hsv) -> bool:
    return 8 <= hsv[0] <= 18 and 35 <= hsv[1] <= 75 and 95 < hsv[2] < 170


def test_the_floor_layer_shows_whiteboard_and_carpet():
    cam = CameraModel.default()
    strip = _floor_frame(load_world("strip3"), cam)  # whiteboard x 0.9-1.1 over the mat
    a, b, c = _hsv_at(strip, cam, [[1.0, 0.57], [0.7, 0.57], [1.5, 0.3]])
    assert _is_whiteboard(a) and _is_mat(b) and _is_mat(c)
    patch = load_world("patch3_carpet")
    (x0, y0), (x1, y1) = patch.surfaces[0].corners()[0], patch.surfaces[0].corners()[2]
    img = _floor_frame(patch, cam)
    inside, outside = _hsv_at(img, cam, [[(x0 + x1) / 2, (y0 + y1) / 2], [0.5, 0.3]])
    assert _is_carpet(inside) and _is_mat(outside)
    # A carpet floor with a mat patch: the other way round.
    img = _floor_frame(load_world("patch3_mat"), cam)
    inside, outside = _hsv_at(img, cam, [[(x0 + x1) / 2, (y0 + y1) / 2], [0.5, 0.3]])
    assert _is_mat(inside) and _is_carpet(outside)


def test_a_map_only_region_is_not_drawn_the_floor_only_one_is():
    """wrongmap3: the map says whiteboard over the band, the floor is carpet: the camera
    sees carpet (what the robot walks on)."""
    cam = CameraModel.default()
    world = load_world("wrongmap3")
    band = _hsv_at(_floor_frame(world, cam), cam, [[1.0, 0.57]])[0]
    assert _is_carpet(band) and not _is_whiteboard(band)
    # Only the map-only region left: nothing on the floor, the frame is the mat's.
    map_only = dataclasses.replace(world, surfaces=[r for r in world.surfaces if r.on("map")])
    bare = dataclasses.replace(world, surfaces=[])
    assert np.array_equal(_floor_frame(map_only, cam), _floor_frame(bare, cam))


def test_boundaries_lie_where_the_homography_puts_them():
    """The whiteboard strip's edges, found along image rows as the brightness's midpoint,
    within half a pixel of the edges projected through the camera's homography."""
    cam = CameraModel.default()
    world = load_world("strip3")
    x_lo, x_hi = world.surfaces[0].corners()[0][0], world.surfaces[0].corners()[2][0]
    img = _floor_frame(world, cam, noise=0.0, flicker=0.0)
    grey = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY).astype(float)
    for y in (0.3, 0.57, 0.85):
        row_v = int(round(cam.world_to_pixel([[1.0, y]])[0][1]))
        row = grey[row_v]
        for x_edge, rising in ((x_lo, True), (x_hi, False)):
            u_true = cam.world_to_pixel([[x_edge, y]])[0][0]
            u0 = int(u_true) - 6
            seg = row[u0 : u0 + 13]
            lo, hi = np.median(seg[:4]), np.median(seg[-4:])
            if not rising:
                lo, hi = hi, lo
            mid = (lo + hi) / 2
            # The sub-pixel crossing of the midpoint on the steep part of the edge.
            k = int(np.argmax(seg >= mid)) if rising else int(np.argmax(seg <= mid))
            u_cross = u0 + k - 1 + (mid - seg[k - 1]) / (seg[k] - seg[k - 1])
            assert abs(u_cross - u_true) < 0.5, (y, x_edge, u_cross, u_true)


def test_the_last_region_wins_and_the_floors_own_surface_fills_the_rest():
    cam = CameraModel.default()
    both = [
        SurfaceRegion("carpet", Obstacle(1.0, 0.57, 0.3, 0.3, 0.0)),
        SurfaceRegion("whiteboard", Obstacle(1.2, 0.57, 0.2, 0.2, 0.0), Layer.FLOOR),
    ]
    world = WorldMap("overlap", 2.0412288, 1.1481912, surface="black_mat", surfaces=both)
    a, b, c = _hsv_at(_floor_frame(world, cam), cam, [[0.85, 0.57], [1.2, 0.57], [1.8, 0.3]])
    assert _is_carpet(a) and _is_whiteboard(b) and _is_mat(c)
    reordered = dataclasses.replace(world, surfaces=both[::-1])
    b2 = _hsv_at(_floor_frame(reordered, cam), cam, [[1.2, 0.57]])[0]
    assert _is_carpet(b2)


def test_the_scene_cache_is_keyed_by_the_surfaces():
    """The same world (name, size, obstacles, goal) with and without regions, and with a
    region of another surface, gives three scenes, in any order."""
    cam = CameraModel.default()
    strip = load_world("strip3")
    bare = dataclasses.replace(strip, surfaces=[])
    carpet = dataclasses.replace(
        strip, surfaces=[dataclasses.replace(strip.surfaces[0], surface="carpet")]
    )
    first = [_floor_frame(w, cam) for w in (bare, strip, carpet)]
    again = [_floor_frame(w, cam) for w in (carpet, strip, bare)][::-1]
    for x, y in zip(first, again, strict=True):
        assert np.array_equal(x, y)
    assert not np.array_equal(first[0], first[1])
    assert not np.array_equal(first[1], first[2])
    assert _is_whiteboard(_hsv_at(first[1], cam, [[1.0, 0.57]])[0])
    assert _is_carpet(_hsv_at(first[2], cam, [[1.0, 0.57]])[0])


def test_a_look_changed_at_run_time_is_another_scene(monkeypatch):
    cam = CameraModel.default()
    world = load_world("strip3")
    before = _floor_frame(world, cam)
    monkeypatch.setitem(
        floor_look.LOOKS, "whiteboard", floor_look.FloorLook((90, 103, 118), 3.0, 3, 7.0, True)
    )
    assert not np.array_equal(_floor_frame(world, cam), before)


def test_other_surface_names_look_the_same_on_every_run():
    """A name not in the table gets its colour from a checksum, not from Python's salted
    hash: another interpreter with another hash seed gives the same look."""
    code = (
        "from agents.sim.floor_look import floor_look; print(floor_look('ice'), floor_look('tape'))"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONHASHSEED": "12345"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True, cwd=ROOT).stdout.strip()  # fmt: skip
    assert out == f"{floor_look.floor_look('ice')} {floor_look.floor_look('tape')}"
    assert floor_look.floor_look("ice") != floor_look.floor_look("tape")


@pytest.mark.parametrize("name", ["whiteboard", "carpet", "ice"])
def test_a_surfaced_scene_is_deterministic(name):
    cam = CameraModel.default()
    world = WorldMap("one", 2.0412288, 1.1481912, surface="black_mat",
                     surfaces=[SurfaceRegion(name, Obstacle(1.0, 0.57, 0.4, 0.3, 0.0))])  # fmt: skip
    a = render_frame(world, (1.0, 0.5, 0.3), 5, cam, np.random.default_rng(3))
    from agents.sim import render

    render._cache.clear()
    b = render_frame(world, (1.0, 0.5, 0.3), 5, cam, np.random.default_rng(3))
    assert np.array_equal(a, b)
