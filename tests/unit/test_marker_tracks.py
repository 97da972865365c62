"""agents.gaits.marker_tracks on the three-limb robot's real tracking (every tour and gait
run of the three surfaces), and on synthetic markers where the truth is known."""

from __future__ import annotations

import json

import numpy as np
import pytest
from support import REFERENCE

from agents.gaits.marker_tracks import (
    TrackError,
    load_marker_file,
    measured_layout,
    motion_start,
    read_track,
    track_markers,
    track_pixels,
)
from common.robot import load_robot

# Every test here reads the 27 real three-limb files (a few seconds): the full suite
# runs them, the fast lane does not.
pytestmark = pytest.mark.slow

THREE_LIMB = REFERENCE / "three_limb"
FILES = sorted(THREE_LIMB.glob("euler_tours/*/euler_*.npz")) + sorted(
    THREE_LIMB.glob("gait_runs/*/gait_*.npz")
)
ROBOT = load_robot("terresoro3")
# The one damaged file: from frame 207 on, one tracker sits on another marker (two columns
# within a millimetre for 416 frames), and at frame 506 the remaining point set turns into
# its own mirror image (the 140 "mirrored" frames of the README); no rigid motion explains it.
DAMAGED = {"euler_tours/black_mat/euler_5.npz": 207}
# Position bound: no frame-to-frame step of the hub above 25 mm, nor faster than 0.3 m/s.
# The markers' nearest neighbours are 30 mm apart (26 px at 1.1582 mm/px): a longer step is
# what a marker taken for its neighbour would give. The hub itself peaks at ~0.2 m/s in a
# transition (0.24 m/s after a frozen frame), and the longest step in the files is 20 mm,
# across the 0.11 s gap at the stitch of the whiteboard's tour 3.
MAX_STEP = 0.025
MAX_SPEED = 0.3
MAX_TURN = 0.3  # rad between frames (the hub turns < 0.2 rad a frame in every file)


def _need_data():
    if not FILES:
        pytest.skip(
            f"three-limb reference data not found under {THREE_LIMB} (set TERRESORO_REFERENCE)"
        )


@pytest.fixture(scope="module")
def tracks():
    _need_data()
    return {str(p.relative_to(THREE_LIMB)): read_track(p, ROBOT) for p in FILES}


def test_the_shipped_files_are_all_there(tracks):
    assert len(FILES) == 27  # 3 surfaces x (5 tours + 4 gait runs)


def test_every_file_gives_a_continuous_track(tracks):
    for name, tr in tracks.items():
        end = DAMAGED.get(name, tr.frames)
        p, t = tr.pose[:end], tr.t[:end]
        step = np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1)
        turn = np.abs(np.diff(p[:, 2]))
        assert turn.max() < MAX_TURN, (
            f"{name}: heading jumps {turn.max():.2f} rad at {turn.argmax()}"
        )
        assert step.max() < MAX_STEP, f"{name}: the hub jumps {step.max() * 1000:.1f} mm"
        assert (step / np.diff(t)).max() < MAX_SPEED, f"{name}: faster than {MAX_SPEED} m/s"
        assert p[0, 2] == 0.0
        assert tr.off_layout[:end].sum() <= 2, f"{name}: markers off the layout"


def test_the_damaged_tour_is_reported(tracks):
    for name, first in DAMAGED.items():
        tr = tracks[name]
        s = tr.summary()
        assert s["first_off_layout"] == first and s["off_layout_frames"] > 400
        assert any("two columns sit on one marker" in n for n in tr.notes)
    clean = [n for n in tracks if n not in DAMAGED]
    assert all(tracks[n].summary()["off_layout_frames"] <= 2 for n in clean)


def test_per_file_figures(tracks):
    for name, tr in tracks.items():
        s = tr.summary()
        assert s["frames"] == len(tr.t) and s["duration"] == pytest.approx(
            tr.t[-1] - tr.t[0], abs=1e-3
        )
        # 15.6 or 31.2 frames a second, from the time stamps (the README)
        assert min(abs(s["frame_rate"] - 15.62), abs(s["frame_rate"] - 31.23)) < 0.2, name
        assert 1.0 < s["start_time"] < 25.0, name
        meta = tr.meta
        if meta["kind"] == "euler_tour":  # 56 transitions, a few mm to cm each
            assert 0.5 < s["path_length"] < 0.9, name
        else:
            assert 0.6 < s["path_length"] < 3.5, name
        # The hub keeps its measured size at both scales (1.1582 and 2.6059 mm/px).
        assert np.percentile(tr.residual[: DAMAGED.get(name, tr.frames)], 95) < 0.005, name


def test_identity_comes_from_geometry_not_the_column_order(tracks):
    rng = np.random.default_rng(4)
    for path in FILES[::5] + [THREE_LIMB / "euler_tours/black_mat/euler_4.npz"]:
        px, t, meta = load_marker_file(path)
        base = read_track(path, ROBOT)
        perm = rng.permutation(6)
        again = track_pixels(px[:, perm], t, meta, ROBOT)
        np.testing.assert_allclose(again.pose, base.pose, atol=1e-12)
        assert again.start == base.start
        np.testing.assert_allclose(again.markers, base.markers, atol=1e-12)
    # A new column order every frame: the same track still.
    path = THREE_LIMB / "gait_runs/carpet/gait_Q_L.npz"
    px, t, meta = load_marker_file(path)
    px, t = px[:400], t[:400]
    shuffled = np.stack([f[rng.permutation(6)] for f in px])
    a, b = track_pixels(px, t, meta, ROBOT), track_pixels(shuffled, t, meta, ROBOT)
    np.testing.assert_allclose(b.pose, a.pose, atol=1e-9)


def _stored_heading(path) -> np.ndarray:
    """The authors' rotation relative to the first frame (columns 31-39, column-major)."""
    with np.load(path) as data:
        rot = np.asarray(data["tracking"])[:, 30:39].reshape(-1, 3, 3).transpose(0, 2, 1)
    h = np.arctan2(rot[:, 1, 0], rot[:, 0, 0])
    h[0] = 0.0  # frame 1 relative to itself is stored as zeros
    return h


def test_the_heading_is_the_stored_rotation_where_that_is_sound(tracks):
    """Where the authors' per-frame fit is sound the heading from the markers is that fit to
    a few milliradians; where the README says it is not (black-mat tour 4: 355 mirrored
    frames off by 0.8-1.0 rad; a stitched recording restarts it, by 0.02-0.35 rad) it
    differs by that much while the heading from the markers stays continuous."""
    for name, tr in tracks.items():
        if name in DAMAGED:
            continue
        d = np.abs(np.angle(np.exp(1j * (tr.pose[:, 2] - _stored_heading(THREE_LIMB / name)))))
        off = d > 0.005
        if name == "euler_tours/black_mat/euler_4.npz":
            assert off.sum() == 355 and 0.8 < d[off].min() and d[off].max() < 1.0
        elif tr.meta.get("stitched"):
            assert d.max() < 0.36, name
        else:
            assert off.sum() <= 1, f"{name}: {off.sum()} frames differ from the stored fit"
        assert np.abs(np.diff(tr.pose[:, 2])).max() < MAX_TURN


def test_the_start_of_motion_is_where_marker_speed_leaves_its_still_noise(tracks):
    for name, tr in tracks.items():
        k, m, t = tr.start, tr.markers, tr.t
        speed = np.concatenate(
            [[0.0], np.linalg.norm(np.diff(m, axis=0), axis=2).mean(1) / np.diff(t)]
        )
        noise = np.percentile(speed[1:k], 99)  # the still start's noise
        above = speed > noise
        # where it rises: two frames above the noise, one of the next three at 1.5 times it
        peak = np.maximum.reduce([speed[2:-2], speed[3:-1], speed[4:]]) > 1.5 * noise
        run = np.flatnonzero(above[1:-3] & above[2:-2] & peak) + 1
        assert abs(int(run[0]) - k) <= 3, f"{name}: start {k}, speed leaves its noise at {run[0]}"
        before = np.linalg.norm(m[:k] - m[0], axis=2).mean(axis=1).max()
        after = np.linalg.norm(m[k : np.searchsorted(t, t[k] + 0.6)] - m[k], axis=2).mean(1).max()
        assert before < 0.001, f"{name}: the hub drifts {before * 1000:.2f} mm before the start"
        assert after > 0.0009, f"{name}: the hub moves only {after * 1000:.2f} mm after the start"


def test_the_shipped_layout_is_the_measured_one(tracks):
    """The description's layout against each file's markers in the hub's own frame."""
    layout = ROBOT.markers()
    radii = []
    for name, tr in tracks.items():
        got = measured_layout(tr)
        np.testing.assert_allclose(got, layout, atol=0.002, err_msg=name)
        radii.append(np.linalg.norm(got, axis=1))
    r = np.median(radii, axis=0)
    assert r[0::2] == pytest.approx([0.0346] * 3, abs=0.0005)  # outer markers
    assert r[1::2] == pytest.approx([0.0248] * 3, abs=0.0015)  # inner: 23.9, 25.0, 25.6 mm


# -- synthetic markers -----------------------------------------------------------------------


def _synthetic(n=300, seed=0):
    """A still start of 60 frames, then a hub that drives and turns (1.2 rad in all)."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.choice([1 / 31.25, 2 / 31.25], size=n))
    s = np.clip(np.arange(n) - 60, 0, None) / (n - 60)
    pose = np.stack([0.8 + 0.1 * s, 0.5 + 0.05 * np.sin(3 * s), 1.2 * s + 0.4], axis=1)
    c, sn = np.cos(pose[:, 2])[:, None], np.sin(pose[:, 2])[:, None]
    lay = ROBOT.markers()
    xy = np.stack([c * lay[:, 0] - sn * lay[:, 1], sn * lay[:, 0] + c * lay[:, 1]], axis=-1)
    xy = xy + pose[:, None, :2] + rng.normal(0, 0.0001, (n, 6, 2))
    return xy, t, pose


def test_synthetic_truth_is_recovered():
    xy, t, truth = _synthetic()
    pose, column, used, residual, phi0 = track_markers(
        xy[:, ::-1][:, [2, 0, 4, 1, 5, 3]], ROBOT.markers(), 3
    )
    assert used.all() and residual.max() < 0.0005
    np.testing.assert_allclose(pose[:, :2], truth[:, :2], atol=0.0002)
    np.testing.assert_allclose(pose[:, 2], truth[:, 2] - truth[0, 2], atol=0.01)
    # the 3-fold twin closest to the camera's x axis: 0.4 rad, not 0.4 +- 2.09
    assert phi0 == pytest.approx(0.4, abs=0.01)
    assert abs(motion_start(xy, t) - 60) <= 2


def test_a_lost_marker_does_not_move_the_hub():
    xy, t, truth = _synthetic(seed=1)
    xy[150:, 2] = xy[150:, 3]  # the tracker of one marker jumps onto its neighbour
    pose, _, used, _, _ = track_markers(xy, ROBOT.markers(), 3)
    assert (~used[150:]).sum(axis=1).max() == 1
    np.testing.assert_allclose(pose[:, :2], truth[:, :2], atol=0.0003)


def test_bad_files_are_refused(tmp_path):
    p = tmp_path / "x.npz"
    np.savez(p, tracking=np.zeros((20, 41)), t=np.arange(20.0), meta=json.dumps({"mm_per_px": 1}))
    with pytest.raises(TrackError, match=r"x\.npz: 'tracking' must be \(frames, 42\)"):
        load_marker_file(p)
    np.savez(p, tracking=np.zeros((20, 42)), t=np.zeros(20), meta=json.dumps({"mm_per_px": 1}))
    with pytest.raises(TrackError, match="time stamps do not increase at frame 1"):
        load_marker_file(p)
    np.savez(p, tracking=np.zeros((20, 42)), t=np.arange(20.0), meta=json.dumps({}))
    with pytest.raises(TrackError, match="meta.mm_per_px must be a positive number"):
        load_marker_file(p)
    np.savez(p, tracking=np.zeros((20, 42)), meta="{}")
    with pytest.raises(TrackError, match=r"missing \['t'\]"):
        load_marker_file(p)
