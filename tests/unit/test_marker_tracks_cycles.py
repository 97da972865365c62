"""agents.gaits.gait_cycles: the per-cycle motion of the three-limb gait runs (real files),
the clock fitted to the motion, and a synthetic run whose truth is known."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from support import REFERENCE

from agents.gaits.gait_cycles import CyclesError, cycles_of_track, fit_clock, gait_cycles
from agents.gaits.marker_tracks import read_track, track_pixels
from common import se2
from common.robot import load_robot

# Every test here reads the 27 real three-limb files (a few seconds): the full suite
# runs them, the fast lane does not.
pytestmark = pytest.mark.slow

THREE_LIMB = REFERENCE / "three_limb"
RUNS = sorted(THREE_LIMB.glob("gait_runs/*/gait_*.npz"))
ROBOT = load_robot("terresoro3")


@pytest.fixture(scope="module")
def runs():
    if not RUNS:
        pytest.skip(f"three-limb reference data not found under {THREE_LIMB}")
    return {f"{p.parent.name}/{p.stem}": gait_cycles(p, ROBOT) for p in RUNS}


def test_every_run_gives_its_sixty_cycles(runs):
    assert len(runs) == 12
    for name, g in runs.items():
        assert g.per_cycle.shape == (60, 3), name
        assert np.isfinite(g.per_cycle).all() and g.cov.shape == (3, 3)
        assert json.loads(json.dumps(g.to_json()))["states"] == list(g.states)  # plain JSON
        # the clock fitted to the motion: near 0.55 s, never the nominal grid
        assert 0.545 < g.period < 0.565, f"{name}: {g.period:.4f} s a state"
        doc = g.to_json()
        assert doc["cycles"] == 60 and len(doc["per_cycle"]) == 60 and len(doc["mean"]) == 3


def test_gait_a_goes_twice_as_far_on_carpet_and_turns_there(runs):
    """The README: gait A moves roughly twice as far per cycle on carpet as on the mat, and
    turns there."""
    mat, carpet = runs["black_mat/gait_A_L"], runs["carpet/gait_A_L"]
    ratio = np.linalg.norm(carpet.mean[:2]) / np.linalg.norm(mat.mean[:2])
    assert 1.5 < ratio < 3.5, f"carpet / mat distance per cycle: {ratio:.2f}"
    assert abs(math.degrees(carpet.mean[2])) > 3.0  # turns on carpet (about -6 deg a cycle)
    assert abs(math.degrees(mat.mean[2])) < 1.0  # and hardly on the mat


def test_the_rotation_gait_rotates_and_the_translation_gaits_translate(runs):
    for surface in ("black_mat", "carpet", "whiteboard"):
        d = runs[f"{surface}/gait_D_L"]  # D: the authors' rotation gait
        assert math.degrees(d.mean[2]) > 2.0, surface
    for name in ("black_mat/gait_B_L", "whiteboard/gait_J_L"):
        g = runs[name]  # translation gaits synthesized for their surface
        assert np.linalg.norm(g.mean[:2]) > 0.007 and abs(math.degrees(g.mean[2])) < 2.0, name


def test_cycles_compose_to_the_whole_run(runs):
    """Composing the 60 per-cycle motions gives the hub's motion from the first boundary to
    the last (so the body frame is carried along correctly)."""
    path = THREE_LIMB / "gait_runs/whiteboard/gait_J_L.npz"
    tr = read_track(path, ROBOT)
    g = runs["whiteboard/gait_J_L"]
    total = se2.identity()
    for d in g.per_cycle:
        total = se2.compose(total, d)
    ends = [g.t0, g.t0 + 60 * len(g.states) * g.period]
    k = np.searchsorted(tr.t, ends) - 1
    direct = se2.between(tr.pose[k[0]], tr.pose[k[1]])
    np.testing.assert_allclose(total[:2], direct[:2], atol=0.004)
    assert float(se2.wrap(total[2] - direct[2])) == pytest.approx(0.0, abs=0.02)


def test_the_tour_clock_is_the_readmes():
    """Fitted to the motion the state period is 0.549-0.554 s on the mat and 0.557-0.562 s on
    the whiteboard and carpet (the README's figures)."""
    tours = sorted(THREE_LIMB.glob("euler_tours/*/euler_*.npz"))
    if not tours:
        pytest.skip(f"three-limb reference data not found under {THREE_LIMB}")
    for path in tours:
        p, _ = fit_clock(read_track(path, ROBOT), 57, ROBOT.transition_time)
        lo, hi = (0.549, 0.554) if path.parent.name == "black_mat" else (0.557, 0.562)
        assert lo - 0.0015 < p < hi + 0.0015, f"{path}: {p:.4f} s"


def _synthetic_run(step=(0.004, 0.001, 0.05), period=0.556, states=(6, 3), cycles=20, seed=0):
    """Markers of a hub that, after a 2 s still start, moves by ``step`` (body frame) in the
    0.25 s after every state boundary; frames at 31.25 a second with dropped ones."""
    rng = np.random.default_rng(seed)
    t = 5.0 + np.cumsum(rng.choice([0.032, 0.064], p=[0.8, 0.2], size=2000))
    t0 = t[0] + 2.0
    slots = len(states) * cycles
    t = t[t < t0 + slots * period + 1.0]
    k = np.clip(np.floor((t - t0) / period), -1, slots - 1)
    phase = np.clip((t - t0 - k * period) / 0.25, 0.0, 1.0)
    phase = np.where(k < 0, 0.0, phase * phase * (3 - 2 * phase))
    poses = [np.array([0.5, 0.4, 0.3])]
    for _ in range(slots):
        poses.append(se2.compose(poses[-1], np.asarray(step)))
    poses = np.array(poses)
    base = poses[np.maximum(k, 0).astype(int)]
    pose = np.where(
        (k < 0)[:, None], poses[0], se2.compose(base, np.asarray(step) * phase[:, None])
    )
    lay = ROBOT.markers()
    c, s = np.cos(pose[:, 2])[:, None], np.sin(pose[:, 2])[:, None]
    xy = np.stack([c * lay[:, 0] - s * lay[:, 1], s * lay[:, 0] + c * lay[:, 1]], axis=-1)
    xy = xy + pose[:, None, :2] + rng.normal(0, 0.00005, (len(t), 6, 2))
    meta = {"mm_per_px": 1.0, "states": list(states), "cycles": cycles, "surface": "sim"}
    return track_pixels(xy[:, rng.permutation(6)] * 1000.0, t, meta, ROBOT), t0, poses


def test_a_synthetic_run_is_recovered():
    step = np.array([0.004, 0.001, 0.05])
    track, t0, _ = _synthetic_run(step)
    g = cycles_of_track(track, ROBOT)
    assert g.cycles == 20
    assert g.period == pytest.approx(0.556, abs=0.001)
    assert g.t0 == pytest.approx(t0, abs=0.03)
    # Two states a cycle, in the robot's frame of its start; the body frame here is the
    # camera's axes at the first frame carried along, turned by the robot's heading there
    # (0.3 rad) from the robot's own axes.
    robot_frame = se2.compose(step, step)
    want = se2.compose([0, 0, 0.3], robot_frame)
    want[2] = robot_frame[2]
    np.testing.assert_allclose(g.mean, want, atol=0.0003)
    assert np.sqrt(np.diag(g.cov)).max() < 0.001


def test_a_run_without_its_gait_is_refused():
    track, _, _ = _synthetic_run(cycles=3)
    track.meta = {"mm_per_px": 1.0}
    with pytest.raises(CyclesError, match="meta needs the gait's 'states' and 'cycles'"):
        cycles_of_track(track, ROBOT)
    track.meta = {"mm_per_px": 1.0, "states": [6, 9], "cycles": 3}
    with pytest.raises(CyclesError, match=r"states \[6, 9\] / cycles 3 do not fit"):
        cycles_of_track(track, ROBOT)
