"""Camera settings checked at load (issue 15), the loud warning and exit status when frames
give no pose, and the colour picker on real rendered frames."""

from __future__ import annotations

import subprocess

import cv2
import numpy as np
import pytest
from support import ROOT, terresoro_cmd, wait_until

from agents.camera.calibration import load_calibration
from agents.camera.colour_pick import sample_region, suggest_bounds
from agents.camera.localizer import Localizer
from agents.camera.markers import find_blobs
from agents.camera.pose_rate import PoseRate
from agents.sim.render import MARKER_LAYOUT, CameraModel, marker_points, render_frame
from common.config import CameraSection, ConfigError, load_config
from common.world import load_world

POSE = (1.0, 0.5, 0.3)


@pytest.mark.parametrize(
    "override, message",
    [
        (
            "marker_hsv_low=[200, 120, 60]",
            r"'camera.marker_hsv_low'.*hue must be 0-179.*200 degrees is 100",
        ),
        ("marker_hsv_high=[130, 256, 255]", r"'camera.marker_hsv_high'.*saturation must be 0-255"),
        (
            "marker_hsv_high=[130, 255, 99999999999]",
            r"'camera.marker_hsv_high'.*value must be 0-255",
        ),
        ("obstacle_hsv_low=[-1, 80, 80]", r"'camera.obstacle_hsv_low'.*hue must be 0-179"),
        ("goal_hsv_high=[85, 255]", r"'camera.goal_hsv_high'.*\[hue, saturation, value\]"),
        ("marker_hsv_low=[170, 120, 60]", r"lower hue bound 170 is above the upper one 130.*wrap"),
        ("width=0", r"'camera.width' = 0 is out of range: must be >= 1 and <= 16384 px"),
        ("fps=inf", r"'camera.fps' = inf is out of range: must be > 0"),
        ("gate=-0.01", r"'camera.gate'.*must be > 0 and <= 1 m"),
        ("max_residual=0", r"'camera.max_residual'"),
        ("partial_area=1.5", r"'camera.partial_area' = 1.5.*<= 1"),
        ("marker_max_area=2", r"'camera.marker_max_area' = 2.0.*>= 6"),
        ("world_resolution=0", r"'camera.world_resolution'"),
        ("reopen_interval=0", r"'camera.reopen_interval'"),
        ("exposure=nan", r"'camera.exposure' must be a finite number"),
        ("marker_layout=[[0.0, 0.0]]", r"'camera.marker_layout' needs at least 2 markers"),
        ("marker_layout=[[0.0, 0.0], [3.0, 0.0]]", r"'camera.marker_layout\[1\]'.*-1..1"),
    ],
)
def test_every_camera_setting_is_checked_at_load(override, message):
    with pytest.raises(ConfigError, match=message):
        load_config(overrides=[f"camera.{override}"])


def test_defaults_pass_and_a_file_value_is_checked_too(tmp_path):
    load_config(overrides=[]).camera.check()
    f = tmp_path / "terresoro.toml"
    f.write_text("[camera]\nmarker_hsv_low = [200, 120, 60]\nmarker_hsv_high = [240, 255, 255]\n")
    with pytest.raises(ConfigError, match="hue must be 0-179"):
        load_config(f)


def test_a_section_built_in_code_is_checked_by_the_localizer():
    """No OverflowError from numpy's uint8 conversion: the range error, naming the key."""
    with pytest.raises(ConfigError, match="'camera.marker_hsv_high'.*value must be 0-255"):
        Localizer(load_calibration(), CameraSection(marker_hsv_high=[130, 255, 300]))


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    """A 30-frame mp4v clip of the robot; the last 20 frames black."""
    world, cam = load_world("world1"), CameraModel.default()
    rng = np.random.default_rng(0)
    path = tmp_path_factory.mktemp("clip") / "run.mp4"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (640, 480))
    for k in range(30):
        img = render_frame(world, (1.0 + 0.001 * k, 0.5, 0.3), 1, cam, rng)
        w.write(img if k < 10 else np.zeros_like(img))
    w.release()
    return path


def _localize(clip, tmp_path, *sets):
    args = ["localize", str(clip), "--out", str(tmp_path / "p.jsonl")]
    for s in sets:
        args += ["--set", s]
    return subprocess.run(
        terresoro_cmd(*args), cwd=ROOT, capture_output=True, text=True, timeout=60
    )


@pytest.mark.system
def test_localize_says_loudly_when_most_or_all_frames_give_no_pose(clip, tmp_path):
    r = _localize(clip, tmp_path)
    assert r.returncode == 0, r.stderr
    assert "warning: only 10 of 30 frames (33%) gave a pose" in r.stderr
    assert "0-179" in r.stderr  # the hint says where to look
    # Bounds that match nothing (a valid range, just the wrong colour): exit 1.
    r = _localize(clip, tmp_path, "camera.marker_hsv_low=[20, 250, 250]")
    assert r.returncode == 1 and "error: no frame gave a pose" in r.stderr, r.stderr
    # A hue in degrees: refused before any frame, naming the key (exit 2).
    r = _localize(clip, tmp_path, "camera.marker_hsv_low=[200, 120, 60]")
    assert r.returncode == 2 and "'camera.marker_hsv_low'" in r.stderr and "0-179" in r.stderr
    assert "Traceback" not in r.stderr and "Overflow" not in r.stderr
    r = _localize(clip, tmp_path, "camera.marker_hsv_high=[130, 255, 300]")
    assert r.returncode == 2 and "value must be 0-255" in r.stderr and "Traceback" not in r.stderr


def test_pose_rate_warns_once_per_spell():
    rate = PoseRate(window=10)
    assert [rate.add(True) for _ in range(10)] == [None] * 10
    msgs = [rate.add(False) for _ in range(20)]
    assert sum(m is not None for m in msgs) == 1
    assert "of 10 recent frames" in next(m for m in msgs if m) and rate.share == 0.0
    for _ in range(9):
        rate.add(True)
    assert not rate.warned  # recovered: 90% of the window
    assert sum(rate.add(False) is not None for _ in range(10)) == 1


@pytest.mark.system
def test_camera_agent_reports_few_poses_on_the_bus(bus_config, router):
    """A real camera agent on a real router fed black frames: a ``few_poses`` warning event
    and the status's ``warning`` and ``recent_pose_share``."""
    from agents.camera.agent import CameraAgent
    from common.bus import Bus
    from common.config import Config

    events = []
    with Bus(bus_config) as listener:
        listener.subscribe("events", events.append)
        agent = CameraAgent(Config(), bus=Bus(bus_config))
        try:
            black = np.zeros((480, 640, 3), np.uint8)
            for k in range(100):
                agent.process(black, float(k))
            st = agent.status()
            assert st["recent_pose_share"] == 0.0 and "0 of 100 recent frames" in st["warning"]
            wait_until(lambda: [e for e in events if e.kind == "few_poses"], what="few_poses")
        finally:
            agent.close()


def _frame_and_markers():
    cam = CameraModel.default()
    img = render_frame(load_world("world1"), POSE, 1, cam, np.random.default_rng(3))
    return img, cam.world_to_pixel(marker_points(POSE, MARKER_LAYOUT))


def test_bounds_suggested_from_a_marker_region_find_the_four_markers():
    img, px = _frame_and_markers()
    u, v = px[0]
    low, high = suggest_bounds(sample_region(img, (u - 3, v - 3, u + 4, v + 4)))
    section = CameraSection(marker_hsv_low=low, marker_hsv_high=high)
    section.check()
    blobs = find_blobs(img, low, high)
    assert len(blobs) == 4
    found = np.array([(b.u, b.v) for b in blobs])
    assert np.max(np.min(np.linalg.norm(found[:, None] - px[None], axis=2), axis=0)) < 0.5
    with pytest.raises(ValueError, match="no pixel with saturation"):
        sample_region(np.full_like(img, 128), (10, 10, 20, 20))


@pytest.mark.system
def test_pick_command_prints_hsv_and_bounds(tmp_path):
    img, px = _frame_and_markers()
    path = tmp_path / "frame.png"
    cv2.imwrite(str(path), img)
    at = [f"--at={u:.0f},{v:.0f}" for u, v in px]
    r = subprocess.run(
        terresoro_cmd("camera", "pick", str(path), *at, "--save", str(tmp_path / "copy.png")),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    assert "marker_hsv_low = [" in r.stdout and "the frame has 4 blob(s)" in r.stdout
    assert np.array_equal(cv2.imread(str(tmp_path / "copy.png")), img)
    r = subprocess.run(
        terresoro_cmd("camera", "pick", str(path), "--at=700,3"),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "outside the 640x480 image" in r.stderr
