"""``terresoro plot``: the paper's Fig. 5 panels drawn from a log alone."""

from __future__ import annotations

import math
import subprocess
import xml.etree.ElementTree as ET

import cv2
import numpy as np
import pytest
from support import ROOT, terresoro_cmd
from support.pixels import WHITE, near, rgb

from agents.recorder.log_writer import LogWriter
from agents.recorder.plot import PANELS, collect, plot_file, plot_run, robot_clock
from common.figures import data_to_pixel, to_rgb
from common.messages import (
    Event,
    GaitCommand,
    Goal,
    Plan,
    PlanStep,
    Pose,
    Rect,
    SimTruth,
    SupervisorStatus,
    World,
)

T0 = 1_770_000_000.0


def _run_messages(sim_speed: float | None = None):
    """A small synthetic run: two plans (one re-plan), 60 poses over 36 s, statuses,
    commands; with ``sim_speed``, sim truths whose clock runs that much faster."""
    world = World(
        name="w",
        width=1.0,
        height=0.6,
        obstacles=[Rect(0.5, 0.3, 0.05, 0.1)],
        start=[0.1, 0.3, 0.0],
        goal=[0.9, 0.3],
        goal_radius=0.05,
        stamp=T0,
    )
    goal = Goal(x=0.9, y=0.3, radius=0.05, stamp=T0)
    p1 = Plan(
        plan_id=1,
        steps=[PlanStep("R", 2), PlanStep("T1", 4)],
        predicted=[[0.1, 0.3, 0], [0.1, 0.3, 0.3], [0.1, 0.3, 0.6]]
        + [[0.1 + 0.08 * k, 0.3 + 0.06 * k, 0.6] for k in range(1, 5)],
        start=[0.1, 0.3, 0],
        goal=[0.9, 0.3],
        stamp=T0 + 1,
    )
    p2 = Plan(
        plan_id=2,
        steps=[PlanStep("T2", 4)],
        reason="error_threshold",
        predicted=[[0.3, 0.42, 0.1]]
        + [[0.3 + 0.15 * k, 0.42 - 0.03 * k, 0.1] for k in range(1, 5)],
        start=[0.3, 0.42, 0.1],
        goal=[0.9, 0.3],
        stamp=T0 + 20,
    )
    msgs = [world, goal, p1, p2]
    msgs += [
        GaitCommand(gait=g, states=[1, 2], cycles=2, stamp=T0 + t)
        for g, t in (("R", 1.5), ("T1", 5), ("T2", 21))
    ]
    for i in range(60):
        t = T0 + 1 + i * 0.6
        if i < 30:
            x, y = 0.1 + 0.2 * i / 30, 0.3 + 0.12 * i / 30
        else:  # off plan 2 by up to 4 cm, so that the plan shows beside it
            u = (i - 30) / 29
            x, y = 0.3 + 0.58 * u, 0.42 - 0.12 * u + 0.04 * math.sin(math.pi * u)
        msgs.append(Pose(x=x, y=y, theta=0.1, stamp=t, seq=i))
        err = 0.01 + 0.002 * (i % 30)
        msgs.append(
            SupervisorStatus(
                mode="executing",
                position_error=err,
                heading_error=math.radians(3 + i % 30),
                stamp=t,
            )
        )
    if sim_speed:
        msgs += [
            SimTruth(x=0, y=0, theta=0, state=1, sim_time=5 + sim_speed * k, stamp=T0 - 1 + k)
            for k in range(40)
        ]
    return msgs


def _axes(fig):
    return {ax.get_label(): ax for ax in fig.axes if ax.get_label() in PANELS}


def test_plot_run_draws_each_panel_where_the_run_was():
    msgs = _run_messages()
    run = collect(reversed(msgs))  # order does not matter: sorted by stamp
    assert [p.plan_id for p in run.plans] == [1, 2] and len(run.poses) == 60
    fig = plot_run(msgs, title="synthetic")
    img = to_rgb(fig)
    assert img.shape == (672, 1920, 3)
    ax = _axes(fig)
    assert set(ax) == set(PANELS)
    scene, paths = ax["scene"], ax["paths"]
    # Scene: the whole floor, the obstacle, the measured path along every pose, the target.
    assert scene.get_xlim() == (0.0, 1.0) and scene.get_ylim() == (0.0, 0.6)
    assert near(img, scene, 0.5, 0.3, rgb("obstacle"))
    on_path = [near(img, scene, p.x, p.y, rgb("measured"), r=1) for p in run.poses]
    assert sum(on_path) >= 0.8 * len(on_path)
    assert near(img, scene, 0.9, 0.3, rgb("goal"), r=1)
    assert near(img, scene, 0.9, 0.35, rgb("goal"), r=1)  # the 5 cm acceptance circle
    assert near(img, scene, 0.2, 0.1, WHITE, tol=5)  # empty floor
    # Paths: zoomed on the run; measured path, plan 2 beside it, plan 1's abandoned rest.
    x0, x1 = paths.get_xlim()
    assert 0.0 < x0 < 0.1 and x1 == 1.0  # the floor ends there
    on_path = [near(img, paths, p.x, p.y, rgb("executed"), r=1) for p in run.poses]
    assert sum(on_path) >= 0.9 * len(on_path)
    assert near(img, paths, 0.6, 0.36, rgb("planned"), r=1)  # plan 2 at half way
    assert not near(img, paths, 0.6, 0.36, rgb("executed"), r=1)  # 4 cm off the path
    assert near(img, paths, 0.38, 0.51, rgb("abandoned"), r=3)  # dotted
    assert near(img, paths, 0.3, 0.42, rgb("replan"), r=2)  # where plan 2 started
    assert near(img, paths, 0.8, 0.5, WHITE, tol=5)
    # Errors: against the robot's time (real seconds here, from the first message).
    pos, head = ax["position error"], ax["heading error"]
    assert head.get_xlabel() == "time (s)"
    st = run.statuses
    pts = [(s.stamp - st[0].stamp, s.position_error) for s in st]
    assert sum(near(img, pos, t, e, rgb("executed"), r=1) for t, e in pts) >= 0.9 * len(pts)
    pts = [(s.stamp - st[0].stamp, math.degrees(s.heading_error)) for s in st]
    assert sum(near(img, head, t, e, rgb("heading"), r=1) for t, e in pts) >= 0.9 * len(pts)
    ymid = np.mean(pos.get_ylim())
    assert near(img, pos, 19.0, ymid, rgb("replan"), r=1)  # the re-plan 19 s in
    assert near(img, pos, 27.0, 0.01, WHITE, tol=5)  # below the error line, off the grid
    # Without supervisor statuses the error panels say so instead of inventing errors.
    bare = plot_run([m for m in msgs if not isinstance(m, SupervisorStatus)])
    bare_pos = _axes(bare)["position error"]
    assert [t.get_text() for t in bare_pos.texts] == ["no supervisor/status in this log"]
    assert not [ln for ln in bare_pos.lines if ln.get_label() == "position error"]


@pytest.mark.slow  # over 2 s: the full suite runs it, the fast lane does not
def test_errors_are_drawn_in_sim_time_in_a_simulated_run():
    msgs = _run_messages(sim_speed=20.0)
    run = collect(msgs)
    clock = robot_clock(run)
    assert clock.simulated and clock.rate == pytest.approx(20.0)
    assert clock(run.t0 + 2.0) == pytest.approx(40.0)
    fig = plot_run(msgs)
    img = to_rgb(fig)
    head = _axes(fig)["heading error"]
    assert head.get_xlabel() == "sim time (s)"
    last = run.statuses[-1]
    t_end = 20.0 * (last.stamp - run.t0)  # 708 s of sim time for 35.4 s of stamps
    assert head.get_xlim()[1] == pytest.approx(t_end, rel=0.06)
    assert near(img, head, t_end, math.degrees(last.heading_error), rgb("heading"), r=2)
    assert near(img, _axes(fig)["position error"], 20.0 * 19.0, 0.02, rgb("replan"), r=1)
    # Without truths, the sim's events give its clock: status samples, else its speed.
    events = [
        Event(kind="sim_status", source="sim", data={"sim_time": 50.0 + 10 * k}, stamp=T0 + k)
        for k in range(3)
    ]
    assert robot_clock(collect(_run_messages() + events)).rate == pytest.approx(10.0)
    started = Event(kind="sim_started", source="sim", data={"speed": 5.0}, stamp=T0)
    assert robot_clock(collect(_run_messages() + [started])).rate == 5.0
    assert not robot_clock(collect(_run_messages())).simulated


@pytest.mark.slow  # over 2 s: the full suite runs it, the fast lane does not
def test_recorded_demo_run_is_plotted_in_sim_time():
    """The world1 demo log in tests/data (20x, sim_status events, no sim/truth)."""
    log = ROOT / "tests" / "data" / "supervisor_run.mcap"
    fig = plot_file(log)
    assert fig._suptitle.get_text() == "supervisor_run.mcap"
    ax = _axes(fig)
    assert ax["heading error"].get_xlabel() == "sim time (s)"
    # 33 s of stamps at 20x: the errors span about 660 s of sim time, not 33.
    assert 600 < ax["heading error"].get_xlim()[1] < 720
    img = to_rgb(fig)
    scene = ax["scene"]
    for ob in fig.axes[0].patches[:3]:  # the world's obstacles, red at their centres
        cx, cy = ob.get_xy().mean(axis=0)
        assert near(img, scene, cx, cy, rgb("obstacle"))
    c, r = data_to_pixel(scene, 0.75, 0.3)[0]  # the goal's X
    assert 0 < c < img.shape[1] and 0 < r < img.shape[0]
    assert near(img, scene, 0.75, 0.3, rgb("goal"), r=1)


@pytest.mark.system
def test_plot_command_reads_a_log(tmp_path):
    log = LogWriter(tmp_path / "run.mcap")
    for m in _run_messages():
        log.write(f"terresoro/r1/{m.TOPIC}", m.encode(), m.stamp + 0.001)
    log.write("terresoro/r1/pose", b"\xc1garbage", T0 + 50)  # skipped, not fatal
    log.close()

    def plot(*args):
        return subprocess.run(
            terresoro_cmd("plot", *args), cwd=ROOT, capture_output=True, text=True, timeout=60
        )

    png = tmp_path / "out" / "run.png"
    p = plot(str(tmp_path / "run.mcap"), "-o", str(png))
    assert p.returncode == 0, p.stderr
    assert "1920x672 px at 120 dpi" in p.stdout
    img = cv2.imread(str(png))
    assert img is not None and img.shape == (672, 1920, 3)
    assert np.array_equal(img[..., ::-1], to_rgb(plot_file(tmp_path / "run.mcap")))
    svg = tmp_path / "run.svg"
    assert plot(str(tmp_path / "run.mcap"), "-o", str(svg)).returncode == 0
    ids = {e.get("id") for e in ET.parse(svg).getroot().iter()}
    assert {"scene-measured-path", "paths-measured-path"} <= ids
    p = plot(str(tmp_path / "missing.mcap"), "-o", str(tmp_path / "run.jpg"))
    assert p.returncode == 2 and "unknown figure format '.jpg'" in p.stderr
    empty = LogWriter(tmp_path / "nothing.mcap")
    empty.write("terresoro/r1/events", b"\x80", T0)
    empty.close()
    with pytest.raises(ValueError, match="no poses, plans or supervisor statuses"):
        plot_file(tmp_path / "nothing.mcap")
