"""Localizer on rendered frames of known scenes (real OpenCV, the sim's renderer):
accuracy with noise, blur, perspective and a tether over the markers; identities along a
real trajectory; Arun's fit; bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.camera_scenes import real_trajectory

from agents.camera.calibration import load_calibration
from agents.camera.localizer import LocalizeError, Localizer
from agents.camera.rigid import planar_fit, rigid_fit
from agents.sim.render import MARKER_LAYOUT, CameraModel, marker_points, render_frame
from common.config import CameraSection, ConfigError
from common.world import load_world


@pytest.fixture(scope="module")
def scene():
    return load_world("world1"), CameraModel.default(), load_calibration()


def _angle_err(a: float, b: float) -> float:
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


def _occlude(cam, pose, which, width=0.012):
    """Tether keyword arguments that lay the tether over markers ``which`` (one, or two
    neighbours) and then straight out, away from the hub, so no other marker is covered."""
    mk = marker_points(pose, MARKER_LAYOUT)
    hub = cam.world_to_pixel([pose[:2]])[0]
    last = cam.world_to_pixel([mk[which[-1]]])[0]
    anchor = tuple(hub + 1000.0 * (last - hub))
    return {
        "tether_via": [tuple(mk[i]) for i in which],
        "tether_anchor": anchor,
        "tether_width": width,
    }


def _random_occlusion(cam, pose, rng):
    i = int(rng.integers(0, 4))
    which = [i] if rng.random() < 0.5 else [i, (i + 1) % 4]
    return _occlude(cam, pose, which)


def test_default_calibration_agrees_with_renderer(scene):
    _, cam, cal = scene
    np.testing.assert_allclose(cal.marker_layout, MARKER_LAYOUT)
    assert (cal.width, cal.height) == (cam.width, cam.height)
    pts = np.array([[0.1, 0.1], [1.9, 1.0], [1.0, 0.5]])
    np.testing.assert_allclose(cal.world_to_pixel(pts), cam.world_to_pixel(pts), atol=1e-9)


@pytest.mark.slow  # over 2 s: the full suite runs it, the fast lane does not
def test_accuracy_over_the_floor_with_occlusion(scene):
    """Position RMSE <= 2 mm, heading RMSE <= 0.5 deg at 640x480 over the 2 m x 1.1 m floor,
    with the tether laid over 1 or 2 markers on 20% of the frames."""
    world, cam, cal = scene
    rng = np.random.default_rng(7)
    loc = Localizer(cal, CameraSection())
    pos_err, head_err, occluded, seen = [], [], 0, []
    px_err = []  # detected centroids against the rendered markers (px)
    pose = np.array([0.3, 0.3, 0.0])
    for k in range(400):
        # Wander over the whole floor: big steps every 20 frames (re-acquisition), small
        # steps between (tracking).
        if k % 20 == 0:
            pose = np.array(
                [
                    rng.uniform(0.12, world.width - 0.12),
                    rng.uniform(0.12, world.height - 0.12),
                    rng.uniform(-math.pi, math.pi),
                ]
            )
        else:
            pose = pose + [rng.normal(0, 0.002), rng.normal(0, 0.002), rng.normal(0, 0.01)]
        kw = {}
        if k % 20 != 0 and rng.random() < 0.2:
            kw = _random_occlusion(cam, pose, rng)
            occluded += 1
        img = render_frame(world, pose, int(rng.integers(1, 17)), cam, rng, **kw)
        est = loc.step(img, float(k))
        assert est is not None, f"frame {k}: no pose"
        assert est.stamp == float(k)
        seen.append(est.markers_seen)
        # The pose carries the pixel centroid of each marker it measured, where the renderer
        # drew that marker; [] for the reconstructed ones.
        truth_px = cam.world_to_pixel(marker_points(pose, MARKER_LAYOUT))
        msg = est.to_message()
        assert [i for i, p in enumerate(msg.markers_px) if not p] == msg.reconstructed
        px_err += [math.dist(p, truth_px[i]) for i, p in enumerate(msg.markers_px) if p]
        pos_err.append(math.hypot(est.x - pose[0], est.y - pose[1]))
        head_err.append(_angle_err(est.theta, pose[2]))
    pos_rmse = 1000 * math.sqrt(np.mean(np.square(pos_err)))
    head_rmse = math.degrees(math.sqrt(np.mean(np.square(head_err))))
    seen = np.array(seen)
    print(
        f"position RMSE {pos_rmse:.3f} mm, heading RMSE {head_rmse:.3f} deg, "
        f"markers seen histogram {np.bincount(seen, minlength=5).tolist()}, "
        f"detected centroid error p99 {np.percentile(px_err, 99):.3f} px, "
        f"max {max(px_err):.3f} px"
    )
    assert len(px_err) == int(np.sum(seen))
    # Sub-pixel (the few worst, under a pixel, are blobs that something partly covers).
    assert np.percentile(px_err, 99) < 0.3 and max(px_err) < 1.5
    assert occluded >= 50
    assert np.sum(seen < 4) >= 50, "the tether must really hide markers"
    assert np.sum(seen == 2) >= 5, "some frames must have only two markers"
    assert pos_rmse <= 2.0
    assert head_rmse <= 0.5


@pytest.mark.slow
def test_no_identity_swap_along_a_real_trajectory(scene, reference):
    """3000 frames along measured hub motion, with the tether's natural occlusions, extra
    occlusions, and two spells with every marker hidden (tracking lost, re-acquired)."""
    world, cam, cal = scene
    traj = real_trajectory(reference)
    assert len(traj) == 3000
    rng = np.random.default_rng(3)
    loc = Localizer(cal, CameraSection())
    states = [16, 7, 5, 11, 14]
    lost = swaps = 0
    worst_heading = 0.0
    for k, pose in enumerate(traj):
        kw = {}
        mk = marker_points(pose, MARKER_LAYOUT)
        if 1000 <= k < 1010 or 2200 <= k < 2205:
            kw = _occlude(cam, pose, [0, 1, 2, 3], width=0.03)  # all four hidden
        elif rng.random() < 0.2:
            kw = _random_occlusion(cam, pose, rng)
        img = render_frame(world, pose, states[(k // 14) % 5], cam, rng, **kw)
        est = loc.step(img, k / 30.0)
        if est is None:
            lost += 1
            continue
        # Identity: every reported marker must be nearest to the true marker of its number.
        d = np.linalg.norm(est.markers[:, None] - mk[None], axis=2)
        if np.any(np.argmin(d, axis=1) != np.arange(4)):
            swaps += 1
        worst_heading = max(worst_heading, _angle_err(est.theta, pose[2]))
    kinds = [e.kind for e in loc.take_events()]
    print(f"lost {lost} frames, swaps {swaps}, worst heading {math.degrees(worst_heading):.2f} deg")
    assert swaps == 0
    assert math.degrees(worst_heading) < 3.0
    assert 10 <= lost <= 40  # the two blackouts, not more
    assert kinds.count("tracking_lost") >= 2
    assert kinds.count("tracking_reacquired") >= 2


def test_arun_fit_recovers_pose_and_handles_reflection():
    rng = np.random.default_rng(0)
    body = np.array(MARKER_LAYOUT)
    for _ in range(50):
        g = [rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-math.pi, math.pi)]
        fit = rigid_fit(body, marker_points(g, body))
        assert _angle_err(fit.theta, g[2]) < 1e-9
        np.testing.assert_allclose(fit.t, g[:2], atol=1e-12)
        assert fit.rms < 1e-12
    # A mirrored point set: the unconstrained SVD solution is a reflection (det -1); the fit
    # must still return a proper rotation.
    mirrored = body * [1, -1]
    fit = rigid_fit(body, mirrored)
    assert np.linalg.det(fit.R) == pytest.approx(1.0)
    assert fit.rms > 0.005


def test_closed_form_fit_equals_arun_svd():
    """planar_fit (the localizer's, on plain floats) is Arun's SVD solution in closed form:
    the same rotation, translation and residuals, reflections included."""
    rng = np.random.default_rng(4)
    for k in range(300):
        n = int(rng.integers(2, 7))
        body = rng.normal(size=(n, 2))
        world = rng.normal(size=(n, 2)) if k % 3 else body @ [[0.6, -0.8], [0.8, 0.6]] + 0.5
        if k % 5 == 0:
            world = body * [1, -1]  # mirrored: the raw SVD solution would be a reflection
        ref = rigid_fit(body, world)
        fit = planar_fit(body.tolist(), world.tolist())
        assert _angle_err(fit.theta, ref.theta) < 1e-12
        np.testing.assert_allclose([fit.tx, fit.ty], ref.t, atol=1e-12)
        np.testing.assert_allclose(fit.residuals, ref.residuals, atol=1e-12)
        assert fit.rms == pytest.approx(ref.rms, abs=1e-12)


def test_calibration_with_distortion_takes_the_calibrations_own_transforms(scene):
    """The localizer maps markers with plain floats when the calibration has no lens
    distortion; with distortion it must use the calibration's undistortion. A negligible
    distortion gives the same poses both ways."""
    import dataclasses

    world, cam, cal = scene
    K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    tiny = dataclasses.replace(cal, K=K, dist=np.array([1e-12, 0, 0, 0, 0]))
    plain, distorted = Localizer(cal, CameraSection()), Localizer(tiny, CameraSection())
    assert cal.distortion_free and not tiny.distortion_free
    rng = np.random.default_rng(2)
    for k in range(20):
        pose = (0.8 + 0.004 * k, 0.5, 0.02 * k)
        img = render_frame(world, pose, 1 + k % 16, cam, rng)
        a, b = plain.step(img, 0.0), distorted.step(img, 0.0)
        assert abs(a.x - b.x) < 1e-9 and abs(a.y - b.y) < 1e-9
        assert _angle_err(a.theta, b.theta) < 1e-9


def test_two_markers_give_a_pose_and_reconstruct_the_rest(scene):
    world, cam, cal = scene
    rng = np.random.default_rng(1)
    loc = Localizer(cal, CameraSection())
    pose = (1.2, 0.6, 0.8)
    assert loc.step(render_frame(world, pose, 1, cam, rng, tether=False), 0.0) is not None
    mk = marker_points(pose, MARKER_LAYOUT)
    img = render_frame(world, pose, 1, cam, rng, **_occlude(cam, pose, [0, 1]))
    est = loc.step(img, 1.0)
    assert est is not None and est.markers_seen == 2
    assert sorted(est.reconstructed) == [0, 1]
    np.testing.assert_allclose(est.markers, mk, atol=0.003)
    msg = est.to_message()
    assert msg.reconstructed == [0, 1] and msg.stamp == 1.0 and msg.quality >= 0


def test_layout_learned_from_first_frame(scene):
    world, cam, cal = scene
    cal_nolayout = load_calibration()
    cal_nolayout.marker_layout = []
    rng = np.random.default_rng(2)
    loc = Localizer(cal_nolayout, CameraSection())
    p0 = np.array([1.0, 0.5, 0.4])
    est0 = loc.step(render_frame(world, p0, 1, cam, rng, tether=False), 0.0)
    assert est0 is not None and abs(est0.theta) < 1e-9
    assert "layout_learned" in [e.kind for e in loc.take_events()]
    p1 = p0 + [0.01, -0.005, 0.05]
    est1 = loc.step(render_frame(world, p1, 1, cam, rng, tether=False), 1.0)
    # Poses are relative to the first frame's heading: the rotation between them is exact.
    assert est1.theta - est0.theta == pytest.approx(0.05, abs=0.006)


def test_bad_frames(scene):
    world, cam, cal = scene
    loc = Localizer(cal, CameraSection())
    rng = np.random.default_rng(4)
    assert loc.step(render_frame(world, (1, 0.5, 0), 1, cam, rng), 0.0) is not None
    # A black frame: no markers, no pose, tracking lost reported; not an error.
    assert loc.step(np.zeros((480, 640, 3), np.uint8), 1.0) is None
    assert [e.kind for e in loc.take_events()] == ["tracking_lost"]
    with pytest.raises(LocalizeError, match="320x240 but the calibration is for 640x480"):
        loc.step(np.zeros((240, 320, 3), np.uint8), 2.0)
    with pytest.raises(LocalizeError, match="BGR"):
        loc.step(np.zeros((480, 640), np.uint8), 3.0)
    with pytest.raises(LocalizeError, match="uint8"):
        loc.step(np.zeros((480, 640, 3), np.float32), 4.0)
    # And it recovers on the next good frame.
    assert loc.step(render_frame(world, (1, 0.5, 0), 1, cam, rng), 5.0) is not None
    assert [e.kind for e in loc.take_events()] == ["tracking_reacquired"]


def test_bad_layout_config(scene):
    _, _, cal = scene
    cfg = CameraSection(marker_layout=[[0.01, 0.0]])
    with pytest.raises(ConfigError, match="at least 2"):
        Localizer(cal, cfg)
