"""The camera agent over a real router, frame sources on real files, the offline
``terresoro localize`` command, world detection and the HD recording process."""

from __future__ import annotations

import json
import math
import subprocess
import threading
import time

import cv2
import numpy as np
import pytest
from support import ROOT, terresoro_cmd, wait_until

from agents.camera.calibration import load_calibration
from agents.camera.hd_record import start_hd_recorder
from agents.camera.sources import DeviceSource, FolderSource, SourceError, VideoSource, open_source
from agents.camera.world_detect import detect_world
from agents.sim.render import CameraModel, render_frame
from common.config import CameraSection
from common.world import load_world


@pytest.fixture(scope="module")
def scene():
    return load_world("world1"), CameraModel.default()


def _trajectory(n):
    t = np.arange(n)
    return np.column_stack([0.6 + 0.004 * t, 0.5 + 0.002 * t, 0.3 + 0.02 * t])


def _write_video(path, frames, fps=30.0):
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (640, 480))
    assert w.isOpened()
    for f in frames:
        w.write(f)
    w.release()


@pytest.fixture(scope="module")
def video(tmp_path_factory, scene):
    world, cam = scene
    rng = np.random.default_rng(0)
    poses = _trajectory(40)
    frames = [render_frame(world, p, 1 + k % 16, cam, rng) for k, p in enumerate(poses)]
    path = tmp_path_factory.mktemp("video") / "run.avi"
    _write_video(path, frames)
    return path, poses, frames


@pytest.mark.system
def test_localize_cli_writes_json_lines(tmp_path, video):
    path, poses, _ = video
    out = tmp_path / "poses.jsonl"
    r = subprocess.run(
        terresoro_cmd("localize", str(path), "--out", str(out)),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    lines = [json.loads(s) for s in out.read_text().splitlines()]
    assert len(lines) == len(poses)
    for line, pose in zip(lines, poses, strict=True):
        assert set(line) >= {
            "stamp",
            "seq",
            "x",
            "y",
            "theta",
            "markers_seen",
            "reconstructed",
            "quality",
        }
        # MJPG compression costs accuracy; still within a few millimetres.
        assert math.hypot(line["x"] - pose[0], line["y"] - pose[1]) < 0.004
    assert lines[3]["seq"] == 3 and lines[3]["stamp"] == pytest.approx(3 / 30.0)


@pytest.mark.system
def test_corrupt_video_and_bad_calibration_are_clear_errors(tmp_path):
    bad = tmp_path / "corrupt.avi"
    bad.write_bytes(b"RIFF\x00\x00\x00\x00AVI garbage" * 100)
    r = subprocess.run(
        terresoro_cmd("localize", str(bad), "--out", str(tmp_path / "p.jsonl")),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "cannot be decoded" in r.stderr
    with pytest.raises(SourceError, match="cannot be decoded"):
        VideoSource(bad)
    cal = tmp_path / "cal.json"
    cal.write_text(json.dumps({"format": "terresoro-camera-calibration", "width": 640}))
    r = subprocess.run(
        terresoro_cmd("localize", str(bad), "--calibration", str(cal), "--out", "x.jsonl"),
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "'height'" in r.stderr


def test_folder_source_skips_unreadable_files(tmp_path, video):
    _, _, frames = video
    for k in range(3):
        cv2.imwrite(str(tmp_path / f"f{k:03d}.png"), frames[k])
    (tmp_path / "f001b.png").write_bytes(b"not a png")
    src = open_source(str(tmp_path), CameraSection())
    assert isinstance(src, FolderSource)
    got = [src.read() for _ in range(4)]
    assert [g.seq for g in got[:3]] == [0, 1, 2] and got[3] is None and src.finished
    assert src.skipped == ["f001b.png"]
    assert np.array_equal(got[0].image, frames[0])
    with pytest.raises(SourceError, match="not a device"):
        open_source(str(tmp_path / "nothing"), CameraSection())


def test_folder_played_in_real_time(tmp_path, video):
    _, _, frames = video
    for k in range(6):
        cv2.imwrite(str(tmp_path / f"f{k:03d}.bmp"), frames[k])
    t_open = time.time()
    src = open_source(str(tmp_path), CameraSection(fps=20.0), realtime=True)
    got = [src.read() for _ in range(6)]
    # Frame k is due k/20 s after the first was delivered (so after the source opened), as a
    # camera delivers them: never early against that schedule (a frame late under load does
    # not delay the next ones).
    late = np.array([g.stamp for g in got]) - (t_open + np.arange(6) / 20.0)
    assert np.all(late >= -0.002) and np.all(late < 0.5), late
    assert src.read() is None and src.finished
    fast = open_source(str(tmp_path), CameraSection(fps=20.0))  # offline: no pacing
    assert fast.fps == 0


def test_device_that_disappears_is_reported_and_reopened(video):
    # A capture that ends (a video path opened as a device) stands in for a camera unplugged:
    # the source reports it, reopens, and delivers frames again.
    path, poses, _ = video
    events = []
    cfg = CameraSection(reopen_interval=0.01)
    src = DeviceSource(str(path), cfg, lambda kind, level, msg: events.append(kind))
    got = []

    def step():
        cap = src.read()
        if cap is not None:
            got.append(cap.seq)
        return "camera_reopened" in events

    wait_until(step, timeout=20, what="camera lost and reopened")
    assert events[:2] == ["camera_lost", "camera_reopened"]
    # Every frame numbered at capture; numbering goes on across the reopening.
    assert got == list(range(len(poses) + 1))
    assert src.read().seq == len(poses) + 1
    src.close()


def test_device_missing_at_start_is_reported_and_retried(video, tmp_path):
    path, poses, _ = video
    missing = tmp_path / "camera.avi"
    events = []
    src = DeviceSource(
        str(missing), CameraSection(reopen_interval=0.01), lambda k, lv, m: events.append((k, m))
    )
    assert events and events[0][0] == "camera_lost" and "camera.avi" in events[0][1]
    assert src.read() is None  # no frame, no exception: the agent keeps running
    missing.write_bytes(path.read_bytes())  # the camera appears
    first = wait_until(src.read, timeout=20, what="frames once the camera is there")
    assert first.seq == 0 and events[-1][0] == "camera_reopened"
    src.close()


def test_world_detection(scene):
    world, cam = scene
    cal = load_calibration()
    img = render_frame(world, (0.2, 0.9, 0.0), 1, cam, np.random.default_rng(0))
    wm = detect_world(img, cal, CameraSection())
    truth = world.rasterize(0.005).occupied
    got = wm.grid.occupied
    assert got.shape == truth.shape
    iou = (got & truth).sum() / (got | truth).sum()
    assert iou > 0.75
    assert math.dist(wm.goal, world.goal) < 0.005
    msg = wm.to_message()
    assert msg.grid.width == truth.shape[1] and msg.goal is not None


def test_hd_recorder_runs_in_its_own_process(tmp_path, video):
    path, poses, _ = video
    out = tmp_path / "hd.avi"
    rec = start_hd_recorder(str(path), out, width=0, height=0, fps=30.0)
    assert rec.proc.pid is not None
    wait_until(lambda: not rec.alive(), timeout=60, what="recorder to finish the file")
    assert rec.stop() == len(poses)
    cap = cv2.VideoCapture(str(out))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == len(poses)
    cap.release()


def _status_after(bus, send, item):
    send(item)
    return bus.query(bus.keys.topic("camera/status"), timeout=2.0)[0]


def _resend(pub, frame, poses):
    if any(p.stamp == frame.stamp for p in poses):
        return True
    pub.put(frame)
    return False


@pytest.mark.system
def test_bus_frames_come_back_as_poses(bus_config, router, scene, tmp_path):
    """A real `terresoro camera` process: frames on camera/frame -> pose with the frame's
    stamp; malformed and wrong-size frames are counted and dropped; world on request."""
    from common.bus import Bus
    from common.messages import Frame

    world, cam = scene
    proc = subprocess.Popen(
        terresoro_cmd("camera", "--connect", router.endpoint, "--source", "bus", "--publish-world"),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    bus = Bus(bus_config)
    try:
        poses, events = [], []
        lock = threading.Lock()

        def on_pose(p):
            with lock:
                poses.append(p)

        bus.subscribe("pose", on_pose, queue=1000)
        bus.subscribe("events", lambda e: events.append(e))
        worlds = []
        bus.subscribe("world", worlds.append)
        wait_until(
            lambda: any(a["agent"] == "camera" for a in bus.alive_agents(timeout=0.3)),
            timeout=30,
            what="camera agent alive",
        )
        pub = bus.publisher("camera/frame")
        rng = np.random.default_rng(1)
        truth = {}
        for k, pose in enumerate(_trajectory(12)):
            if k == 4:
                # Bad input in the middle of the stream: each sent (again) until counted,
                # since frames are best effort and the agent keeps only the newest.
                small = np.zeros((240, 320, 3), np.uint8)
                bad = Frame(
                    width=320,
                    height=240,
                    encoding="bgr8",
                    data=small.tobytes(),
                    stamp=1000.0 + k - 0.5,
                )
                wait_until(
                    lambda: _status_after(bus, pub.put_bytes, b"\x93garbage")["malformed"],
                    timeout=15,
                    interval=0.2,
                    what="malformed frame counted",
                )
                wait_until(
                    lambda b=bad: _status_after(bus, pub.put, b)["bad_frames"],
                    timeout=15,
                    interval=0.2,
                    what="wrong-size frame counted",
                )
            img = render_frame(world, pose, 1, cam, rng)
            stamp = 1000.0 + k
            truth[stamp] = pose
            frame = Frame(width=640, height=480, encoding="bgr8", data=img.tobytes(), stamp=stamp)
            if k % 3 == 2:  # JPEG frames too
                jpeg = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 95])[1].tobytes()
                frame = Frame(width=640, height=480, encoding="jpeg", data=jpeg, stamp=stamp)
            # Frames may be dropped (best effort, keep newest): send again until it is seen.
            wait_until(
                lambda f=frame: _resend(pub, f, poses),
                timeout=15,
                interval=0.2,
                what=f"pose for frame {k}",
            )
        for p in poses:
            t = truth[p.stamp]
            assert math.hypot(p.x - t[0], p.y - t[1]) < 0.002
            assert p.markers_seen >= 2 and p.source == "camera"
        status = wait_until(lambda: bus.query(bus.keys.topic("camera/status"), timeout=2.0))[0]
        assert status["malformed"] >= 1 and status["bad_frames"] >= 1
        assert status["poses"] == len(poses) >= 12  # a resent frame may count twice
        wait_until(lambda: [e for e in events if e.kind == "bad_frame"], what="bad_frame events")
        reply = bus.query(bus.keys.topic("camera/world"), timeout=5.0)
        assert reply and "error" not in reply[0], reply
        assert reply[0]["grid"]["width"] > 0 and reply[0]["goal"] is not None
        assert math.dist(reply[0]["goal"], world.goal) < 0.01
        # One world detected from the first frame (--publish-world), one for the request.
        wait_until(lambda: len(worlds) >= 2, timeout=10, what="world messages")
        assert all(w.source == "camera" and w.grid is not None for w in worlds)
    finally:
        bus.close()
        proc.terminate()
        out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out
    assert " poses" in out and " bad" in out and " malformed" in out


@pytest.mark.parametrize("realtime", [False, True], ids=["as-fast-as-decoded", "realtime"])
@pytest.mark.system
def test_agent_on_a_video_file_with_a_world_file(bus_config, router, video, realtime):
    """`terresoro camera --source VIDEO --world world1`: the world file is published on
    start, every frame's pose follows, and the agent exits when the file ends. With
    `--realtime` the frames come at the video's 30 fps, stamped when due."""
    from common.bus import Bus

    path, poses, _ = video
    bus = Bus(bus_config)
    got, worlds = [], []
    try:
        bus.subscribe("pose", got.append, queue=1000)
        bus.subscribe("world", worlds.append)
        proc = subprocess.run(
            terresoro_cmd(
                "camera", "--connect", router.endpoint, "--source", str(path), "--world", "world1"
            )
            + (["--realtime"] if realtime else []),
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert proc.returncode == 0, proc.stdout + proc.stderr
        wait_until(lambda: len(got) == len(poses), timeout=10, what="all poses")
        wait_until(lambda: worlds, timeout=10, what="world message")
    finally:
        bus.close()
    assert worlds[0].name == "world1" and len(worlds[0].obstacles) == 3
    assert f"{len(poses)} poses" in proc.stdout
    for p, t in zip(got, poses, strict=True):
        assert math.hypot(p.x - t[0], p.y - t[1]) < 0.004
    # Stamps are capture times, increasing with the frames.
    assert all(b.stamp > a.stamp for a, b in zip(got, got[1:], strict=False))
    span = got[-1].stamp - got[0].stamp
    if realtime:  # never early: 39 frame periods at least
        assert span >= (len(got) - 1) / 30.0 - 0.005, span


@pytest.mark.system
def test_paced_camera_prefers_its_pose_thread_and_times_each_pose(
    bus_config, router, video, tmp_path
):
    """Issue 25: with frames at a pace (`--realtime`) the pose thread asks for a real-time
    policy (granted or refused, it says which) and `--timing-file` splits each pose's
    latency; a file read as fast as it decodes does not ask (it would keep a core)."""
    path, poses, _ = video
    runs = {}
    for paced in (True, False):
        timing = tmp_path / f"t{paced}.json"
        proc = subprocess.run(
            terresoro_cmd("camera", "--connect", router.endpoint, "--source", str(path))
            + ["--timing-file", str(timing)]
            + (["--realtime"] if paced else []),
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert proc.returncode == 0, proc.stdout + proc.stderr
        runs[paced] = json.loads(timing.read_text())
    paced = runs[True]
    assert "SCHED_FIFO" in paced["pose_thread"] or "not permitted" in paced["pose_thread"]
    assert runs[False]["pose_thread"] == ""
    assert len(paced["poses"]) == len(poses)
    for stamp, step_start, step_end, put_end in paced["poses"]:
        assert stamp <= step_start <= step_end <= put_end
    # the GIL test's figures (issue 25): the pose thread's blocks per pose, the threads
    assert len(paced["blocks"]) == len(paced["poses"]) and min(paced["blocks"]) >= 0
    assert paced["threads"]["python:MainThread"]["cpu_ms"] > 0
