"""Supervisor: the pure event-driven core against an in-process simulated robot."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.supervisor_loop import SimRobot, kinds, run

from agents.planner.planner import Planner
from agents.planner.supervisor import Supervisor
from common import messages
from common.config import SupervisorSection
from common.gaits import load_library
from common.world import Obstacle, WorldMap, load_world

LIB = load_library("published")
WORLD3 = load_world("world3")


@pytest.fixture(scope="module")
def planner3():
    return Planner(WORLD3, LIB)


def finished(cmd):
    """The bridge's last status of a command that ran all its cycles."""
    return messages.GaitStatus(
        gait=cmd.gait, cycle=cmd.cycles, state=1, done=True, kind="done", command_id=cmd.command_id
    )


def ended(cmd, kind, error=""):
    """The bridge's last status of a command that failed (``error``) or was ``stopped``."""
    return messages.GaitStatus(
        gait=cmd.gait,
        cycle=0,
        state=0,
        done=True,
        kind=kind,
        error=error,
        command_id=cmd.command_id,
    )


def test_follows_the_plan_in_chunks_when_the_robot_matches_the_library(planner3):
    sup = Supervisor(None, LIB, planner=planner3, supervisor_section=SupervisorSection())
    robot = SimRobot(WORLD3.start, np.random.default_rng(0), noise=0.0, pose_noise=0.0)
    log, collisions = run(sup, robot, WORLD3)
    plans = kinds(log, messages.Plan)
    assert len(plans) == 1 and plans[0].reason == "initial"
    cmds = kinds(log, messages.GaitCommand)
    assert all(1 <= c.cycles <= 3 for c in cmds)
    # The commands, joined, are exactly the plan's steps, with the library's states.
    joined: list[list] = []
    for c in cmds:
        assert c.states == list(LIB[c.gait].states) and c.plan_id == plans[0].plan_id
        if joined and joined[-1][0] == c.gait:
            joined[-1][1] += c.cycles
        else:
            joined.append([c.gait, c.cycles])
    # ... up to the last step, which stops early once the robot is within delta_goal.
    steps = [(s.gait, s.cycles) for s in plans[0].steps]
    assert [tuple(s) for s in joined[:-1]] == steps[: len(joined) - 1]
    assert joined[-1][0] == steps[len(joined) - 1][0]
    assert joined[-1][1] <= steps[len(joined) - 1][1]
    assert sup.mode == "reached" and sup.replans == 0 and collisions == 0
    assert max(r.position_error for r in sup.history) < 1e-9
    status = sup.status(1.0)
    assert status.mode == "reached" and status.distance_to_goal <= WORLD3.goal_radius


def test_same_inputs_same_outputs(planner3):
    def once():
        sup = Supervisor(None, LIB, planner=planner3)
        robot = SimRobot(WORLD3.start, np.random.default_rng(3), scale=1.1, dtheta_bias=0.01)
        log, _ = run(sup, robot, WORLD3)
        dicts = [m.to_dict() for m in log]
        for d in dicts:
            d.pop("planning_time", None)  # measured wall time, the one non-deterministic field
        return dicts

    assert once() == once()


def success_rate(planner, section, seeds, bias=0.012, scale=1.15):
    ok = replans = 0
    for seed in seeds:
        sup = Supervisor(None, LIB, planner=planner, supervisor_section=section)
        robot = SimRobot(WORLD3.start, np.random.default_rng(seed), scale, bias)
        _, collisions = run(sup, robot, WORLD3)
        ok += sup.mode == "reached" and collisions == 0
        replans += sup.replans
    return ok, replans


@pytest.mark.slow
def test_replanning_reaches_the_goal_where_open_loop_misses(planner3):
    seeds = range(8)
    closed = SupervisorSection(replan_on_error=True, error_threshold=0.03)
    interval = SupervisorSection(replan_on_error=False, replan_interval=12)
    open_loop = SupervisorSection(replan_on_error=False, replan_interval=0)
    ok_c, rp_c = success_rate(planner3, closed, seeds)
    ok_i, rp_i = success_rate(planner3, interval, seeds)
    ok_o, rp_o = success_rate(planner3, open_loop, seeds)
    print(
        f"\nworld3, robot gaits 15 % longer and +0.012 rad/cycle, 8 seeded runs each: "
        f"re-plan on error {ok_c}/8 reached ({rp_c} re-plans), every 12 cycles "
        f"{ok_i}/8 ({rp_i} re-plans), open loop {ok_o}/8"
    )
    assert rp_c > 0 and rp_i > 0 and rp_o == 0
    assert ok_c >= 7 and ok_i >= 7
    assert ok_o < ok_c


def test_open_loop_miss_fails_with_a_reason(planner3):
    sup = Supervisor(
        None, LIB, planner=planner3, supervisor_section=SupervisorSection(replan_on_error=False)
    )
    robot = SimRobot(WORLD3.start, np.random.default_rng(1), 1.15, 0.02)
    log, _ = run(sup, robot, WORLD3)
    assert sup.mode == "failed" and "re-planning off" in sup.reason
    assert kinds(log, messages.SupervisorStatus)[-1].mode == "failed"


def test_interval_replans_every_n_cycles(planner3):
    section = SupervisorSection(replan_on_error=False, replan_interval=5, chunk_cycles=3)
    sup = Supervisor(None, LIB, planner=planner3, supervisor_section=section)
    robot = SimRobot(WORLD3.start, np.random.default_rng(2), 1.1, 0.01)
    log, _ = run(sup, robot, WORLD3)
    plans = kinds(log, messages.Plan)
    assert {p.reason for p in plans[1:]} <= {"interval", "error_threshold"}
    assert sum(p.reason == "interval" for p in plans) >= 3
    # Chunks never run past an interval boundary: cycles per plan <= 5 until the last.
    per_plan: dict[int, int] = {}
    for c in kinds(log, messages.GaitCommand):
        per_plan[c.plan_id] = per_plan.get(c.plan_id, 0) + c.cycles
    assert all(n <= 5 for n in per_plan.values())


def test_replan_limit_ends_the_run(planner3):
    section = SupervisorSection(error_threshold=0.001, max_replans=2)
    sup = Supervisor(None, LIB, planner=planner3, supervisor_section=section)
    robot = SimRobot(WORLD3.start, np.random.default_rng(5), 1.3, 0.03)
    log, _ = run(sup, robot, WORLD3)
    assert sup.mode == "failed" and "re-plan limit" in sup.reason and sup.replans == 2
    assert any(isinstance(m, messages.Event) and m.kind == "run_failed" for m in log)


def start(planner, **kw):
    sup = Supervisor(None, LIB, planner=planner, supervisor_section=SupervisorSection(**kw))
    out = sup.on_pose(messages.Pose(x=0.2, y=0.6, theta=0.0), 0.0)
    out += sup.set_goal(messages.Goal(x=0.95, y=0.6, radius=0.05), 0.0)
    return sup, out


def test_waits_for_pose_and_world_then_plans():
    sup = Supervisor(None, LIB)
    out = sup.set_goal((0.95, 0.6), 0.0)
    assert sup.mode == "planning" and "world" in sup.reason
    assert kinds(out, messages.SupervisorStatus)[-1].mode == "planning"
    sup.on_world(WORLD3.to_message(), 0.1)
    assert sup.mode == "planning" and "pose" in sup.reason
    out = sup.on_pose(messages.Pose(x=0.2, y=0.6, theta=0.0), 0.2)
    assert sup.mode == "executing"
    assert kinds(out, messages.Plan)[0].reason == "initial"
    assert len(kinds(out, messages.GaitCommand)) == 1


def test_pose_timeout_stops_and_resumes(planner3):
    sup, out = start(planner3, pose_timeout=3.0)
    assert sup.mode == "executing"
    assert sup.tick(2.0) == []
    out = sup.tick(3.5)
    stop = kinds(out, messages.Estop)
    assert stop and stop[0].active and "no pose" in stop[0].reason
    assert sup.mode == "stopped"
    assert sup.tick(4.0) == []  # not twice
    out = sup.on_pose(messages.Pose(x=0.21, y=0.6, theta=0.0), 5.0)
    release = kinds(out, messages.Estop)
    assert release and not release[0].active
    assert kinds(out, messages.Plan)[0].reason == "recovery"
    assert kinds(out, messages.GaitCommand) and sup.mode == "executing" and sup.replans == 1


def test_bridge_gone_and_back(planner3):
    sup, _ = start(planner3)
    out = sup.on_bridge_alive(False, 1.0)
    assert kinds(out, messages.Estop)[0].active and sup.mode == "stopped"
    assert "actuator" in sup.status(1.0).reason
    out = sup.on_bridge_alive(True, 2.0)
    assert not kinds(out, messages.Estop)[0].active
    assert sup.mode == "executing" and kinds(out, messages.GaitCommand)


def test_estop_from_elsewhere_stops_without_echo(planner3):
    sup, _ = start(planner3)
    assert sup.on_estop(messages.Estop(reason="mine", source="planner"), 1.0) == []
    out = sup.on_estop(messages.Estop(reason="hand on the robot", source="cli"), 1.0)
    assert sup.mode == "stopped" and not kinds(out, messages.Estop)
    assert "hand on the robot" in sup.reason
    # Late statuses of the stopped command change nothing.
    st = messages.GaitStatus(gait="G", cycle=1, state=1, done=True, kind="done", command_id=1)
    assert not kinds(sup.on_gait_status(st, 1.5), messages.GaitCommand)
    out = sup.on_estop(messages.Estop(reason="ok", active=False, source="cli"), 2.0)
    assert sup.mode == "executing" and kinds(out, messages.GaitCommand)
    assert not kinds(out, messages.Estop)  # nothing of ours to release


def test_pose_in_an_obstacle_stops(planner3):
    sup, _ = start(planner3)
    ob = WORLD3.obstacles[0]
    out = sup.on_pose(messages.Pose(x=ob.cx, y=ob.cy, theta=0.0), 1.0)
    assert sup.mode == "stopped" and "inside an obstacle" in sup.reason
    assert kinds(out, messages.Estop)[0].active


def test_new_goal_waits_for_the_running_chunk(planner3):
    sup, out = start(planner3)
    cmd = kinds(out, messages.GaitCommand)[0]
    out = sup.set_goal((1.2, 0.4, 0.05), 1.0)
    assert not kinds(out, messages.Plan)  # the firmware cannot be interrupted
    st = finished(cmd)
    out = sup.on_gait_status(st, 5.0)
    plan = kinds(out, messages.Plan)[0]
    assert plan.reason == "goal_changed" and plan.goal == [1.2, 0.4]


def test_world_change_replans_and_same_world_is_ignored(planner3):
    sup = Supervisor(WORLD3, LIB)
    sup.on_pose(messages.Pose(x=0.2, y=0.6, theta=0.0), 0.0)
    out = sup.set_goal((0.95, 0.6), 0.0)
    cmd = kinds(out, messages.GaitCommand)[0]
    assert sup.on_world(WORLD3.to_message(), 0.5) == []
    blocked = WorldMap(
        "w3b", WORLD3.width, WORLD3.height, WORLD3.obstacles + [Obstacle(0.6, 0.6, 0.03, 0.03)]
    )
    sup.on_world(blocked, 1.0)
    st = finished(cmd)
    out = sup.on_gait_status(st, 2.0)
    assert kinds(out, messages.Plan)[0].reason == "world_changed"


def test_no_plan_fails_with_its_reason(planner3):
    sup = Supervisor(None, LIB, planner=planner3)
    sup.on_pose(messages.Pose(x=0.2, y=0.6, theta=0.0), 0.0)
    ob = WORLD3.obstacles[4]
    out = sup.set_goal((ob.cx, ob.cy), 0.0)
    assert sup.mode == "failed" and "goal_in_obstacle" in sup.reason
    assert kinds(out, messages.Plan)[0].status == "no_plan"


def test_gait_error_replans_for_recovery(planner3):
    sup, out = start(planner3)
    cmd = kinds(out, messages.GaitCommand)[0]
    st = ended(cmd, "error", "serial timeout")
    out = sup.on_gait_status(st, 1.0)
    assert kinds(out, messages.Plan)[0].reason == "recovery"
    assert math.isfinite(sup.status(1.0).distance_to_goal)


def test_failing_bridge_backs_off_instead_of_using_up_the_replan_limit(planner3):
    sup, out = start(planner3)
    t = 1.0
    plans = 0
    # A bridge that fails every command at once, for 10 s of ticks every 50 ms.
    while t < 11.0:
        for cmd in kinds(out, messages.GaitCommand):
            out = sup.on_gait_status(ended(cmd, "error", "port not open"), t)
            plans += len(kinds(out, messages.Plan))
            break
        else:
            out = sup.on_pose(messages.Pose(x=0.2, y=0.6, theta=0.0), t) + sup.tick(t)
            plans += len(kinds(out, messages.Plan))
        t += 0.05
    # Retries at 0, 0.5, 1, 2, 4, 8 s: a handful of re-plans, not one per failure.
    assert 4 <= plans <= 8, plans
    assert sup.mode == "executing" and sup.replans < sup.cfg.max_replans
    assert "retry in" in sup.reason


def test_silent_command_times_out_and_replans(planner3):
    sup, out = start(planner3, command_timeout=10.0, pose_timeout=100.0)
    cmd = kinds(out, messages.GaitCommand)[0]
    st = messages.GaitStatus(
        gait=cmd.gait, cycle=1, state=1, done=False, kind="cycle", command_id=cmd.command_id
    )
    sup.on_gait_status(st, 8.0)
    assert sup.tick(15.0) == []  # heard from it at 8 s
    out = sup.tick(18.5)
    assert any(isinstance(m, messages.Event) and m.kind == "command_timeout" for m in out)
    assert kinds(out, messages.Plan)[0].reason == "recovery"
    new = kinds(out, messages.GaitCommand)[0]
    assert new.command_id == cmd.command_id + 1


@pytest.mark.parametrize("check", [True, False])
def test_replans_when_the_next_chunk_would_enter_the_margin(planner3, check):
    sup, out = start(planner3, error_threshold=1.0, check_next_chunk=check)
    cmd = kinds(out, messages.GaitCommand)[0]
    assert cmd.gait == "G"  # world3's plan starts straight ahead (+x)
    # The robot turns out to be right before the right-hand block, facing it.
    ob = WORLD3.obstacles[4]
    sup.on_pose(messages.Pose(x=ob.cx - ob.half_w - 0.06, y=ob.cy, theta=0.0), 4.0)
    st = finished(cmd)
    out = sup.on_gait_status(st, 5.0)
    if check:
        assert kinds(out, messages.Plan)[0].reason == "error_threshold"
    else:
        assert not kinds(out, messages.Plan) and kinds(out, messages.GaitCommand)[0].gait == "G"


def test_bridge_stopping_a_command_waits_for_a_release_or_a_new_goal(planner3):
    sup, out = start(planner3)
    cmd = kinds(out, messages.GaitCommand)[0]
    st = ended(cmd, "stopped")
    out = sup.on_gait_status(st, 1.0)
    assert sup.mode == "stopped" and not kinds(out, messages.Estop)
    out = sup.set_goal((0.9, 0.6, 0.05), 2.0)
    assert sup.mode == "executing" and kinds(out, messages.GaitCommand)


def test_a_command_the_bridge_stopped_for_lack_of_us_is_re_planned_from_the_measured_pose(
    planner3,
):
    """The bridge's watchdog (or the supervisor's liveliness) stopped the command: once the
    supervisor hears that, the outage is over; it re-plans from where the robot is."""
    sup, out = start(planner3)
    cmd = kinds(out, messages.GaitCommand)[0]
    sup.on_pose(messages.Pose(x=0.23, y=0.61, theta=0.1), 1.0)
    st = ended(cmd, "stopped", "watchdog: no word from the supervisor for 1.0 s")
    out = sup.on_gait_status(
        messages.GaitStatus(**{**st.to_dict(), "stop_cause": "supervisor_lost"}), 1.1
    )
    assert sup.mode == "executing" and not kinds(out, messages.Estop)
    plan = kinds(out, messages.Plan)[-1]
    assert plan.reason == "recovery" and plan.start == pytest.approx([0.23, 0.61, 0.1])
    assert kinds(out, messages.GaitCommand), "no command after the re-plan"
    assert "bridge_lost_us" in [e.kind for e in kinds(out, messages.Event)]


def test_a_world_too_large_is_rejected_and_the_old_one_kept(planner3):
    sup = Supervisor(WORLD3, LIB)
    out = sup.on_world(messages.World(name="huge", width=500.0, height=500.0), 0.0)
    ev = [m for m in out if isinstance(m, messages.Event)]
    assert ev and ev[0].kind == "world_rejected" and "over the limit" in ev[0].message
    assert sup.world is WORLD3


def test_a_world_with_a_degenerate_polygon_is_rejected_and_the_old_one_kept():
    sup = Supervisor(WORLD3, LIB)
    flat = messages.Polygon([[0.1, 0.1], [0.2, 0.2], [0.3, 0.3]])  # passes the wire checks
    msg = messages.World(name="flat", width=1.0, height=1.0, polygons=[flat])
    out = sup.on_world(messages.World.decode(msg.encode()), 0.0)
    ev = [m for m in out if isinstance(m, messages.Event)]
    assert ev and ev[0].kind == "world_rejected" and "zero area" in ev[0].message
    assert sup.world is WORLD3
