"""Poses fitted on an ambiguous subset of the markers are re-checked (issue: on the
symmetric three-limb hub three markers 0, 3, 4 also fit three others, 0, 2, 3, within
0.5 mm at 29.8 deg off, and a pose fitted on them was published as sure).

The layout's ambiguous subsets (``agents.camera.identities.ambiguous_subsets``), then
rendered frames (real OpenCV): a hub that turns while every marker is hidden and comes back
with only an ambiguous triple in view. Before, the acquisition took the rival nearest the
last pose's heading and published it 30 deg off (and tracked it so); now the pose is
withheld until the motion or the whole image settles it.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from agents.camera.ambiguity import ambiguity_table, ambiguous_subsets, symmetry_maps
from agents.camera.calibration import load_calibration
from agents.camera.localizer import Localizer
from agents.sim.render import (
    COLORS,
    MARKER_RADIUS,
    CameraModel,
    marker_points,
    render_frame,
    robot_marker_layout,
)
from common.config import CameraSection
from common.robot import load_robot
from common.world import WorldMap

R3, R4 = load_robot("terresoro3"), load_robot()
L3 = [tuple(p) for p in R3.marker_layout]
CFG = CameraSection()
MAT = WorldMap("mat", 2.0412288, 1.1481912, surface="black_mat")


def _deg(a: float) -> float:
    return math.degrees(abs(math.remainder(a, 2 * math.pi)))


# -- the layouts' ambiguous subsets ------------------------------------------------------------
def test_the_three_limb_triples_that_fit_another_assignment():
    """Six of the 20 triples (0, 3, 4 among them) fit a rival assignment within 0.5 mm at
    29.8 deg (and its 120 deg twins); no quadruple does. The layout's own 3-fold turns are
    left out (continuity tells the twins apart)."""
    assert symmetry_maps(L3) == [(2, 3, 4, 5, 0, 1), (4, 5, 0, 1, 2, 3)]
    table = ambiguous_subsets(L3, (3, 4), 0.001)
    triples = sorted(tuple(sorted(s)) for s in table)
    assert triples == [(0, 1, 4), (0, 2, 3), (0, 2, 5), (0, 3, 4), (1, 2, 4), (2, 4, 5)]
    rivals = table[frozenset((0, 3, 4))]
    near = min(rivals, key=lambda a: abs(a.turn))
    assert near.other == (0, 2, 3) and abs(near.residual - 0.00047) < 0.00002
    assert abs(math.degrees(near.turn) - 29.8) < 0.1
    assert sorted(round(_deg(a.turn), 1) for a in rivals) == [29.8, 90.2, 149.8]
    assert ambiguity_table(tuple(L3)) == table  # the localizer's: sizes 3 and 4 only


def test_the_four_limb_layout_has_no_ambiguous_triple_within_a_millimetre():
    """The asymmetric four-limb layout: every pair is ambiguous (two markers reversed),
    no triple within 1 mm (its nearest rival is 2.56 mm off, 178.5 deg): nothing changes
    for it."""
    l4 = [tuple(p) for p in R4.marker_layout]
    assert symmetry_maps(l4) == []
    assert ambiguity_table(tuple(l4)) == {}
    pairs = ambiguous_subsets(l4, (2,), 0.001)
    assert len(pairs) == 6
    near = min(a.residual for a in ambiguous_subsets(l4, (3,), 0.004)[frozenset((0, 1, 2))])
    assert 0.0025 < near < 0.0027


# -- rendered frames ---------------------------------------------------------------------------
def _covered(cam, pose, img, hidden):
    """``img`` with markers ``hidden`` under body-coloured discs (fingers)."""
    out = img.copy()
    layout = robot_marker_layout(cam.marker_layout, R3)
    for i in hidden:
        u, v = cam.world_to_pixel([marker_points(pose, layout)[i]])[0]
        r = int(math.ceil(1.6 * MARKER_RADIUS / 0.0032))
        cv2.circle(out, (round(u), round(v)), r, tuple(int(c) for c in COLORS["body"]), -1)
    return out


def _turn_in_the_dark(turn_deg: float, seed: int = 0):
    """Frames 0-4 with every marker, 5-9 with none while the hub turns ``turn_deg`` in all,
    10-19 with markers 0, 3, 4 only (1, 2 and 5 under fingers), 20-24 with every marker:
    ``(pose, image)``."""
    cam = CameraModel.default()
    rng = np.random.default_rng(seed)
    x, y, th = 1.0, 0.55, math.radians(10.0)
    out = []
    for k in range(25):
        if 5 <= k < 10:
            th += math.radians(turn_deg / 5)
        pose = (x + 0.0005 * k, y, th)
        img = render_frame(MAT, pose, 1, cam, rng, tether=False, robot=R3)
        hidden = range(6) if 5 <= k < 10 else (1, 2, 5) if 10 <= k < 20 else ()
        out.append((pose, _covered(cam, pose, img, hidden)))
    return out


@pytest.fixture(scope="module")
def cal():
    return load_calibration()


@pytest.mark.parametrize("turn", [-30.0, -35.0])
def test_a_triple_seen_after_a_turn_in_the_dark_is_not_published_30_deg_off(cal, turn):
    """The hub turns 30 or 35 deg clockwise while every marker is hidden, then shows only 0,
    3, 4, whose rival (0, 2, 3) is 29.8 deg counter-clockwise of the truth: the blobs are
    as far from the markers of the last pose under either assignment (18 mm at 30 deg), so
    the nearest-neighbour rule identifies none. Before: the whole-image acquisition took
    the rival, 0.2 or 5.2 deg from the last pose's heading, and published it on every frame until the end (30 deg off with
    all six markers back: the track had their identities wrong). Now: no pose while the
    triple is all there is (the rival moves the markers from the last sure pose about as
    far as the truth: withheld, one ``pose_ambiguous`` event), and a right pose once the six are back."""
    frames = _turn_in_the_dark(turn)
    loc = Localizer(cal, CFG, robot=R3, initial_heading=frames[0][0][2])
    errs = {}
    for k, (pose, img) in enumerate(frames):
        est = loc.step(img, float(k))
        if est is not None:
            errs[k] = _deg(est.theta - pose[2])
    print(f"turn {turn}: errors by frame", {k: round(e, 1) for k, e in errs.items()})
    print("stats", loc.stats)
    assert max(errs.values()) < 2.0, "a pose 30 deg off was published"
    assert all(k in errs for k in (*range(5), *range(21, 25))), "poses with every marker"
    assert not any(10 <= k < 20 for k in errs), "the triple alone settles nothing"
    assert loc.stats.ambiguous_withheld >= 10
    assert loc.stats.events.count("pose_ambiguous") == 1
    assert loc.withheld is None  # a pose published since


@pytest.mark.parametrize("turn", [-4.0, -15.0, 18.0])
def test_a_triple_after_a_small_turn_is_settled_by_the_motion(cal, turn):
    """The same with a 4 or 15 deg clockwise turn (and an 18 deg counter-clockwise one, away
    from the rival) in the dark: the truth moves the markers from the last sure pose less
    than half as far as every rival (9 against 24.5 mm at 15 deg), so the triple's poses
    are published (marked ambiguous, counted) and right."""
    frames = _turn_in_the_dark(turn)
    loc = Localizer(cal, CFG, robot=R3, initial_heading=frames[0][0][2])
    got = []
    for k, (pose, img) in enumerate(frames):
        est = loc.step(img, float(k))
        if 10 <= k < 20:
            assert est is not None and est.ambiguous and est.markers_seen == 3
            got.append(_deg(est.theta - pose[2]))
    assert max(got) < 1.0
    assert loc.stats.ambiguous_poses == 10 and loc.stats.ambiguous_withheld == 0


# -- the two-marker check ----------------------------------------------------------------------
def test_the_two_marker_check_takes_more_markers_when_it_agrees(cal):
    """A track on two markers (0 and 1; the others under fingers), then a frame with all six:
    the every-fifth-frame whole-image check finds six that agree with the track. Before: it
    kept the two-marker pose (it only took a search that disagreed). Now: the six, set
    aside against the track's reference areas as tracking would (none is covered here)."""
    cam = CameraModel.default()
    rng = np.random.default_rng(4)
    pose = (0.8, 0.45, math.radians(40))
    loc = Localizer(cal, CFG, robot=R3, initial_heading=pose[2])
    full = render_frame(MAT, pose, 1, cam, rng, tether=False, robot=R3)
    assert loc.step(full, 0.0).markers_seen == 6
    two = _covered(cam, pose, render_frame(MAT, pose, 1, cam, rng, tether=False, robot=R3),
                   (2, 3, 4, 5))  # fmt: skip
    est = loc.step(two, 1.0)
    assert est.markers_seen == 2
    again = render_frame(MAT, pose, 1, cam, rng, tether=False, robot=R3)
    checked = loc._check_two_marker_track(again, est, 2.0)
    assert checked.markers_seen == 6, "the search's six markers agree with the track: take them"
    assert _deg(checked.theta - pose[2]) < 0.5
    assert loc.stats.two_marker_upgrades == 1
