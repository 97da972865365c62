"""`terresoro log export --foxglove`: every message of the export decodes with Foxglove's
published schemas and validates against them (npm @foxglove/schemas), @mcap/core reads the
file, and the annotations land on the robot in the image."""

from __future__ import annotations

import base64
import json
import math
import subprocess

import cv2
import numpy as np
import pytest
from support import ROOT, terresoro_cmd
from support.foxglove_node import require_node, validate_log

from adapters.foxglove.image import RECONSTRUCTED, marker_colour
from adapters.foxglove.model import channel_topics
from agents.camera.calibration import load_calibration
from agents.camera.localizer import Localizer
from agents.recorder.log_writer import LogWriter
from agents.sim.render import CameraModel, marker_points, render_frame
from common import messages as m
from common.config import CameraSection
from common.world import load_world

SUPERVISOR_RUN = ROOT / "tests" / "data" / "supervisor_run.mcap"
T0 = 1_800_000_000.0
N = 30  # poses and frames, at 10 Hz of log time


def _plan(plan_id: int, x0: float, y0: float, reason: str) -> m.Plan:
    steps = [m.PlanStep("G", 3), m.PlanStep("B", 2)]
    predicted = [[x0 + 0.012 * k, y0 + 0.004 * k * k, 0.1 * k] for k in range(6)]
    return m.Plan(
        plan_id=plan_id, steps=steps, predicted=predicted, reason=reason, goal=[0.75, 0.3],
        goal_radius=0.05, start=predicted[0], stamp=T0,
    )  # fmt: skip


def _cover(cam: CameraModel, pose, i: int) -> dict:
    """render_frame arguments that lay the tether over marker ``i`` and out, away from the
    hub (so the localizer does not see that marker)."""
    mk = marker_points(pose)
    hub, over = cam.world_to_pixel([pose[:2], mk[i]])
    return {"tether_via": [tuple(mk[i])], "tether_anchor": tuple(hub + 1000.0 * (over - hub))}


def make_log(path) -> tuple[list[m.Pose], list[tuple[float, float, float]]]:
    """A short run on world1 (plus a concave polygon and a small occupancy grid): world,
    two plans (the first abandoned), statuses, an event, JPEG frames of the robot rendered
    by the simulator's renderer (the tether over marker 2 on every fourth frame), the poses the
    camera's localizer measures on them, and one malformed pose. Returns the poses and the
    true poses they were rendered at."""
    wmap = load_world("world1")
    world = wmap.to_message()
    world.polygons = [
        m.Polygon([[1.2, 0.7], [1.5, 0.7], [1.5, 0.95], [1.4, 0.95], [1.4, 0.8], [1.2, 0.8]])
    ]
    world.grid = m.Grid(
        resolution=0.05, origin_x=1.6, origin_y=0.1, width=4, height=3, data=bytes([0, 1, 1, 0] * 3)
    )
    world.stamp = T0
    log = LogWriter(path)
    k = "terresoro/r1/"
    log.write(k + "world", world.encode(), T0)
    log.write(k + "plan", _plan(1, 0.2, 0.3, "initial").encode(), T0 + 0.01)
    poses, truths = [], []
    states = [3, 15, 1]
    cam = CameraModel.default()
    localizer = Localizer(load_calibration(), CameraSection())
    for i in range(N):
        t = T0 + 0.1 * (i + 1)
        truth = (0.2 + 0.004 * i, 0.3 + 0.001 * i, 0.02 * i)
        state = states[i % 3]
        covered = _cover(cam, np.array(truth), 2) if i % 4 == 2 else {}
        img = render_frame(wmap, truth, state, cam, np.random.default_rng(i), **covered)
        est = localizer.step(img, t)
        # (The tether's own path hides a marker now and then too.)
        assert est is not None and (2 in est.reconstructed) == bool(covered), i
        pose = est.to_message()
        pose.seq = i
        poses.append(pose)
        truths.append(truth)
        ok, jpg = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 85])
        assert ok
        frame = m.Frame(
            width=img.shape[1],
            height=img.shape[0],
            encoding="jpeg",
            data=jpg.tobytes(),
            stamp=t,
            seq=i,
        )
        log.write(k + "camera/frame", frame.encode(), t)
        log.write(k + "pose", pose.encode(), t + 0.002)
        log.write(
            k + "gait/status",
            m.GaitStatus(gait="G", cycle=i // 3, state=state, done=False, stamp=t, seq=i).encode(),
            t + 0.003,
        )
        status = m.SupervisorStatus(
            mode="executing",
            distance_to_goal=0.5 - 0.01 * i,
            position_error=0.002 * i,
            heading_error=-0.01 * i,
            replans=int(i >= 15),
            plan_id=1 + int(i >= 15),
            stamp=t,
            seq=i,
        )
        log.write(k + "supervisor/status", status.encode(), t + 0.004)
        if i == 10:
            log.write(
                k + "events",
                m.Event(
                    kind="tracking_lost", message="2 markers covered", level="warning", stamp=t
                ).encode(),
                t + 0.005,
            )
            log.write(k + "pose", b"\x93not-a-map", t + 0.006)  # malformed: skipped, counted
        if i == 15:
            log.write(k + "plan", _plan(2, pose.x, pose.y, "error_threshold").encode(), t + 0.007)
    log.close()
    return poses, truths  # fmt: skip


def _export(src, out, *extra) -> subprocess.CompletedProcess:
    return subprocess.run(
        terresoro_cmd("log", "export", str(src), "--foxglove", "-o", str(out), *extra),
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip


def _rgba(rgb) -> dict[str, float]:
    return {"r": rgb[0], "g": rgb[1], "b": rgb[2], "a": 1.0}


def _by_topic(summary: dict) -> dict[str, dict]:
    return {c["topic"]: c for c in summary["channels"]}


def _draw(image: np.ndarray, notes: dict) -> np.ndarray:
    """Draw decoded foxglove.ImageAnnotations on an image, as Foxglove's Image panel does."""
    out = image.copy()

    def bgr(c):
        return (int(c["b"] * 255), int(c["g"] * 255), int(c["r"] * 255))

    for p in notes["points"]:
        pts = np.array([[q["x"], q["y"]] for q in p["points"]], np.int32)
        if p["type"] == 4:  # LINE_LIST
            for a, b in zip(pts[::2], pts[1::2], strict=False):
                cv2.line(out, tuple(a), tuple(b), bgr(p["outline_color"]), 2, cv2.LINE_AA)
        else:
            cv2.polylines(out, [pts], p["type"] == 2, bgr(p["outline_color"]), 2, cv2.LINE_AA)
    for c in notes["circles"]:
        centre = (int(round(c["position"]["x"])), int(round(c["position"]["y"])))
        cv2.circle(out, centre, int(c["diameter"] / 2), bgr(c["outline_color"]), 1, cv2.LINE_AA)
    for t in notes["texts"]:
        pos = (int(t["position"]["x"]), int(t["position"]["y"]))
        cv2.putText(
            out, t["text"], pos, cv2.FONT_HERSHEY_SIMPLEX, 0.4, bgr(t["text_color"]), 1, cv2.LINE_AA
        )
    return out


def test_export_validates_against_foxglove_schemas_and_annotates_the_robot(tmp_path):
    require_node()
    src, out = tmp_path / "run.mcap", tmp_path / "run.foxglove.mcap"
    poses, truths = make_log(src)
    res = _export(src, out)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "1 malformed messages skipped" in res.stdout and "15 images" in res.stdout
    images, notes = tmp_path / "images.jsonl", tmp_path / "notes.jsonl"
    rc, summary = validate_log(out, ("/r1/camera/image", images), ("/r1/camera/annotations", notes))
    assert rc == 0 and summary["errors"] == [], summary["errors"]
    channels = _by_topic(summary)
    expected = channel_topics("r1")
    for topic, c in channels.items():
        assert expected[topic] == c["schema"], (topic, c)
        assert c["invalid"] == 0
    shown = {t: c["count"] for t, c in channels.items()}
    assert shown["/r1/pose"] == N and shown["/r1/tf"] == N  # every valid pose, none lost
    assert shown["/r1/camera/image"] == shown["/r1/camera/annotations"] == 15  # 10 Hz -> 5 Hz
    assert shown["/r1/scene/grid"] == 1 and shown["/r1/scene/plan"] == 2
    assert shown["/r1/supervisor/status"] == N and shown["/r1/gait/status"] == N
    assert summary["messages"] == sum(shown.values())

    # The first image and its annotations, decoded by the Node client: the hub circle sits
    # where the simulator's camera put the hub (the orange body), the markers around it.
    first_img = json.loads(images.read_text().splitlines()[0])["message"]
    first_notes = json.loads(notes.read_text().splitlines()[0])["message"]
    assert first_img["format"] == "jpeg" and first_img["frame_id"] == "camera"
    jpeg = np.frombuffer(base64.b64decode(first_img["data"]), np.uint8)
    frame = cv2.imdecode(jpeg, cv2.IMREAD_COLOR)
    assert frame.shape == (480, 640, 3)
    pose = poses[0]
    ((u, v),) = CameraModel.default().world_to_pixel([[pose.x, pose.y]])
    hub = first_notes["circles"][0]["position"]
    assert math.hypot(hub["x"] - u, hub["y"] - v) < 0.5
    b, g, r = frame[int(round(v)), int(round(u))].astype(int)
    assert r > b + 80 and r > g, "the hub pixel is not the orange body"
    markers = first_notes["circles"][1:]
    assert len(markers) == 4
    for c in markers:
        d = math.hypot(c["position"]["x"] - u, c["position"]["y"] - v)
        assert 5 < d < 15  # 3-4 cm from the hub at ~0.3 px/mm
    kinds = sorted(p["type"] for p in first_notes["points"])
    assert kinds == [2, 3, 4]  # goal ring (loop), plan (strip), heading (list): no path yet
    cv2.imwrite(str(tmp_path / "annotated.png"), _draw(frame, first_notes))

    # Every image's markers, by id: a detected one at its blob centroid, within a pixel of
    # where the simulator's camera rendered that marker, in the id's colour; the one under
    # the tether where the fitted pose puts it, in orange.
    cam = CameraModel.default()
    frame_of = {round(p.stamp, 3): k for k, p in enumerate(poses)}
    reconstructed_seen = 0
    for line in notes.read_text().splitlines():
        note = json.loads(line)["message"]
        ts = note["circles"][0]["timestamp"]
        k = frame_of[round(ts["sec"] + ts["nsec"] * 1e-9, 3)]
        rendered = cam.world_to_pixel(marker_points(np.array(truths[k])))
        markers = note["circles"][1:]
        assert len(markers) == 4
        for i, c in enumerate(markers):
            error = math.hypot(
                c["position"]["x"] - rendered[i][0], c["position"]["y"] - rendered[i][1]
            )
            colour = {key: pytest.approx(v) for key, v in c["outline_color"].items()}
            if i in poses[k].reconstructed:
                reconstructed_seen += 1
                assert colour == _rgba(RECONSTRUCTED) and error < 2.0, (k, i, error)
            else:
                assert colour == _rgba(marker_colour(i)) and error < 1.0, (k, i, error)
    assert reconstructed_seen >= 5


def test_export_of_a_recorded_closed_loop_run(tmp_path):
    require_node()
    out = tmp_path / "supervisor_run.foxglove.mcap"
    res = _export(SUPERVISOR_RUN, out)
    assert res.returncode == 0, res.stdout + res.stderr
    rc, summary = validate_log(out)
    assert rc == 0 and summary["errors"] == [], summary["errors"]
    shown = {c["topic"]: c["count"] for c in summary["channels"]}
    assert shown["/r1/pose"] == 501 and shown["/r1/supervisor/status"] == 178
    assert shown["/r1/plan"] == 11 and shown["/r1/scene/plan"] == 11
    assert shown["/r1/log"] >= 20 + 11  # the 20 events and a line per plan


def test_the_validator_refuses_a_message_that_is_not_its_schema(tmp_path):
    """The check above can fail: a PoseInFrame channel carrying a Log's bytes is refused."""
    import foxglove
    from foxglove.channels import PoseInFrameChannel

    require_node()
    from adapters.foxglove.status import text_log

    path = tmp_path / "bad.mcap"
    ctx = foxglove.Context()
    with foxglove.open_mcap(path, context=ctx):
        ch = foxglove.Channel(
            "/bad",
            schema=PoseInFrameChannel("/x", context=ctx).schema(),
            message_encoding="protobuf",
            context=ctx,
        )
        ch.log(text_log(T0, "info", "test", "x" * 40).encode())
    rc, summary = validate_log(path)
    assert rc == 1 and summary["errors"] and summary["errors"][0]["topic"] == "/bad"  # fmt: skip


@pytest.mark.parametrize(
    "case, why",
    [
        ("not_mcap", "not an MCAP file"),
        ("exists", "already exists"),
        ("same", "would overwrite"),
        ("unwritable", "cannot write"),
    ],
)
def test_export_refuses_bad_input_with_path_and_reason(tmp_path, case, why):
    src = tmp_path / "run.mcap"
    out = tmp_path / "out.mcap"
    if case == "not_mcap":
        src.write_text("hello")
    else:
        src.write_bytes(SUPERVISOR_RUN.read_bytes())
    if case == "exists":
        out.write_bytes(b"keep me")
    if case == "unwritable":
        out = "/proc/view-export.mcap"  # not even root can create a file there
    res = _export(src, src if case == "same" else out)
    assert res.returncode == 2
    named = {"exists": out, "unwritable": out}.get(case, src)
    assert why in res.stderr and str(named) in res.stderr, res.stderr
    if case == "exists":
        assert out.read_bytes() == b"keep me"
    assert SUPERVISOR_RUN.read_bytes() == src.read_bytes() or case == "not_mcap"
