"""The three-limb robot in the camera: the renderer draws its three limbs and six markers
(the robot description's layout), and the localizer fits that layout, identities from the
geometry (inner and outer markers) and continuity (the hub is 3-fold symmetric), within
the four-limb tests' accuracy (tests/unit/test_camera_localize.py: position RMSE <= 2 mm,
heading RMSE <= 0.5 deg at 640x480 with the tether over markers)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.camera.calibration import load_calibration
from agents.camera.localizer import Localizer, layout_symmetry
from agents.camera.markers import find_blobs
from agents.sim.render import (
    COLORS,
    MARKER_LAYOUT,
    CameraModel,
    marker_points,
    render_frame,
    robot_marker_layout,
)
from common.config import CameraSection
from common.robot import load_robot
from common.world import load_world

R3 = load_robot("terresoro3")
LAYOUT = R3.markers()


@pytest.fixture(scope="module")
def scene():
    return load_world("world1"), CameraModel.default(), load_calibration()


def _angle_err(a: float, b: float) -> float:
    return abs(math.remainder(a - b, 2 * math.pi))


def _occlude(cam, pose, which, width=0.012):
    """The tether laid over markers ``which`` of the six, then straight out from the hub."""
    mk = marker_points(pose, LAYOUT)
    hub = cam.world_to_pixel([pose[:2]])[0]
    last = cam.world_to_pixel([mk[which[-1]]])[0]
    return {
        "tether_via": [tuple(mk[i]) for i in which],
        "tether_anchor": tuple(hub + 1000.0 * (last - hub)),
        "tether_width": width,
    }


def _is_body(img, cam, pt) -> bool:
    u, v = np.round(cam.world_to_pixel([pt])[0]).astype(int)
    return bool(np.abs(img[v, u].astype(int) - COLORS["body"]).max() < 60)


def test_the_renderer_draws_three_limbs_and_six_markers(scene):
    world, cam, cal = scene
    pose = (1.0, 0.55, 0.0)
    assert robot_marker_layout(cam.marker_layout, R3) == R3.marker_layout
    assert robot_marker_layout(cam.marker_layout, load_robot()) == tuple(MARKER_LAYOUT)
    relaxed = render_frame(world, pose, 1, cam, np.random.default_rng(0), tether=False, robot=R3)
    blobs = find_blobs(relaxed, CameraSection().marker_hsv_low, CameraSection().marker_hsv_high)
    assert len(blobs) == 6
    truth = cam.world_to_pixel(marker_points(pose, LAYOUT))
    got = np.array([[b.u, b.v] for b in blobs])
    d = np.linalg.norm(got[:, None] - truth[None], axis=2)
    assert d.min(axis=0).max() < 0.3  # every marker found where it was drawn, sub-pixel
    # Limbs 120 degrees apart, limb 1 along +x: relaxed limbs reach 10 cm out, none at 90 deg.
    for deg, limb in ((0, True), (120, True), (240, True), (90, False), (180, False)):
        a = math.radians(deg)
        assert _is_body(relaxed, cam, (1.0 + 0.1 * math.cos(a), 0.55 + 0.1 * math.sin(a))) is limb
    # State 5 = 100: limb 1 curled (short), limbs 2 and 3 relaxed.
    curled = render_frame(world, pose, 5, cam, np.random.default_rng(0), tether=False, robot=R3)
    assert not _is_body(curled, cam, (1.1, 0.55))
    assert _is_body(curled, cam, (1.0 - 0.05, 0.55 + 0.1 * math.sin(math.radians(120))))
    with pytest.raises(ValueError, match=r"state 9 is not in 1\.\.8"):
        render_frame(world, pose, 9, cam, robot=R3)


def test_the_localizer_takes_the_robots_layout_and_sees_its_symmetry(scene):
    _, _, cal = scene
    assert layout_symmetry(LAYOUT) == 3 and layout_symmetry(MARKER_LAYOUT) == 1
    loc = Localizer(cal, CameraSection(), robot=R3)
    np.testing.assert_allclose(loc.layout, LAYOUT)
    assert loc.symmetry == 3
    four = Localizer(cal, CameraSection(), robot=load_robot())
    np.testing.assert_allclose(four.layout, MARKER_LAYOUT)  # the calibration's, as before
    assert four.symmetry == 1


def _trajectory(rng, n):
    """A continuous wander with turn bursts (over 360 deg in all), as gaits move the hub."""
    pose = np.array([0.4, 0.35, 0.3])
    out = []
    for k in range(n):
        turn = 0.06 if (k // 40) % 3 == 1 else rng.normal(0, 0.01)
        step = rng.normal(0, 0.002, 2) + 0.002 * np.array([math.cos(pose[2]), math.sin(pose[2])])
        pose = pose + [step[0], step[1], turn]
        pose[0] = min(max(pose[0], 0.15), 1.85)
        pose[1] = min(max(pose[1], 0.15), 1.0)
        out.append(pose.copy())
    return out


def test_three_limb_frames_give_poses_within_the_four_limb_accuracy(scene):
    """400 frames along a continuous path that turns several times through 120 deg (where
    the symmetric layout maps onto itself), the tether over one or two markers on 20% of
    them and a blackout with every marker hidden: every pose within the four-limb tests'
    bounds and no marker's identity swapped."""
    world, cam, cal = scene
    rng = np.random.default_rng(11)
    loc = Localizer(cal, CameraSection(), robot=R3, initial_heading=0.3)
    pos_err, head_err, seen, swaps, lost = [], [], [], 0, 0
    total_turn = 0.0
    path = _trajectory(rng, 400)
    for k, pose in enumerate(path):
        kw = {}
        if 200 <= k < 204:
            kw = _occlude(cam, pose, [0, 1, 2, 3, 4, 5], width=0.05)  # all six hidden
        elif rng.random() < 0.2:
            i = int(rng.integers(0, 6))
            kw = _occlude(cam, pose, [i] if rng.random() < 0.5 else [i, (i + 1) % 6])
        img = render_frame(world, pose, int(rng.integers(1, 9)), cam, rng, robot=R3, **kw)
        est = loc.step(img, float(k))
        if k:
            total_turn += abs(pose[2] - path[k - 1][2])
        if est is None:
            lost += 1
            continue
        mk = marker_points(pose, LAYOUT)
        d = np.linalg.norm(est.markers[:, None] - mk[None], axis=2)
        swaps += bool(np.any(np.argmin(d, axis=1) != np.arange(6)))
        seen.append(est.markers_seen)
        pos_err.append(math.hypot(est.x - pose[0], est.y - pose[1]))
        head_err.append(_angle_err(est.theta, pose[2]))
    pos_rmse = 1000 * math.sqrt(np.mean(np.square(pos_err)))
    head_rmse = math.degrees(math.sqrt(np.mean(np.square(head_err))))
    seen = np.array(seen)
    print(
        f"three limbs: position RMSE {pos_rmse:.3f} mm, heading RMSE {head_rmse:.3f} deg, "
        f"markers seen {np.bincount(seen, minlength=7).tolist()}, lost {lost} frames, "
        f"turned {math.degrees(total_turn):.0f} deg in all"
    )
    assert math.degrees(total_turn) > 360
    assert swaps == 0
    assert lost <= 6
    assert np.sum(seen < 6) >= 50, "the tether must really hide markers"
    assert pos_rmse <= 2.0
    assert head_rmse <= 0.5


def test_a_symmetric_hub_is_acquired_at_the_heading_nearest_the_track(scene):
    """One frame gives the three-limb heading only modulo 120 deg: the first acquisition
    takes the one nearest ``initial_heading``, a re-acquisition the one nearest the track."""
    world, cam, cal = scene
    pose = (1.0, 0.5, math.radians(100))
    img = render_frame(world, pose, 1, cam, np.random.default_rng(1), tether=False, robot=R3)
    est = Localizer(cal, CameraSection(), robot=R3).step(img)
    assert math.degrees(_angle_err(est.theta, pose[2] - 2 * math.pi / 3)) < 0.5  # -20 deg
    loc = Localizer(cal, CameraSection(), robot=R3, initial_heading=math.radians(90))
    assert math.degrees(_angle_err(loc.step(img).theta, pose[2])) < 0.5
    # Lost for a few frames while the robot turns 50 deg: re-acquired at the nearest heading.
    for k in range(3):
        dark = render_frame(
            world, pose, 1, cam, np.random.default_rng(k), robot=R3,
            **_occlude(cam, pose, [0, 1, 2, 3, 4, 5], width=0.05),
        )  # fmt: skip
        assert loc.step(dark) is None
    turned = (1.02, 0.5, math.radians(150))
    img = render_frame(world, turned, 1, cam, np.random.default_rng(5), tether=False, robot=R3)
    est = loc.step(img)
    assert math.degrees(_angle_err(est.theta, turned[2])) < 0.5
