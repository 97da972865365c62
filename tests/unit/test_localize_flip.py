"""The four-limb robot's whole-image search does not take the 180-deg rival near the image's
border (issue: heading 180 deg wrong on 85 of 400 wander-edge frames, 40 of 400 gait-edge).

The four-limb layout fits itself turned 180 deg within 2.24 mm, under the localizer's 4 mm
``max_residual``; with a marker cut by the frame's edge (its centroid biased by a pixel or
so) the rival's RMS can be the smaller one, and the search took it by smallest RMS, the
heading ignored, and tracking kept it. Now a winner that its rival ties (RMS ratio under 2,
the nearest-neighbour rule's) is settled by the motion since the last sure pose or by the
placement, and otherwise its poses are withheld until a frame settles it.

Rendered frames (real OpenCV): the hub centre 5 mm inside the top border at 285 deg, where
marker 1 is cut and the old search flipped on every noise seed, moving inwards 2 mm a frame.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from support import marker_use

from agents.camera.acquisition import Found, is_tie, search
from agents.camera.ambiguity import SURE_MARGIN, settle_tie
from agents.camera.calibration import load_calibration
from agents.camera.localizer import Localizer
from agents.sim.render import CameraModel, marker_points, render_frame
from common.config import CameraSection
from common.robot import load_robot
from common.world import WorldMap

R4 = load_robot()
L4 = [tuple(p) for p in R4.marker_layout]
CFG = CameraSection()
MAT = WorldMap("mat", 2.0412288, 1.1481912, surface="black_mat")
HEADING = math.radians(285.0)


def _deg(a: float) -> float:
    return math.degrees(abs(math.remainder(a, 2 * math.pi)))


def _edge_path(frames: int = 12):
    """Poses from 5 mm inside the image's top border inwards, 2 mm and 0.6 deg a frame."""
    top = CameraModel.default().pixel_to_world([(320, 0)])[0]
    return [
        (float(top[0]), float(top[1]) - 0.005 - 0.002 * k, HEADING + 0.01 * k)
        for k in range(frames)
    ]


def _render(pose, k: int, rng):
    return render_frame(MAT, pose, 1 + k % 16, CameraModel.default(), rng, robot=R4)


# -- the search's rival --------------------------------------------------------------------
def test_the_search_reports_the_180_deg_rival_of_the_four_limb_layout():
    """The four markers where the layout puts them: the winner is exact, the rival (the
    layout turned 180 deg, 2.24 mm off) is no tie; biased by 1.5 mm toward the rival, it is."""
    th = 0.4
    c, s = math.cos(th), math.sin(th)
    pts = [(1.0 + c * x - s * y, 0.5 + s * x + c * y) for x, y in L4]
    found = search(pts, L4, 0.004, 1, 0.0)
    assert isinstance(found, Found) and found.best.lids == (0, 1, 2, 3)
    assert found.best.fit.rms < 1e-9 and abs(found.best.fit.theta - th) < 1e-9
    assert found.rival is not None and _deg(found.rival.fit.theta - th) > 170
    assert 0.001 < max(found.rival.fit.residuals) < 0.0025
    assert not is_tie(found, 2.0)
    # every blob moved 40 % of the way to where the rival puts its marker: a tie
    rival_at = {
        j: found.rival.fit.apply(*L4[i])
        for i, j in zip(found.rival.lids, found.rival.bids, strict=True)
    }
    moved = [tuple(np.add(p, 0.4 * np.subtract(rival_at[j], p))) for j, p in enumerate(pts)]
    tied = search(moved, L4, 0.004, 1, 0.0)
    assert tied.best.lids == (0, 1, 2, 3) and is_tie(tied, 2.0)


def test_settle_tie_by_motion_by_placement_or_not_at_all():
    a = ((0, 1), [(0.0, 0.0), (0.04, 0.0)], 0.0)
    b = ((1, 0), [(0.0, 0.0), (0.04, 0.0)], math.pi)
    last = [(0.001, 0.0), (0.041, 0.0)]  # the markers 1 mm from a's
    assert settle_tie([a, b], last, None, 2.0) == 0
    assert settle_tie([b, a], last, None, 2.0) == 1
    assert settle_tie([a, b], None, math.pi - 0.1, 2.0) == 1  # the placement
    near = math.pi / 2 - SURE_MARGIN / 4  # nearly as far from both: not sure
    assert settle_tie([a, b], None, near, 2.0) is None
    assert settle_tie([a, b], None, None, 2.0) is None  # nothing to tell them apart


def test_a_marker_under_the_tether_does_not_choose_the_rival():
    """Four blobs, one flagged under the tether and biased 6 mm toward where the 180-deg rival
    puts it: on all four only the rival fits within ``max_residual`` (no tie to see), so the
    search took it and the pose, on the three clean markers with the rival's identities
    (2.6 mm off, within the limit), was published 179 deg off. Now the search is repeated
    on the markers the fit keeps, where the truth wins by far."""
    th = 0.4
    c, s = math.cos(th), math.sin(th)
    pts = [(1.0 + c * x - s * y, 0.5 + s * x + c * y) for x, y in L4]
    found = search(pts, L4, 0.004, 1, 0.0)
    rival_at = dict(
        zip(
            found.rival.bids, [found.rival.fit.apply(*L4[i]) for i in found.rival.lids], strict=True
        )
    )
    v = np.subtract(rival_at[0], pts[0])
    pts[0] = tuple(np.add(pts[0], 0.006 * v / np.linalg.norm(v)))
    alone = search(pts, L4, 0.004, 1, 0.0)
    assert _deg(alone.best.fit.theta - th) > 150 and alone.rival is None  # the premise
    blobs = [(p, 20.0, k == 0, [0.0, 0.0]) for k, p in enumerate(pts)]
    loc = Localizer(load_calibration(), CFG, robot=R4)
    est = loc._acquire(blobs, 0.0)
    assert est is not None and est.markers_seen == 3 and est.reconstructed == [0]
    assert _deg(est.theta - th) < 0.5 and loc._acquired_sure
    assert loc.stats.acquisition_clean_changed == 1


# -- rendered frames -------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 3])
def test_a_placed_robot_starting_at_the_border_is_not_flipped(seed):
    """With the placement known (``initial_heading``, as the evaluator and the tests give
    it) the tie of the first frames is settled by it: every pose within 3 deg. Before, every
    one of the 12 was 175-180 deg off."""
    rng = np.random.default_rng(seed)
    loc = Localizer(load_calibration(), CFG, robot=R4, initial_heading=HEADING)
    errs = []
    for k, pose in enumerate(_edge_path()):
        est = loc.step(_render(pose, k, rng), float(k))
        assert est is not None, f"frame {k}: no pose"
        errs.append(_deg(est.theta - pose[2]))
    assert max(errs) < 3.0, errs
    assert loc.stats.acquisition_ties >= 1 and loc.stats.acquisition_ties_settled >= 1
    assert loc.stats.tie_withheld == 0


def test_an_unplaced_robot_at_the_border_waits_for_a_frame_that_settles_it():
    """No placement (the camera agent's default): the tied frames give no pose
    (``withheld`` keeps the guess, one ``pose_ambiguous`` event), and once the hub is far
    enough in for the fit to tell (all four markers clean) the poses are right. Never a
    flipped pose."""
    rng = np.random.default_rng(0)
    loc = Localizer(load_calibration(), CFG, robot=R4)
    got = []
    for k, pose in enumerate(_edge_path()):
        est = loc.step(_render(pose, k, rng), float(k))
        if est is not None:
            assert _deg(est.theta - pose[2]) < 3.0, f"frame {k}: {est.theta}"
        got.append(est is not None)
    assert not got[0] and loc.stats.tie_withheld >= 1
    assert all(got[6:]), got  # settled within a few frames, and it stays settled
    assert not loc.unsettled and loc.withheld is None
    assert loc.stats.events.count("pose_ambiguous") == 1
    assert "180 deg" in next(e.message for e in loc.take_events() if e.kind == "pose_ambiguous")


def test_a_reacquisition_at_the_border_is_settled_by_the_motion():
    """A track lost at the border (here: forgotten by ``reset``) is re-acquired on a tied
    frame: the last sure pose's markers, a few millimetres away, settle it (the rival's are
    ~70 mm away), so the pose is published, right, with no placement given."""
    rng = np.random.default_rng(1)
    path = _edge_path(16)[::-1]  # from inside towards the border
    loc = Localizer(load_calibration(), CFG, robot=R4, initial_heading=None)
    for k, pose in enumerate(path):
        if k >= 10:
            loc.reset()  # every frame acquires from scratch
        est = loc.step(_render(pose, k, rng), float(k))
        assert est is not None, f"frame {k}: no pose"
        assert _deg(est.theta - pose[2]) < 3.0, f"frame {k}"
    assert loc.stats.acquisition_ties_settled >= 1 and loc.stats.tie_withheld == 0


def test_the_markers_are_where_the_layout_puts_them():
    """The scene's premise: at the first pose marker 2 is out of view, marker 1 cut by the
    top border (its centre within a pixel of it), 0 and 3 in full view."""
    cam = CameraModel.default()
    v = cam.world_to_pixel(marker_points(_edge_path()[0], R4.marker_layout))[:, 1]
    assert v[2] < -3.0 and abs(v[1]) < 1.0 and min(v[0], v[3]) > 3.0


@pytest.mark.parametrize("placed", [True, False])
def test_no_flipped_pose_on_the_frame_edge_paths(placed):
    """The frame-edge wander paths of ``tests/support/marker_use.py`` (its first 6 of seed 0;
    paths 3, 4 and 5 began flipped before and stayed so: 85 of those 240 frames over 150 deg
    off): no pose over 10 deg off, placed or not (4.9 deg at most now)."""
    got, _ = marker_use.measure(R4, "wander", paths=6, frames=40, occlusion="edge", placed=placed)
    errs = [math.degrees(f.head_err) for f in got if f.used is not None]
    assert len(errs) > 150 and max(errs) < 10.0, max(errs)
