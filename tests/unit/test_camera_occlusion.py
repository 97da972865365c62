"""Localizer under occlusion on compressed frames (issue 16): the robot along real tracked
trajectories, fingers, a hand and a second cable over its markers, frames through OpenCV's
mp4v VideoWriter or JPEG at webcam quality and back. Targets on frames with two markers in
view: a pose on >= 99%, RMSE within 2 mm / 1.5 deg, no identity swap, no pose off by more
than 10 mm or 10 deg. One marker left: a flagged pose the supervisor does not plan from."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.camera_scenes import (
    Cover,
    Scene,
    format_summary,
    mixed_covers,
    real_trajectory,
    run,
    summary,
)

from agents.camera.calibration import load_calibration
from agents.camera.localizer import Localizer
from agents.planner.supervisor import Supervisor
from agents.sim.render import CameraModel
from common import messages
from common.config import CameraSection
from common.gaits import load_library
from common.world import load_world

_TRAJ: dict[str, np.ndarray] = {}


@pytest.fixture
def traj(reference):
    """Gait runs B then E (3000 frames), read once."""
    if "BE" not in _TRAJ:
        _TRAJ["BE"] = real_trajectory(reference, 3000)
    return _TRAJ["BE"]


def _scene(traj, covers, seed):
    return Scene(load_world("world1"), traj, covers, CameraModel.default(), seed=seed)


def _check_targets(results):
    """The issue's targets, per class of frames (0, 1, 2 markers covered)."""
    s = summary(results)
    print(format_summary(s))
    for key in ("0", "1", "2"):
        v = s[key]
        assert v["pose"] >= 0.99, f"{key} covered: a pose on {100 * v['pose']:.1f}% of frames"
        assert v["pos_rmse_mm"] <= 2.0 and v["head_rmse_deg"] <= 1.5, (key, v)
    for key, v in s.items():
        assert v["swaps"] == 0, f"{key} covered: {v['swaps']} frames with swapped identities"
        if v["pose"] > 0:
            assert v["pos_max_mm"] <= 10 and v["head_max_deg"] <= 10, (key, v)
    return s


@pytest.mark.slow
def test_fingers_hand_and_cable_on_mp4v_video(traj):
    """1200 frames of gait runs B/E through mp4v: one finger for seconds, two fingers, a
    hand's edge or a cable over two neighbours for up to a second, hand-overs. With the
    old rule (a blob under 0.6 of its marker's area is covered) this scene loses the pose
    on ~8% of the frames with two markers covered."""
    results = run(_scene(traj[700:1900], mixed_covers(1200, seed=2), seed=2), _localizer())
    s = _check_targets(results)
    assert s["2"]["frames"] >= 200 and s["1"]["frames"] >= 300, "the scene must cover markers"


@pytest.mark.slow
def test_hand_over_on_webcam_jpeg(traj):
    """Hand-overs, JPEG at quality 75: a finger on one marker for 2 s, then a hand over the
    two next ones for a second while the finger lifts, for each marker in turn."""
    covers = []
    for n, i in enumerate((0, 1, 2, 3, 1)):
        k = 20 + 110 * n
        covers += [
            Cover("finger", (i,), k, 60),
            Cover("hand", ((i + 1) % 4, (i + 2) % 4), k + 57, 30, margin=0.002),
        ]
    results = run(_scene(traj[1400:1980], covers, seed=4), _localizer(), how="jpeg")
    s = _check_targets(results)
    assert s["2"]["frames"] >= 120


def _localizer():
    return Localizer(load_calibration(), CameraSection())


def test_one_marker_flagged_then_reacquired_from_two_blobs(traj):
    """A hand over three markers: poses flagged (markers_seen 1, three reconstructed);
    then all four covered: lost; then two come back: re-acquired from two blobs by the
    nearest-neighbour rule from the last pose, with their identities. A fresh localizer
    shown the same two blobs gives no pose (nothing to tell them apart)."""
    covers = [
        Cover("hand", (1, 2, 3), 30, 70, ramp=1),  # frames 30-99: marker 0 alone
        Cover("finger", (0,), 60, 60, ramp=1),  # 60-119: with the hand, all four
        Cover("hand", (2, 3), 100, 40, ramp=1),  # 100-139: markers 0, 1 come back at 120
    ]
    loc = _localizer()
    results = run(_scene(traj[200 : 160 + 200], covers, seed=5), loc, how="jpeg")
    by_k = {r.k: r for r in results}
    events = [e.kind for e in loc.take_events()]
    one = [by_k[k] for k in range(31, 59)]
    assert all(r.est is not None and r.est.markers_seen == 1 for r in one)
    assert all(sorted(r.est.reconstructed) == [1, 2, 3] for r in one)
    worst = max(r.errors()[0] for r in one)
    print(f"one marker, {len(one)} frames: worst position error {1000 * worst:.1f} mm")
    assert worst < 0.01, "a flagged pose still follows the marker"
    assert all(by_k[k].est is None for k in range(62, 99)), "all four covered: no pose"
    back = [by_k[k] for k in range(121, 139)]
    assert all(r.est is not None and r.est.markers_seen == 2 for r in back)
    assert all(sorted(r.est.reconstructed) == [2, 3] and not r.swapped() for r in back)
    assert max(r.errors()[0] for r in back) < 0.003
    assert max(r.errors()[1] for r in back) < math.radians(3)
    assert events[:3] == ["tracking_degraded", "tracking_lost", "tracking_reacquired"]
    scene = _scene(traj[200:360], covers, seed=5)
    fresh = _localizer()
    assert fresh.step(scene.frame(125), 0.0) is None


def test_supervisor_does_not_plan_from_a_degraded_pose():
    world = load_world("world3")
    sup = Supervisor(None, load_library("published"))
    sup.set_goal((0.95, 0.6), 0.0)
    sup.on_world(world.to_message(), 0.1)
    one = messages.Pose(x=0.2, y=0.6, theta=0.0, markers_seen=1, reconstructed=[1, 2, 3])
    assert sup.on_pose(one, 0.2) == []
    assert sup.mode == "planning" and "pose" in sup.reason and sup.degraded_poses == 1
    out = sup.on_pose(messages.Pose(x=0.2, y=0.6, theta=0.0, markers_seen=2), 0.3)
    assert sup.mode == "executing" and any(isinstance(m, messages.Plan) for m in out)


def test_occlusion_scene_coverage_is_geometric(traj):
    """The scenes' covered fractions: a finger fully over its marker, a hand's edge leaving
    the other markers clear, a cable across two neighbours covering about half of each."""
    scene = _scene(
        traj[:100],
        [
            Cover("finger", (0,), 0, 30),
            Cover("hand", (1, 2), 30, 30),
            Cover("cable", (2, 3), 60, 30),
        ],
        seed=0,
    )
    np.testing.assert_allclose(scene.coverage(10), [1, 0, 0, 0])
    np.testing.assert_allclose(scene.coverage(45), [0, 1, 1, 0])
    cov = scene.coverage(75)
    assert cov[0] == 0 and cov[1] == 0 and 0.3 < cov[2] < 0.7 and 0.3 < cov[3] < 0.7
    assert scene.coverage(95).tolist() == [0, 0, 0, 0]
