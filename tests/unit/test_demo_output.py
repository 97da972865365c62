"""The demo's output (issue 24): the header, summary and figure title name the gaits and the
robot model; the summary's simulated time is the last progress line's; ``closest
approach`` is the body disc's edge to the nearest obstacle, as in ``eval``."""

from __future__ import annotations

import re

import pytest

from agents.demo.demo import DemoOptions, run_label
from agents.demo.runstats import RunTracker
from common.messages import GaitStatus, GaitStatusKind, SimTruth, SupervisorStatus
from common.world import load_world


def _run(tracker: RunTracker, finish_at: int, after: int) -> list[str]:
    """Truth every 0.5 s of sim time; the goal reached at ``finish_at``; the sim goes on
    for ``after`` more samples (the demo waits for the last messages)."""
    lines = []
    tracker.feed(SimTruth(x=0.3, y=0.3, theta=0, sim_time=2.0))
    tracker.feed(
        GaitStatus(
            gait="T1", cycle=0, state=1, done=False, kind=GaitStatusKind.ACCEPTED, command_id=1
        )
    )
    for k in range(1, finish_at + after + 1):
        tracker.feed(SimTruth(x=0.3 + 0.001 * k, y=0.3, theta=0, sim_time=2.0 + 0.5 * k))
        if k == finish_at:
            tracker.feed(SupervisorStatus(mode="reached", distance_to_goal=0.01))
        if k <= finish_at:
            lines.append(tracker.progress_line(float(k)))
    return lines


def test_the_summary_time_is_the_last_progress_line_s():
    tracker = RunTracker(load_world("world1"))
    lines = _run(tracker, finish_at=40, after=12)
    last = float(re.search(r"sim +([\d.]+) s", lines[-1])[1])
    summary = tracker.summary(wall_time=41.0)
    assert summary.sim_time == pytest.approx(20.0)  # from the first command to the goal
    assert f"{summary.sim_time:.1f}" == f"{last:.1f}"


def test_closest_approach_is_the_body_edge_as_in_eval():
    world = load_world("world1")
    tracker = RunTracker(world, body_radius=0.02)
    _run(tracker, finish_at=3, after=0)
    hub = min(float(world.clearance(0.3 + 0.001 * k, 0.3)) for k in range(0, 4))
    summary = tracker.summary(wall_time=1.0)
    assert summary.closest_approach == pytest.approx(hub - 0.02)
    (line,) = [x for x in summary.lines() if x.startswith("closest approach")]
    assert "body edge" in line and "hub centre" not in line


def test_header_summary_and_title_name_gaits_and_robot_model():
    opts = DemoOptions(gaits="/some/where/my-gaits.toml", model="lopsided")
    label = run_label(opts)
    assert "gaits my-gaits" in label and "robot model lopsided" in label
    assert "gaits published" in run_label(DemoOptions())


def test_a_world_with_surfaces_is_labelled_by_its_surfaces():
    from agents.demo.demo import surfaces_label

    label = surfaces_label(load_world("wrongmap3"), "terresoro3:black_mat")
    map_names = ", ".join(load_world("wrongmap3").surface_names("map"))
    floor_names = ", ".join(load_world("wrongmap3").surface_names("floor"))
    assert label.startswith("gaits terresoro3 per surface (") and "black_mat)" not in label[:16]
    assert f"({map_names})" in label and f"floor ({floor_names})" in label
    assert run_label(DemoOptions(label=label)) == label
