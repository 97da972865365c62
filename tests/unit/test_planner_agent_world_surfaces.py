"""The planner agent on a real Zenoh session (peers on loopback, no router): a ``world``
message that brings surfaces switches it to every surface's library of the three-limb
robot's gait file, with identification and the world's re-plan; one that takes them away
switches it back to one library (issue 22's online gaps)."""

from __future__ import annotations

import threading

import pytest
from support import free_port, wait_until
from support.surface_loop import world1_with_carpet

from agents.planner.agent import PlannerAgent, PlannerOptions
from common import messages
from common.bus import Bus, BusConfig
from common.config import Config

pytestmark = pytest.mark.slow  # two sessions and three-surface planners: a few seconds


class Heard:
    """What the test's session hears, by type, under one lock (Zenoh's threads call in)."""

    def __init__(self):
        self.lock = threading.Lock()
        self.got: list[messages.Message] = []

    def __call__(self, msg) -> None:
        with self.lock:
            self.got.append(msg)

    def of(self, cls, **match):
        with self.lock:
            return [
                m
                for m in self.got
                if isinstance(m, cls) and all(getattr(m, k) == v for k, v in match.items())
            ]


def test_a_world_message_switches_the_agent_between_one_library_and_every_surfaces(tmp_path):
    plain, surfaced = world1_with_carpet(tmp_path)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    cfg = Config()
    cfg.robot.kind = "terresoro3"
    # one cycle a command: its done status measures no motion to identify from (the test
    # moves no robot), so the re-plan that follows is the world's own
    cfg.supervisor.chunk_cycles = 1
    cfg.bus.mode, cfg.bus.connect, cfg.bus.listen = "peer", [], [endpoint]
    agent = PlannerAgent(cfg, PlannerOptions(world=str(plain.path)))
    assert agent.libraries is not None and len(agent.libraries) == 3  # the file's
    assert agent.sup.tracker is None and agent.sup.planner.libraries is None  # one library
    heard = Heard()
    try:
        agent.start()
        with Bus(BusConfig(mode="peer", connect=[endpoint])) as test:
            for topic in ("events", "plan", "gait/command", "surface"):
                test.subscribe(topic, heard)
            pubs = {t: test.publisher(t) for t in ("pose", "goal", "world", "gait/status")}
            wait_until(lambda: all(p.matching for p in pubs.values()), what="the agent's subs")
            x, y, theta = plain.start
            pubs["pose"].put(messages.Pose(x=x, y=y, theta=theta))
            wait_until(lambda: agent.sup.pose is not None, what="the pose taken")
            pubs["goal"].put(messages.Goal(x=plain.goal[0], y=plain.goal[1], radius=0.05))
            (cmd,) = wait_until(lambda: heard.of(messages.GaitCommand), what="a command")
            assert not heard.of(messages.Surface)

            # the world brings surfaces while the chunk runs: the switch, the re-plan due
            pubs["world"].put(surfaced.to_message())
            got = wait_until(lambda: heard.of(messages.Event, kind="surface_libraries"))
            assert got[0].data == {
                "surfaces": ["black_mat", "whiteboard", "carpet"],
                "library": "black_mat",
                "identify": True,
            }
            assert agent.sup.tracker is not None and agent.sup.pending == "world_changed"
            done = messages.GaitStatus(
                gait=cmd.gait, cycle=cmd.cycles, state=cmd.states[-1], done=True,
                kind="done", cycles=cmd.cycles, command_id=cmd.command_id,
            )  # fmt: skip
            pubs["gait/status"].put(done)
            (replan,) = wait_until(
                lambda: heard.of(messages.Plan, reason="world_changed"), what="the re-plan"
            )
            assert "carpet" in replan.surfaces and set(replan.surfaces) <= set(
                agent.libraries.surfaces
            )

            # the world takes them away: back to one library, no identification
            pubs["world"].put(plain.to_message())
            got = wait_until(
                lambda: heard.of(messages.Event, kind="surface_libraries")[1:], what="back"
            )
            assert got[0].data["surfaces"] == [] and got[0].data["identify"] is False
            assert agent.sup.tracker is None and agent.sup.planner.libraries is None
    finally:
        agent.close()
