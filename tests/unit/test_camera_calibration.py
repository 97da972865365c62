"""Calibration: floor points, scale, checkerboard; files; refusing ill-conditioned input."""

from __future__ import annotations

import json
import math
import subprocess

import cv2
import numpy as np
import pytest
from support import ROOT, terresoro_cmd

from adapters.foxglove.projection import ProjectionError, load_projection
from agents.camera.calibration import (
    CalibrationError,
    board_floor_points,
    calibrate_intrinsics,
    from_points,
    from_scale,
    load_calibration,
)
from agents.sim.render import CameraModel, RenderError
from common.calibration_file import DEFAULT_CALIBRATION


def _floor_points(cam: CameraModel, n: int = 8, seed: int = 0):
    rng = np.random.default_rng(seed)
    world = np.column_stack([rng.uniform(0.05, 2.0, n), rng.uniform(0.05, 1.1, n)])
    return cam.world_to_pixel(world), world


def test_points_recover_the_homography(tmp_path):
    cam = CameraModel.default()
    px, world = _floor_points(cam)
    px_noisy = px + np.random.default_rng(1).normal(0, 0.2, px.shape)
    cal = from_points(px_noisy, world, 640, 480)
    assert cal.rms_px < 0.5
    test = np.array([[0.2, 0.2], [1.8, 1.0], [1.0, 0.6]])
    err = np.linalg.norm(cal.pixel_to_world(cam.world_to_pixel(test)) - test, axis=1)
    assert err.max() < 0.002  # m
    path = cal.save(tmp_path / "cal.json")
    again = load_calibration(path)
    np.testing.assert_allclose(again.H, cal.H / cal.H[2, 2])
    assert again.method == "homography" and (again.width, again.height) == (640, 480)


def test_points_refused_with_reason():
    cam = CameraModel.default()
    px, world = _floor_points(cam)
    with pytest.raises(CalibrationError, match="at least 4"):
        from_points(px[:3], world[:3], 640, 480)
    line = np.column_stack([np.linspace(0.1, 1.9, 6), np.full(6, 0.5)])
    with pytest.raises(CalibrationError, match="collinear"):
        from_points(cam.world_to_pixel(line), line, 640, 480)
    bad = world.copy()
    bad[3] += [0.4, -0.3]  # one point typed wrong
    with pytest.raises(CalibrationError, match="point #4"):
        from_points(px, bad, 640, 480)
    with pytest.raises(CalibrationError, match="pixel points but"):
        from_points(px, world[:5], 640, 480)


def test_horizon_inside_the_image_is_refused():
    # A homography whose horizon (w = 0) crosses the image: no valid floor mapping.
    H = np.array([[300.0, 0, 320], [0, 300.0, 240], [0, 1.0, 1.0]])
    cam = CameraModel(640, 480, H)
    world = np.array([[0.0, -0.5], [1, -0.5], [1, 0.4], [0, 0.4], [0.5, 0.0]])
    with pytest.raises(CalibrationError, match="horizon"):
        from_points(cam.world_to_pixel(world), world, 640, 480)


def test_scale_like_the_paper():
    cal = from_scale(1.06314, (0, 1080), 1920, 1080)
    np.testing.assert_allclose(
        cal.pixel_to_world([[0, 1080], [1000, 80]]), [[0, 0], [1.06314, 1.06314]]
    )
    assert cal.floor_size() == pytest.approx((1920 * 1.06314e-3, 1080 * 1.06314e-3))
    with pytest.raises(CalibrationError, match="positive"):
        from_scale(-1, (0, 0), 640, 480)


@pytest.mark.parametrize(
    "edit, match",
    [
        ({"format": "other"}, "'format'"),
        ({"width": "640"}, "'width'"),
        ({"homography": [[1, 0], [0, 1]]}, "'homography' must be 3x3"),
        ({"homography": None}, "intrinsics-only"),
        ({"homography": [[0, 0, 0], [0, 0, 0], [0, 0, 0]]}, "singular"),
        ({"marker_layout": [[0.1]]}, "marker_layout"),
        ({"floor": [-1, 2]}, "'floor'"),
    ],
)
def test_bad_calibration_files(tmp_path, edit, match):
    data = json.loads(load_calibration().path and open(load_calibration().path).read())
    data.update(edit)
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(data))
    with pytest.raises(CalibrationError, match=match):
        load_calibration(p)


def _edited_default(path, edit: dict):
    """The shipped calibration file with ``edit`` applied, written to ``path``."""
    data = json.loads(DEFAULT_CALIBRATION.read_text())
    data.update(edit)
    path.write_text(json.dumps(data))
    return path


def _refused_alike(path) -> str:
    """The text the camera, the view and the sim's camera model refuse ``path`` with (the
    same text from all three)."""
    with pytest.raises(CalibrationError) as camera:
        load_calibration(path)
    with pytest.raises(ProjectionError) as view:
        load_projection(path)
    with pytest.raises(CalibrationError) as sim:
        CameraModel.from_file(path)
    assert str(view.value) == str(sim.value) == str(camera.value)
    return str(camera.value)


@pytest.mark.parametrize(
    "edit, field",
    [
        ({"format": "other"}, "'format'"),
        ({"width": 5}, "'width'"),
        ({"height": True}, "'height'"),
        ({"homography": None}, "intrinsics-only"),
        ({"homography": [[1, 0], [0, 1]]}, "'homography' must be 3x3"),
        ({"homography": [[1, 0, 0], [0, 1, 0], [0, 0, "1"]]}, "'homography' must be a 3x3 list"),
        ({"homography": [[1, 0, 0], [0, 1, 0], [0, 0, float("nan")]]}, "non-finite"),
        ({"camera_matrix": [[600, 0, 320], [0, 600, 240]]}, "'camera_matrix'"),
        (
            {"camera_matrix": [[600, 0, 320], [0, 600, 240], [0, 0, 1]], "dist_coeffs": [0.1]},
            "'dist_coeffs'",
        ),
        ({"marker_layout": [[0.1, 0.0]]}, "'marker_layout' needs at least 2"),
        ({"marker_layout": [[0.1, "0"], [0, 0]]}, "'marker_layout' must be"),
        ({"floor": [2.0]}, "'floor'"),
        ({"marker_radius": "0.01"}, "'marker_radius'"),
    ],
)
def test_a_bad_file_gives_the_same_error_to_the_camera_the_view_and_the_sim(tmp_path, edit, field):
    p = _edited_default(tmp_path / "bad.json", edit)
    text = _refused_alike(p)
    assert text.startswith(f"calibration file {p}: ") and field in text


@pytest.mark.parametrize(
    "H, reason",
    [
        ([[0, 0, 0], [0, 0, 0], [0, 0, 0]], "the homography is singular"),
        ([[1, 0, 0], [0, 1, 0], [0, 0, 1e-10]], "the homography is ill-conditioned"),
        # Its horizon (w = 0) crosses the image: the top rows would map to infinity.
        (
            [[300.0, 0, 320], [0, 300.0, 240], [0, 1.0, 1.0]],
            "the floor's horizon crosses the image",
        ),
    ],
)
def test_an_unusable_homography_is_refused_by_the_camera_the_view_and_the_sim(tmp_path, H, reason):
    p = _edited_default(tmp_path / "unusable.json", {"homography": H})
    assert _refused_alike(p).startswith(f"calibration file {p}: {reason}")


def test_the_sim_refuses_a_lens_file_it_cannot_draw(tmp_path):
    K = [[600.0, 0, 320], [0, 600.0, 240], [0, 0, 1]]
    p = _edited_default(tmp_path / "lens.json", {"camera_matrix": K})
    assert CameraModel.from_file(p).width == 640  # intrinsics alone draw the same
    _edited_default(p, {"camera_matrix": K, "dist_coeffs": [-0.2, 0.05, 0.001, -0.001, 0.0]})
    load_calibration(p)  # a good file for the camera
    with pytest.raises(RenderError, match=f"calibration file {p}: has lens distortion"):
        CameraModel.from_file(p)


def test_an_unreadable_file_gives_the_same_error_to_the_camera_the_view_and_the_sim(tmp_path):
    p = tmp_path / "x.json"
    for text in ("{not json", "[1, 2]", None):
        if text is None:
            p.unlink()
        else:
            p.write_text(text)
        assert str(p) in _refused_alike(p)


def test_a_lens_file_projects_alike_through_the_camera_and_the_view(tmp_path):
    data = json.loads(DEFAULT_CALIBRATION.read_text())
    data["camera_matrix"] = [[600.0, 0, 320], [0, 600.0, 240], [0, 0, 1]]
    data["dist_coeffs"] = [[-0.2, 0.05, 0.001, -0.001, 0.0]]  # OpenCV's (1, 5) shape
    p = tmp_path / "lens.json"
    p.write_text(json.dumps(data))
    cal, proj = load_calibration(p), load_projection(p)
    assert cal.dist.tolist() == proj.dist == [-0.2, 0.05, 0.001, -0.001, 0.0]
    pts = [(0.1, 0.1), (1.0, 0.6), (1.9, 1.05)]
    np.testing.assert_allclose(proj.to_pixels(pts), cal.world_to_pixel(pts), atol=1e-9)
    q = np.column_stack([pts, np.ones(3)]) @ cal.H.T
    pinhole = q[:, :2] / q[:, 2:]
    assert np.abs(cal.world_to_pixel(pts) - pinhole).max() > 1  # the lens moved them


def test_unreadable_calibration_files(tmp_path):
    p = tmp_path / "x.json"
    p.write_text("{not json")
    with pytest.raises(CalibrationError, match="not valid JSON"):
        load_calibration(p)
    with pytest.raises(CalibrationError, match="cannot read"):
        load_calibration(tmp_path / "missing.json")


def _board_views(K, pattern=(7, 5), square=0.03, n=8):
    """Synthetic checkerboard photos: a board texture warped by K [r1 r2 t] per view."""
    cols, rows = pattern[0] + 1, pattern[1] + 1
    ppm = 1000  # texture pixels per metre
    sq = int(square * ppm)
    tex = np.full(((rows + 2) * sq, (cols + 2) * sq), 255, np.uint8)
    for r in range(rows):
        for c in range(cols):
            if (r + c) % 2 == 0:
                tex[(r + 1) * sq : (r + 2) * sq, (c + 1) * sq : (c + 2) * sq] = 0
    # texture pixel -> board metres (origin at the first inner corner)
    T = np.array([[1 / ppm, 0, -2 * square], [0, 1 / ppm, -2 * square], [0, 0, 1]])
    rng = np.random.default_rng(5)
    views = []
    for _ in range(n):
        rvec = rng.uniform(-0.35, 0.35, 3)
        R, _ = cv2.Rodrigues(rvec)
        t = np.array([rng.uniform(-0.08, 0.0), rng.uniform(-0.06, 0.0), rng.uniform(0.45, 0.6)])
        H = K @ np.column_stack([R[:, 0], R[:, 1], t]) @ T
        views.append(cv2.warpPerspective(tex, H, (640, 480), borderValue=255))
    return views


def test_checkerboard_intrinsics_and_floor_homography():
    K = np.array([[600.0, 0, 320], [0, 600.0, 240], [0, 0, 1]])
    views = _board_views(K)
    Kest, dist, rms, used = calibrate_intrinsics(views, (7, 5), 0.03)
    assert used >= 6 and rms < 0.5
    assert Kest[0, 0] == pytest.approx(600, rel=0.03)
    assert Kest[0, 2] == pytest.approx(320, abs=15)
    px, world = board_floor_points(views[0], (7, 5), 0.03, origin=(0.5, 0.4, 0.0))
    assert len(px) == 35 and world[0] == pytest.approx([0.5, 0.4])
    cal = from_points(px, world, 640, 480, K=Kest, dist=dist)
    assert cal.rms_px < 0.5
    with pytest.raises(CalibrationError, match="found in 0"):
        calibrate_intrinsics([np.full((480, 640), 128, np.uint8)] * 3, (7, 5), 0.03)


@pytest.mark.system
def test_calibrate_cli_points_and_refusal(tmp_path):
    cam = CameraModel.default()
    px, world = _floor_points(cam, 5)
    args = []
    for (u, v), (x, y) in zip(px, world, strict=True):
        args += ["--point", f"{u},{v}={x},{y}"]
    out = tmp_path / "cal.json"
    r = subprocess.run(
        terresoro_cmd(
            "camera", "calibrate", "points", *args, "--size", "640x480", "--out", str(out)
        ),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    assert load_calibration(out).rms_px < 0.01
    line = [f"{100 + 50 * i},{200}={0.1 * i},{0.5}" for i in range(4)]
    r = subprocess.run(
        terresoro_cmd(
            "camera",
            "calibrate",
            "points",
            *sum([["--point", p] for p in line], []),
            "--size",
            "640x480",
            "--out",
            str(tmp_path / "bad.json"),
        ),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "collinear" in r.stderr
    assert not (tmp_path / "bad.json").exists()
    assert math.isfinite(load_calibration(out).metres_per_pixel())


def test_lens_distortion_round_trip(tmp_path):
    K = np.array([[600.0, 0, 320], [0, 600.0, 240], [0, 0, 1]])
    dist = np.array([-0.25, 0.08, 0.0, 0.0, 0.0])
    cam = CameraModel.default()
    world = np.array([[0.1, 0.1], [1.9, 0.2], [1.8, 1.0], [0.2, 1.05], [1.0, 0.55], [0.6, 0.8]])
    ideal = cam.world_to_pixel(world)
    # What a lens with this distortion would show: distort the ideal pixels.
    norm = np.column_stack([ideal, np.ones(len(ideal))]) @ np.linalg.inv(K).T
    seen, _ = cv2.projectPoints(norm, np.zeros(3), np.zeros(3), K, dist)
    seen = seen.reshape(-1, 2)
    assert np.abs(seen - ideal).max() > 3  # the distortion is not negligible
    cal = from_points(seen, world, 640, 480, K=K, dist=dist)
    assert cal.rms_px < 0.05
    np.testing.assert_allclose(cal.pixel_to_world(seen), world, atol=1e-4)
    np.testing.assert_allclose(cal.world_to_pixel(world), seen, atol=0.02)
    again = load_calibration(cal.save(tmp_path / "k.json"))
    np.testing.assert_allclose(again.pixel_to_world(seen), world, atol=1e-4)
