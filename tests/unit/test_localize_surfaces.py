"""The camera on the floor's surfaces (issue 22): the renderer draws the floor layer, each
surface with its look (agents/sim/floor_look.py), and the camera's segmentation must hold over
a white board and a brown carpet as over the black mat, as it must on the real floor.

Real OpenCV on rendered frames: the localizer's error with the robot on each shipped surface
and straddling a boundary stays within the mat's tolerances of the existing localization
tests (tests/unit/test_camera_localize.py and test_localize_three_limb.py: position RMSE
<= 2 mm, heading RMSE <= 0.5 deg, detected centroids p99 < 0.3 px), for the four-limb robot
(four markers) and the three-limb robot (six); and world detection (obstacles and goal from
the first frame) finds the same obstacles and goal on a world with regions as without."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from support.marker_use import tether_over, wander

from agents.camera.calibration import load_calibration
from agents.camera.localizer import Localizer
from agents.camera.world_detect import detect_world
from agents.sim.render import CameraModel, marker_points, render_frame, robot_marker_layout
from common.config import CameraSection
from common.robot import load_robot
from common.world import Obstacle, WorldMap, load_world
from common.world_surfaces import Layer, SurfaceRegion

W, H = 2.0412288, 1.1481912
# Every shipped surface a band across the floor, over the black mat (the floor's own).
BANDS = ("whiteboard", "carpet", "default", "slippery", "lopsided", "rough")
BAND_W = W / (len(BANDS) + 1)
R4, R3 = load_robot(), load_robot("terresoro3")


def _band_x(k: int) -> float:
    """The centre x of band ``k`` (0: the mat at the left, then BANDS in order)."""
    return BAND_W * (k + 0.5)


def _bands_world() -> WorldMap:
    regions = [
        SurfaceRegion(name, Obstacle(_band_x(k + 1), H / 2, BAND_W / 2, H / 2, 0.0))
        for k, name in enumerate(BANDS)
    ]
    return WorldMap("bands", W, H, surface="black_mat", surfaces=regions)


@pytest.fixture(scope="module")
def scene():
    return _bands_world(), CameraModel.default(), load_calibration()


def _angle_err(a: float, b: float) -> float:
    return abs(math.remainder(a - b, 2 * math.pi))


def _localize(world, cam, cal, robot, centre, n: int, seed: int) -> dict:
    """Errors of the localizer over ``n`` frames of ``world`` with the hub around ``centre``."""
    rng = np.random.default_rng(seed)
    layout = robot_marker_layout(cam.marker_layout, robot)
    path = wander(rng, centre, n)
    loc = Localizer(cal, CameraSection(), robot=robot, initial_heading=float(path[0][2]))
    pos, head, px, lost, swaps = [], [], [], 0, 0
    for k, pose in enumerate(path):
        kw = tether_over(cam, pose, layout, rng)
        state = int(rng.integers(1, robot.n_states + 1))
        img = render_frame(world, pose, state, cam, rng, robot=robot, **kw)
        est = loc.step(img, float(k))
        if est is None:
            lost += 1
            continue
        mk = marker_points(pose, layout)
        d = np.linalg.norm(est.markers[:, None] - mk[None], axis=2)
        swaps += bool(np.any(np.argmin(d, axis=1) != np.arange(len(layout))))
        truth_px = cam.world_to_pixel(mk)
        msg = est.to_message()
        px += [math.dist(p, truth_px[i]) for i, p in enumerate(msg.markers_px) if p]
        pos.append(math.hypot(est.x - pose[0], est.y - pose[1]))
        head.append(_angle_err(est.theta, pose[2]))
    return {"pos": pos, "head": head, "px": px, "lost": lost, "swaps": swaps}


def _rmse(errors) -> float:
    return math.sqrt(np.mean(np.square(errors)))


def _summary(r: dict) -> str:
    return (
        f"position RMSE {1000 * _rmse(r['pos']):.3f} mm, heading {math.degrees(_rmse(r['head'])):.3f}"
        f" deg, centroid p99 {np.percentile(r['px'], 99):.3f} px, lost {r['lost']}"
    )


def _shows_surface(world, mat, cam, centre) -> bool:
    """Whether ``world``'s frames differ from the mat's within 12 cm of ``centre`` (most
    pixels: the robot stands on another look; the default surface is the mat itself)."""
    kw = {"tether": False, "robot": None}
    a = render_frame(world, (-5.0, -5.0, 0.0), 1, cam, np.random.default_rng(0), **kw)
    b = render_frame(mat, (-5.0, -5.0, 0.0), 1, cam, np.random.default_rng(0), **kw)
    vv, uu = np.mgrid[0 : cam.height, 0 : cam.width]
    xy = cam.pixel_to_world(np.column_stack([uu.ravel(), vv.ravel()]))
    near = (np.hypot(xy[:, 0] - centre[0], xy[:, 1] - centre[1]) < 0.12).reshape(vv.shape)
    return bool(np.mean(np.any(a != b, axis=2)[near]) > 0.4)


def _compare(robot, cases, world, cam, cal, frames: int, seed: int) -> None:
    """Each case on ``world`` and on the same floor without regions (the mat, today's
    frames), the same frames and noise: per case no worse than the mat (the floor is the only
    difference: the hub's surroundings show the surface, see ``_shows_surface``), no identity
    swap, centroids no less sharp; over all the cases the existing tests' bounds (position
    RMSE <= 2 mm, heading RMSE <= 0.5 deg, as those tests take them over a whole run)."""
    mat = dataclasses.replace(world, surfaces=[])
    pos, head, px = [], [], []
    for k, (case, centre) in enumerate(cases):
        got = _localize(world, cam, cal, robot, centre, frames, seed + k)
        ref = _localize(mat, cam, cal, robot, centre, frames, seed + k)
        assert _shows_surface(world, mat, cam, centre) == (case != "on default")
        print(f"{robot.name} {case}: {_summary(got)}; on the mat {_summary(ref)}")
        where = f"{robot.name} {case}"
        assert got["swaps"] == 0 and got["lost"] <= ref["lost"], where
        assert _rmse(got["pos"]) <= _rmse(ref["pos"]) * 1.05 + 1e-5, where
        assert _rmse(got["head"]) <= _rmse(ref["head"]) * 1.05 + 1e-4, where
        assert np.percentile(got["px"], 99) <= np.percentile(ref["px"], 99) * 1.05 + 0.01, where
        pos += got["pos"]
        head += got["head"]
        px += got["px"]
    print(
        f"{robot.name}, every case: position RMSE {1000 * _rmse(pos):.3f} mm, heading RMSE "
        f"{math.degrees(_rmse(head)):.3f} deg over {len(pos)} poses, centroids p99 "
        f"{np.percentile(px, 99):.3f} px, max {max(px):.3f} px"
    )

    assert 1000 * _rmse(pos) <= 2.0
    assert math.degrees(_rmse(head)) <= 0.5


# (case, the hub's centre): on each band's middle, and straddling the boundaries with the mat,
# between the whiteboard and the carpet, and between the carpet and the default mat.
def _cases():
    out = [(f"on {name}", (_band_x(k + 1), 0.55)) for k, name in enumerate(BANDS)]
    out += [
        ("black_mat|whiteboard", (BAND_W * 1.0, 0.45)),
        ("whiteboard|carpet", (BAND_W * 2.0, 0.6)),
        ("carpet|default", (BAND_W * 3.0, 0.4)),
    ]
    return out


@pytest.mark.slow  # 4-7 s each: 9 cases x 120 frames, each beside the mat's
@pytest.mark.parametrize("robot", [R4, R3], ids=["four-limb", "three-limb"])
def test_localization_on_every_surface_is_within_the_mats(scene, robot):
    world, cam, cal = scene
    _compare(robot, _cases(), world, cam, cal, frames=120, seed=100)


def test_localization_on_a_whiteboard_a_carpet_and_their_boundary(scene):
    """The fast lane's share: both robots on the whiteboard, the carpet and their boundary,
    fewer frames."""
    world, cam, cal = scene
    cases = [c for c in _cases() if c[0] in ("on whiteboard", "on carpet", "whiteboard|carpet")]
    for robot in (R4, R3):
        _compare(robot, cases, world, cam, cal, frames=30, seed=7)


def test_world_detection_finds_the_same_obstacles_and_goal_over_regions():
    """world1's obstacles and goal, detected from one frame, on the mat and with a carpet
    under one obstacle, a whiteboard under the goal and a boundary across another obstacle
    (and a map-only region, which the floor does not show)."""
    plain = load_world("world1")
    ob0, ob1 = plain.obstacles[0], plain.obstacles[1]
    gx, gy = plain.goal
    regions = [
        SurfaceRegion("carpet", Obstacle(ob0.cx, ob0.cy, 0.15, 0.5, 0.0)),
        SurfaceRegion("whiteboard", Obstacle(gx, gy, 0.2, 0.15, 0.0)),
        SurfaceRegion("rough", Obstacle(ob1.cx + 0.3, ob1.cy, 0.3, 0.4, 0.0)),  # edge at cx
        SurfaceRegion("carpet", Obstacle(1.6, 0.4, 0.2, 0.2, 0.0), Layer.MAP),
    ]
    surfaced = dataclasses.replace(plain, surface="black_mat", surfaces=regions)
    cam, cal, cfg = CameraModel.default(), load_calibration(), CameraSection()
    seen = {}
    for name, world in (("mat", plain), ("regions", surfaced)):
        img = render_frame(world, (0.2, 0.3, 0.0), 1, cam, np.random.default_rng(0))
        seen[name] = detect_world(img, cal, cfg)
    a, b = seen["mat"].grid.occupied, seen["regions"].grid.occupied
    res = seen["regions"].grid.resolution
    ys, xs = np.nonzero(a != b)
    differ = np.column_stack([(xs + 0.5) * res, (ys + 0.5) * res])
    print(f"occupied cells: mat {int(a.sum())}, regions {int(b.sum())}, differing {len(differ)}")
    assert a.sum() > 0 and len(differ) <= 0.02 * a.sum()
    # Cells that differ are edge cells: outside every obstacle, within 1.5 cells of one (the
    # anti-aliased edge blends the pink with the floor's look, over the mat or a region).
    for x, y in differ:
        assert not any(ob.contains(x, y) for ob in plain.obstacles), (x, y)
        assert min(float(ob.distance(x, y)) for ob in plain.obstacles) <= 1.5 * res, (x, y)
    for ob in plain.obstacles:
        assert seen["regions"].in_obstacle(ob.cx, ob.cy)
    assert seen["regions"].goal is not None
    assert math.dist(seen["regions"].goal, seen["mat"].goal) < 0.002
    assert math.dist(seen["regions"].goal, plain.goal) < 0.005
    # Nothing but the obstacles: no cell occupied far from every obstacle.
    ys, xs = np.nonzero(b)
    pts = np.column_stack([(xs + 0.5) * res, (ys + 0.5) * res])
    near = np.zeros(len(pts), bool)
    for ob in plain.obstacles:
        near |= ob.contains(pts[:, 0], pts[:, 1], margin=1.5 * res)
    assert near.all()
