"""Every marker blob that fits is used (issue: the three-limb localizer used 2 of its 6
markers on some frames of the surfaces test although all six blobs were found, heading off
by 3-4.5 deg).

The cause was the nearest-neighbour rule against the last pose: on a frame where the hub
had moved by more than a third of the markers' spacing (31 mm on the three-limb hub) the
nearest marker of most blobs was no longer twice as near as the next one, so those blobs
got no identity and the fit rested on the two that passed (one of them partly under the
tether). The localizer now applies the rule again against where the markers that passed
put the others (``agents.camera.identities.rematch``), and its whole-image acquisition sets
aside a partly covered marker as tracking does.

Real OpenCV on rendered frames (``tests/support/marker_use.py``): the issue's frames, then
the share of frames over random paths of both robots on which a clean marker the frame
shows (a blob within 1.5 px of the marker, no dark pixel beside it, not small) is left out.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from support import marker_use as mu

from agents.camera.calibration import load_calibration
from agents.camera.identities import nearest_neighbour, rematch
from agents.camera.localizer import Localizer
from agents.camera.markers import find_blobs
from agents.sim.render import CameraModel, marker_points, render_frame, robot_marker_layout
from common.config import CameraSection
from common.robot import load_robot

R4, R3 = load_robot(), load_robot("terresoro3")
L3 = [tuple(p) for p in R3.marker_layout]
CFG = CameraSection()


@pytest.fixture(scope="module")
def scene():
    return CameraModel.default(), load_calibration()


# -- the issue's frames ------------------------------------------------------------------------
# The centres of the surfaces test's "on carpet" and "on whiteboard" cases (the bands are
# a seventh of the floor wide).
CARPET, WHITEBOARD = (mu.W / 7 * 2.5, 0.55), (mu.W / 7 * 1.5, 0.55)


@pytest.mark.parametrize("centre", [CARPET, WHITEBOARD], ids=["carpet", "whiteboard"])
def test_the_reported_frames_use_every_clean_marker(scene, centre):
    """Seed 101 of the surfaces test on the plain mat, frames 52 and 57: six blobs found, one
    or two of them partly under the default tether. Before: 2 markers used, heading off by 3.1 and
    4.5 deg (2.1 and 1.2 deg at the whiteboard's centre). Now: every clean one."""
    cam, cal = scene
    layout = robot_marker_layout(cam.marker_layout, R3)
    frames = list(mu.surfaces_frames(R3, centre, 101, 58))
    loc = Localizer(cal, CFG, robot=R3, initial_heading=float(frames[0][0][2]))
    use = [mu.frame_use(loc.step(img, float(k)), img, pose, layout, CFG, cam)
           for k, (pose, img) in enumerate(frames)]  # fmt: skip
    for k in (52, 57):
        f = use[k]
        err = f"{math.degrees(f.head_err):.2f} deg, position {1000 * f.pos_err:.2f} mm"
        print(f"frame {k}: shown {f.shown}, clean {f.clean}, used {f.used}, heading error {err}")
        assert len(f.shown) == 6 and len(f.clean) >= 4, "the issue's frame: six blobs"
        assert set(f.clean) <= set(f.used), f"frame {k}: a clean marker left out"
        assert math.degrees(f.head_err) < 0.5 and f.pos_err < 0.0005
    assert not any(f.short for f in use)


# -- the rate over random paths ----------------------------------------------------------------
@pytest.mark.parametrize("robot", [R3, R4], ids=["three-limb", "four-limb"])
def test_over_random_paths_no_clean_marker_is_left_out(robot):
    """300 frames on 10 paths about random centres of the mat at the surfaces test's pace
    (about 7 mm and 3 deg a frame), the tether over one or two markers on 20 % of them.
    Before: 18.0 % of the three-limb frames and 1.7 % of the four-limb ones left a clean
    marker out (heading off by up to 3.5 and 2.3 deg on them; RMSE 0.24 mm / 0.35 deg and
    0.16 mm / 0.24 deg over all). Now: none, and about 0.1 mm / 0.15 deg."""
    frames, _ = mu.measure(robot, "wander", paths=10, frames=30, seed=0)
    s = mu.summary(frames)
    print(mu.line(f"{robot.name} wander", s, math.nan))
    assert s["short"] == 0.0
    assert s["lost"] <= 0.01
    assert s["pos_rmse"] <= 0.2 and s["head_rmse"] <= 0.25
    assert s["head_max"] <= 1.5


# -- the acquisition ---------------------------------------------------------------------------
def test_an_acquisition_sets_a_partly_covered_marker_aside(scene):
    """The first frame (no track: the whole-image acquisition) with the tether over one
    marker: while three clean markers remain, the covered one (dark pixels beside its blob)
    is not fitted, as tracking does. Before, the acquisition fitted it on all 37 of these
    frames (heading error RMSE 0.43 deg, max 1.42); now 0.10 and 0.34."""
    cam, cal = scene
    rng = np.random.default_rng(3)
    checked, errors = 0, []
    for robot in (R4, R3):
        layout = robot_marker_layout(cam.marker_layout, robot)
        for _ in range(20):
            pose = (rng.uniform(0.3, 1.7), rng.uniform(0.3, 0.85), rng.uniform(-math.pi, math.pi))
            i = int(rng.integers(0, len(layout)))
            mk = marker_points(pose, layout)
            hub = cam.world_to_pixel([pose[:2]])[0]
            end = cam.world_to_pixel([mk[i]])[0]
            kw = {"tether_via": [tuple(mk[i])], "tether_anchor": tuple(hub + 1000.0 * (end - hub))}
            img = render_frame(mu.plain_mat(), pose, 1, cam, rng, robot=robot, **kw)
            shown, clean = mu.shown_markers(img, cam, pose, layout, CFG)
            if i not in shown or i in clean or len(clean) < 3:
                continue  # the tether hid it whole, or missed it
            est = Localizer(cal, CFG, robot=robot, initial_heading=pose[2]).step(img)
            assert est is not None
            assert est.to_message().markers_px[i] == [], f"{robot.name} {pose}: marker {i} fitted"
            errors.append(abs(math.remainder(est.theta - pose[2], 2 * math.pi)))
            checked += 1
    print(f"{checked} first frames with a covered marker: heading error max "
          f"{math.degrees(max(errors)):.2f} deg")  # fmt: skip
    assert checked >= 10
    assert math.degrees(max(errors)) < 0.8


# -- the identities, on points -----------------------------------------------------------------
def _moved(layout, pose):
    return [tuple(p) for p in marker_points(pose, layout)]


def test_nearest_neighbour_leaves_ambiguous_blobs_out_and_rematch_finds_them():
    """The three-limb markers 31 mm apart: moved 3 mm since the last pose every blob passes
    the rule; moved 14 mm and turned 3 deg most are ambiguous (the next marker within twice
    the nearest's distance). The rule again, against where the two that passed put the
    others, identifies all six."""
    last = _moved(L3, (1.0, 0.5, 0.4))
    near = _moved(L3, (1.003, 0.5, 0.4))
    assert nearest_neighbour(near, last, 0.03, 2.0) == list(range(6))
    far = _moved(L3, (1.010, 0.490, 0.4 + math.radians(3)))
    first = nearest_neighbour(far, last, 0.03, 2.0)
    passed = [i for i, j in enumerate(first) if j >= 0]
    assert 2 <= len(passed) < 6 and all(first[i] == i for i in passed)
    assert rematch(far, first, L3, 0.03, 2.0, 0.004) == list(range(6))


def test_rematch_predicts_nothing_from_one_marker_or_two_that_disagree():
    """One marker gives no rotation (and may itself be a neighbour's): no second pass. Two
    whose distance is not the layout's predict nothing either. Blobs in shuffled order."""
    order = [3, 0, 5, 1, 4, 2]
    pts = [_moved(L3, (1.0, 0.5, 0.1))[i] for i in order]  # pts[j] is marker order[j]
    one = [-1] * 6
    one[order[0]] = 0
    assert rematch(pts, one, L3, 0.03, 2.0, 0.004) == one
    two = [-1] * 6
    two[order[0]], two[order[1]] = 0, 1
    assert rematch(pts, two, L3, 0.03, 2.0, 0.004) == [order.index(i) for i in range(6)]
    bad = list(pts)
    bad[1] = (pts[1][0] + 0.012, pts[1][1])  # 12 mm off the layout: 6 mm residuals
    assert rematch(bad, two, L3, 0.03, 2.0, 0.004) == two


def test_find_blobs_sees_the_issues_six_blobs(scene):
    """The issue's frame 52 (carpet centre): six blobs, one flagged (the tether beside it)."""
    cam, _ = scene
    frames = list(mu.surfaces_frames(R3, CARPET, 101, 53))
    blobs = find_blobs(frames[52][1], CFG.marker_hsv_low, CFG.marker_hsv_high)
    assert len(blobs) == 6 and sum(b.touches_dark for b in blobs) == 1
