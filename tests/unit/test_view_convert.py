"""The view's pure parts: the robot's drawing from its limb state, rotations, polygons,
the measured path, the camera projection (against the camera agent's own), goals parsed
from Foxglove clients, and what the model keeps for late clients."""

from __future__ import annotations

import json
import math

import foxglove
import msgspec
import pytest
from mcap.reader import make_reader

from adapters.foxglove.geometry import (
    PathTrail,
    limb_bits,
    limb_shapes,
    triangulate,
    yaw_quaternion,
)
from adapters.foxglove.model import ViewModel, ViewSettings
from adapters.foxglove.projection import ProjectionError, load_projection
from adapters.foxglove.status import GoalError, goal_from_client
from agents.camera.calibration import load_calibration
from common import messages as m


def test_limb_shapes_follow_the_state_bits_limb_1_along_x():
    relaxed = limb_shapes(1)  # 0000
    assert [s.curled for s in relaxed] == [False] * 4
    curled = limb_shapes(16)  # 1111
    assert all(s.curled for s in curled)
    assert all(
        c.length < r.length and c.width > r.width for c, r in zip(curled, relaxed, strict=True)
    )
    nine = limb_shapes(9)  # 1000: limb 1 alone curled
    assert [s.curled for s in nine] == [True, False, False, False]
    assert nine[0].tip[0] > 0 and abs(nine[0].tip[1]) < 1e-12  # limb 1 along +x
    assert nine[1].tip[1] > 0 and abs(nine[1].tip[0]) < 1e-12  # limb 2 along +y
    assert limb_bits(3) == (0, 0, 1, 0)
    assert [s.curled for s in limb_shapes(None)] == [False] * 4
    for bad in (0, 17, 2.0, True):
        with pytest.raises(ValueError, match="not in 1..16"):
            limb_bits(bad)


def test_yaw_quaternion_rotates_about_z():
    x, y, z, w = yaw_quaternion(math.pi / 2)
    assert (
        (x, y) == (0.0, 0.0)
        and z == pytest.approx(math.sqrt(0.5))
        and w == pytest.approx(math.sqrt(0.5))
    )


def _area(pts):
    return 0.5 * abs(
        sum(pts[i][0] * pts[i - 1][1] - pts[i - 1][0] * pts[i][1] for i in range(len(pts)))
    )


@pytest.mark.parametrize(
    "poly",
    [
        [(0, 0), (1, 0), (1, 1), (0, 1)],
        [(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)],  # an L: concave
        [(0, 2), (1, 2), (1, 1), (2, 1), (2, 0), (0, 0)],  # the same L, clockwise
    ],
)
def test_triangulate_covers_the_polygon(poly):
    tris = triangulate(poly)
    assert len(tris) == len(poly) - 2
    assert sum(_area([poly[i] for i in t]) for t in tris) == pytest.approx(_area(poly))


def test_path_trail_keeps_spacing_and_bounds_its_length():
    trail = PathTrail(spacing=0.01, limit=10)
    assert trail.add(0, 0) and not trail.add(0, 0)
    assert trail.add(0.005, 0) and trail.add(0.008, 0)
    assert trail.points == [(0, 0), (0.008, 0)]  # the head moves until 1 cm is gone
    assert trail.add(0.012, 0) and trail.points == [(0, 0), (0.008, 0), (0.012, 0)]
    for i in range(100):
        trail.add(0.02 * (i + 1), 0)
    assert len(trail.points) <= 10 and trail.points[0] == (0, 0)
    assert trail.points[-1] == (2.0, 0)  # the newest point is never dropped


def test_projection_matches_the_camera_agents_calibration():
    proj, cal = load_projection(), load_calibration()
    pts = [(0.2, 0.3), (1.0, 0.5), (1.9, 1.0)]
    for (u, v), (cu, cv) in zip(proj.to_pixels(pts), cal.world_to_pixel(pts).tolist(), strict=True):
        assert (u, v) == pytest.approx((cu, cv), abs=1e-9)
    ((u2, v2),) = proj.to_pixels(pts[:1], (1280, 960))  # the same camera at twice the size
    ((u1, v1),) = proj.to_pixels(pts[:1])
    assert (u2, v2) == pytest.approx((2 * u1, 2 * v1))
    assert len(proj.marker_layout) == 4
    assert proj.markers(1.0, 1.0, math.pi)[0] == pytest.approx((1.0 - 0.038, 1.0))  # fmt: skip


def test_a_bad_calibration_file_is_refused_naming_file_and_field(tmp_path):
    with pytest.raises(ProjectionError, match="cannot read calibration file .*nope.json"):
        load_projection(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    with pytest.raises(ProjectionError, match="not valid JSON"):
        load_projection(bad)
    doc = json.loads(load_projection().path and open(load_projection().path).read())
    doc["homography"] = [[1, 0], [0, 1]]
    bad.write_text(json.dumps(doc))
    with pytest.raises(
        ProjectionError, match=f"{bad}.*'homography' must be 3x3, got shape \\[2, 2\\]"
    ):
        load_projection(bad)


@pytest.mark.parametrize(
    "doc, frame",
    [
        ({"header": {"frame_id": "world"}, "point": {"x": 1.5, "y": 0.25, "z": 0}}, "world"),
        (
            {
                "header": {"frame_id": "world"},
                "pose": {"position": {"x": 1.5, "y": 0.25}, "orientation": {}},
            },
            "world",
        ),
        (
            {"header": {}, "pose": {"pose": {"position": {"x": 1.5, "y": 0.25}}, "covariance": []}},
            "",
        ),
        (
            {"frame_id": "world", "pose": {"position": {"x": 1.5, "y": 0.25}}},
            "world",
        ),  # PoseInFrame
        ({"x": 1.5, "y": 0.25}, ""),
    ],
)
def test_goal_from_what_foxglove_publishes(doc, frame):
    assert goal_from_client(json.dumps(doc).encode()) == (1.5, 0.25, frame)


@pytest.mark.parametrize(
    "data, why",
    [
        (b"\xff\xfe", "not JSON"),
        (b"[1, 2]", "must be a JSON object"),
        (b'{"point": {"x": "1", "y": 2}}', "must be numbers"),
        (b'{"point": {"x": NaN, "y": 2}}', "must be finite"),
        (b'{"header": {"frame_id": 3}, "point": {"x": 1, "y": 2}}', "frame_id must be a string"),
        (b'{"orientation": {"w": 1}}', "no position"),
        (b"{" + b" " * 70000 + b"}", "too large"),
    ],
)
def test_goal_garbage_is_refused_with_the_reason(data, why):
    with pytest.raises(GoalError, match=why):
        goal_from_client(data)


def test_view_settings_refuse_bad_values():
    for kw, why in [({"image_rate": -1}, "image rate"), ({"jpeg_quality": 0}, "JPEG quality"),
                    ({"path_rate": 0}, "path rate")]:  # fmt: skip
        with pytest.raises(ValueError, match=why):
            ViewSettings(**kw)


def _counts(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        return {
            summary.channels[c].topic: n
            for c, n in summary.statistics.channel_message_counts.items()
        }


def test_model_keeps_the_scene_for_a_late_client_and_the_abandoned_plans(tmp_path):
    path = tmp_path / "view.mcap"
    ctx = foxglove.Context()
    with foxglove.open_mcap(path, context=ctx):
        view = ViewModel("r1", ctx)
        t = 1_800_000_000_000_000_000
        world = m.World(name="w", width=1.0, height=1.0, goal=[0.8, 0.5], goal_radius=0.04)
        assert view.handle("world", world, t)
        assert view.goal_radius() == 0.04
        assert view.handle("goal", m.Goal(x=0.6, y=0.5, radius=0.03), t + 1)
        assert view.goal_radius() == 0.03
        plan = m.Plan(plan_id=1, steps=[m.PlanStep("G", 1)], predicted=[[0.2, 0.5, 0], [0.25, 0.5, 0]], goal=[0.6, 0.5], goal_radius=0.03)  # fmt: skip
        view.handle("plan", plan, t + 2)
        view.handle(
            "plan", msgspec.structs.replace(plan, plan_id=2, reason="error_threshold"), t + 3
        )
        assert [p.plan_id for p in view._abandoned] == [1]
        assert not view.handle(
            "gait/command", m.GaitCommand(gait="G", states=[1, 3], cycles=1), t + 4
        )
        # A late client: the world, the goal, the plan's scene and summary again.
        assert view.republish(t + 5) == 4
        view.close()
    counts = _counts(path)
    assert counts["/r1/scene/world"] == 2 + 2 and counts["/r1/scene/plan"] == 2 + 1
    assert counts["/r1/plan"] == 2 + 1
    assert counts["/r1/log"] == 1 + 2  # the goal line, one line per plan


@pytest.mark.system
def test_the_shipped_layout_is_current_and_names_the_views_channels(tmp_path):
    import subprocess
    import sys

    from support import ROOT

    from adapters.foxglove.model import channel_topics
    from adapters.foxglove.status import GOAL_TOPICS

    out = tmp_path / "layout.json"
    subprocess.run([sys.executable, str(ROOT / "docs" / "make_foxglove_layout.py"), "r1", str(out)],
                   check=True, capture_output=True)  # fmt: skip
    shipped = ROOT / "docs" / "foxglove-layout.json"
    assert out.read_text() == shipped.read_text(), "run docs/make_foxglove_layout.py"
    names: list[str] = []

    def walk(v):
        if isinstance(v, dict):
            for k, x in v.items():
                walk(k)
                walk(x)
        elif isinstance(v, list):
            for x in v:
                walk(x)
        elif isinstance(v, str) and v.startswith("/"):
            names.append(v)

    walk(json.loads(shipped.read_text()))
    topics = channel_topics("r1")
    for name in names:
        topic, _, field = name.partition(".")
        assert topic in topics or topic in GOAL_TOPICS, name
        if field:  # a plotted field: one the channel's JSON Schema has
            from adapters.foxglove import status

            schema = {
                s["title"]: s
                for s in (
                    status.SUPERVISOR_SCHEMA,
                    status.GAIT_SCHEMA,
                    status.PLAN_SCHEMA,
                    status.SURFACE_SCHEMA,
                )
            }
            root = field.split("[")[0].split(".")[0]  # probabilities[:]{surface=="x"}.p
            assert root in schema[topics[topic]]["properties"], name
    assert {"/r1/camera/image", "/r1/camera/annotations", "/r1/log", "/r1/scene/world"} <= set(
        names
    )


@pytest.mark.parametrize(
    "args, why",
    [
        (["--set", "view.jpeg_quality=0"], "'view.jpeg_quality' = 0: must be in 1..100"),
        (["--set", "view.port=70000"], "'view.port' = 70000: must be in 0..65535"),
        (["--image-rate", "-1"], "image rate must be >= 0"),
        (["--calibration", "/nonexistent/cal.json"], "cannot read calibration file /nonexistent"),
        (["--robots", "r1,bad/id"], "robot id 'bad/id' is not valid"),
    ],
)
@pytest.mark.system
def test_view_refuses_bad_settings_before_serving(args, why):
    import subprocess

    from support import ROOT, terresoro_cmd

    res = subprocess.run(terresoro_cmd("view", "--connect", "tcp/127.0.0.1:1", *args), cwd=ROOT,
                         capture_output=True, text=True, timeout=60)  # fmt: skip
    assert res.returncode == 2 and why in res.stderr, res.stderr


def test_annotations_mark_a_degraded_pose():
    from adapters.foxglove.image import annotations

    proj = load_projection()
    good = annotations(1.0, (640, 480), proj, m.Pose(x=0.5, y=0.5, theta=0.0, markers_seen=4))
    bad = annotations(1.0, (640, 480), proj, m.Pose(x=0.5, y=0.5, theta=0.0, markers_seen=1))
    assert "DEGRADED" in repr(bad) and "DEGRADED" not in repr(good)
    assert "r: 1.0, g: 0.2, b: 0.2" in repr(bad) and "r: 1.0, g: 0.2, b: 0.2" not in repr(good)


def test_markers_are_drawn_where_detected_and_the_hidden_ones_where_fitted():
    from adapters.foxglove.image import FITTED, RECONSTRUCTED, marker_colour, marker_marks

    proj = load_projection()
    fitted = proj.to_pixels(proj.markers(0.5, 0.5, 0.3))
    old = m.Pose(x=0.5, y=0.5, theta=0.3, markers_seen=3, reconstructed=[1])  # no pixels
    assert [(i, c) for i, _, _, c, _ in marker_marks((640, 480), proj, old)] == [
        (0, FITTED), (1, RECONSTRUCTED), (2, FITTED), (3, FITTED)
    ]  # fmt: skip
    px = [[100.0, 50.0], [], [110.5, 60.25], [90.0, 40.0]]
    new = m.Pose(x=0.5, y=0.5, theta=0.3, markers_seen=3, reconstructed=[1], markers_px=px)
    # A frame shown at half size: the centroids scale with it, like the fitted positions.
    marks = marker_marks((320, 240), proj, new)
    assert [(i, u, v, c, d) for i, u, v, c, d in marks if d] == [
        (0, 50.0, 25.0, marker_colour(0), True),
        (2, 55.25, 30.125, marker_colour(2), True),
        (3, 45.0, 20.0, marker_colour(3), True),
    ]
    (hidden,) = [mk for mk in marks if not mk[4]]
    assert hidden[0] == 1 and hidden[3] == RECONSTRUCTED
    assert hidden[1:3] == pytest.approx((fitted[1][0] / 2, fitted[1][1] / 2))
    assert len({marker_colour(i) for i in range(4)} | {FITTED, RECONSTRUCTED}) == 6


def test_frequent_channels_are_built_only_for_a_listener_and_the_transform_comes_late(tmp_path):
    ctx = foxglove.Context()
    view = ViewModel("r1", ctx)
    t = 1_800_000_000_000_000_000
    for i in range(5):  # nobody listens: nothing is built
        view.handle("pose", m.Pose(x=0.1 * i, y=0.2, theta=0.0), t + i)
        view.handle("sim/truth", m.SimTruth(x=0.1, y=0.2, theta=0.0), t + i)
    path = tmp_path / "late.mcap"
    with foxglove.open_mcap(path, context=ctx):  # a listener comes
        assert view.republish(t + 10) >= 1  # the transform of the last pose, at once
        view.handle("pose", m.Pose(x=0.5, y=0.2, theta=0.0), t + 11)
        view.close()
    counts = _counts(path)
    assert counts["/r1/tf"] == 2 and counts["/r1/pose"] == 1
    assert "/r1/sim/truth" not in counts or counts["/r1/sim/truth"] == 0
