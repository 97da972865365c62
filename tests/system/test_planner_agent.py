"""The planner agent on a real bus: world + goal in, plan and gait commands out, with a fake
bridge in the test answering gait/status and a perfect robot publishing poses."""

from __future__ import annotations

import math
import subprocess
import threading
import time

import numpy as np
from support import ROOT, terresoro_cmd, wait_until

from common import messages, se2
from common.bus import Bus
from common.gaits import load_library
from common.world import load_world

LIB = load_library("published")


class FakeBridge:
    """Answers every gait command: accepted, one ``cycle`` per cycle, ``done``; moves a
    robot that follows the library exactly and publishes its pose after every cycle.

    A real cycle lasts seconds, so the camera's pose of it is in long before the cycle's
    status; here cycles take no time, and the planner takes poses and statuses on separate
    threads: under load it could judge cycles on a pose many cycles old (and re-plan). So
    after each pose the bridge waits until the planner's status shows it (its distance to
    ``goal``) before it reports the cycle; ``unseen`` counts the poses it waited for in vain.
    """

    def __init__(self, bus: Bus, start, goal):
        self.bus = bus
        self.goal = goal
        self.unseen = 0
        self.supervisor = bus.subscribe("supervisor/status")
        self.pose = np.asarray(start, dtype=float)
        self.commands: list[messages.GaitCommand] = []
        self.lock = threading.Lock()
        self.status = bus.publisher("gait/status")
        self.poses = bus.publisher("pose")
        bus.subscribe("gait/command", self.on_command)

    def publish_pose(self):
        x, y, t = (float(v) for v in self.pose)
        self.poses.put(messages.Pose(x=x, y=y, theta=t))

    def wait_pose_taken(self, timeout: float = 10.0) -> None:
        d = math.hypot(self.pose[0] - self.goal[0], self.pose[1] - self.goal[1])
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            st = self.supervisor.get(timeout=0.1)
            if st is not None and st.distance_to_goal is not None:
                if abs(st.distance_to_goal - d) < 1e-6:
                    return
        self.unseen += 1

    def on_command(self, cmd: messages.GaitCommand) -> None:
        with self.lock:
            self.commands.append(cmd)
            step = LIB[cmd.gait].displacement(1.0)
            put = self.status.put
            put(messages.GaitStatus(cmd.gait, 0, 0, False, "accepted", cmd.cycles, cmd.command_id))
            for c in range(1, cmd.cycles + 1):
                self.pose = se2.compose(self.pose, step)
                self.publish_pose()
                self.wait_pose_taken()
                last = c == cmd.cycles
                kind = "done" if last else "cycle"
                put(
                    messages.GaitStatus(
                        cmd.gait, c, cmd.states[-1], last, kind, cmd.cycles, cmd.command_id
                    )
                )


def test_agent_plans_commands_and_reaches(router, bus_config):
    world = load_world("world3")
    proc = subprocess.Popen(
        terresoro_cmd(
            "planner", "--connect", router.endpoint, "--set", "supervisor.status_rate=100"
        ),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    bridge_bus = Bus(bus_config, agent="actuator")
    test_bus = Bus(bus_config)
    try:
        plans = test_bus.subscribe("plan")
        statuses = test_bus.subscribe("supervisor/status")
        estops = test_bus.subscribe("estop")
        got_status: list[messages.SupervisorStatus] = []

        def status_seen():
            got_status.extend(statuses.drain())
            return got_status

        wait_until(status_seen, timeout=30, what="the planner agent's first status")
        bridge = FakeBridge(bridge_bus, world.start, world.goal)
        # Garbage first: the agent counts it, drops it and keeps going.
        test_bus.publisher("goal").put_bytes(b"\xc1 not msgpack")
        events = test_bus.subscribe("events")
        test_bus.publisher("world").put(world.to_message())
        # Topics arrive on separate subscriptions: wait until the agent has the world
        # before the goal, so that the first plan is made on it.
        wait_until(lambda: any(e.kind == "world" for e in events.drain()), timeout=20, what="world")
        bridge.publish_pose()
        test_bus.publisher("goal").put(messages.Goal(x=world.goal[0], y=world.goal[1]))

        def reached():
            got_status.extend(statuses.drain())
            return any(s.mode == "reached" for s in got_status)

        wait_until(reached, timeout=60, what="supervisor/status reached")
        plan = plans.get(timeout=5)
        assert plan is not None and plan.status == "ok" and plan.reason == "initial"
        with bridge.lock:
            cmds = list(bridge.commands)
        assert cmds and all(c.plan_id == plan.plan_id and 1 <= c.cycles <= 3 for c in cmds), [
            (c.command_id, c.plan_id, c.gait, c.cycles) for c in cmds
        ]
        assert [c.command_id for c in cmds] == sorted({c.command_id for c in cmds})
        assert bridge.unseen == 0, "the planner's status never showed some poses"
        last = [s for s in got_status if s.mode == "reached"][-1]
        assert last.distance_to_goal <= 0.05 and last.replans == 0
        # The bridge goes away: the agent publishes a stop.
        bridge_bus.close()
        stop = wait_until(lambda: estops.get(timeout=0.2), timeout=20, what="an estop")
        assert stop.active and "actuator" in stop.reason and stop.source == "planner"
        assert proc.poll() is None  # still running after the garbage
    finally:
        test_bus.close()
        bridge_bus.close()
        proc.terminate()
        out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out
    assert "1 malformed messages dropped" in out
