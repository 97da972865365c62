"""``terresoro plot``: the paper's Fig. 5 panels drawn from a log alone."""

from __future__ import annotations

import math
import subprocess

import cv2
import numpy as np
import pytest
from conftest import ROOT, terresoro_cmd

from agents.recorder.log_writer import LogWriter
from agents.recorder.plot import collect, plot_file, plot_run
from common.canvas import COLORS
from common.messages import (
    GaitCommand,
    Goal,
    Plan,
    PlanStep,
    Pose,
    Rect,
    SupervisorStatus,
    World,
)

T0 = 1_770_000_000.0


def _run_messages():
    """A small synthetic run: two plans (one re-plan), 60 poses, statuses, commands."""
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
        else:
            x, y = 0.3 + 0.58 * (i - 30) / 29, 0.42 - 0.12 * (i - 30) / 29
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
    return msgs


def _has_color(img, bgr, tol=40, min_px=20):
    d = np.abs(img.astype(int) - np.array(bgr)).sum(axis=2)
    return int((d < tol).sum()) >= min_px


def test_plot_run_draws_the_three_panels():
    msgs = _run_messages()
    run = collect(reversed(msgs))  # order does not matter: sorted by stamp
    assert [p.plan_id for p in run.plans] == [1, 2] and len(run.poses) == 60
    img = plot_run(msgs, title="synthetic")
    assert img.ndim == 3 and img.shape[2] == 3 and img.shape[1] == 3 * 640
    w = img.shape[1] // 3
    scene, paths, errors = img[:, :w], img[:, w : 2 * w], img[:, 2 * w :]
    assert _has_color(scene, COLORS["red"], min_px=200)  # the obstacle
    assert _has_color(scene, COLORS["cyan"], min_px=100)  # measured path
    assert _has_color(scene, COLORS["green"])  # target and acceptance circle
    assert _has_color(paths, COLORS["maroon"])  # planned path
    assert _has_color(paths, COLORS["pink"])  # the abandoned rest of plan 1
    assert _has_color(paths, COLORS["blue"], min_px=100)  # measured path, gait switches
    assert _has_color(errors, COLORS["blue"]) and _has_color(errors, COLORS["maroon"])
    assert _has_color(errors, COLORS["red"], min_px=5)  # the re-plan marker
    # Without supervisor statuses the error panels say so instead of inventing errors.
    bare = plot_run([m for m in msgs if not isinstance(m, SupervisorStatus)], title="synthetic")
    assert bare.shape == img.shape

    def blue_px(a):
        d = np.abs(a[:, 2 * w :].astype(int) - np.array(COLORS["blue"])).sum(axis=2)
        return int((d < 40).sum())

    assert blue_px(bare) < blue_px(img) / 3


def test_plot_command_reads_a_log(tmp_path):
    log = LogWriter(tmp_path / "run.mcap")
    for m in _run_messages():
        log.write(f"terresoro/r1/{m.TOPIC}", m.encode(), m.stamp + 0.001)
    log.write("terresoro/r1/pose", b"\xc1garbage", T0 + 50)  # skipped, not fatal
    log.close()
    png = tmp_path / "out" / "run.png"
    p = subprocess.run(
        terresoro_cmd("plot", str(tmp_path / "run.mcap"), "-o", str(png)),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 0, p.stderr
    img = cv2.imread(str(png))
    assert img is not None and img.shape[1] == 3 * 640
    assert np.array_equal(img, plot_file(tmp_path / "run.mcap"))
    empty = LogWriter(tmp_path / "nothing.mcap")
    empty.write("terresoro/r1/events", b"\x80", T0)
    empty.close()
    with pytest.raises(ValueError, match="no poses, plans or supervisor statuses"):
        plot_file(tmp_path / "nothing.mcap")
