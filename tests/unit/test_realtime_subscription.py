"""The control path's subscriptions run real time where the OS allows it (real Zenoh
sessions): a subscription asked for it, an agent shell's ``realtime_topics``, the switch
``[bus] priority = false``; where it is not permitted, the status says so and nothing fails.
"""

from __future__ import annotations

import os

import pytest
from support import free_port, wait_until

from common.agent_shell import AgentShell
from common.bus import Bus, BusConfig
from common.config import Config
from common.messages import Goal
from common.realtime import realtime_permitted

PERMITTED = realtime_permitted()


def _peer_cfg() -> Config:
    cfg = Config()
    cfg.bus.mode, cfg.bus.connect = "peer", []
    cfg.bus.listen = [f"tcp/127.0.0.1:{free_port()}"]
    return cfg


def _policy(sub) -> int:
    return os.sched_getscheduler(sub._worker.native_id)


def _fed(bus: Bus, sub) -> None:
    bus.publisher("goal").put(Goal(x=1.0, y=2.0))
    wait_until(lambda: sub.received >= 1, what="the goal through the subscription")


def test_a_realtime_subscription_gets_the_policy_or_says_why_not():
    cfg = _peer_cfg()
    with Bus(BusConfig.from_section(cfg.bus)) as bus:
        sub = bus.subscribe("goal", lambda m: None, realtime=True)
        plain = bus.subscribe("goal", lambda m: None)
        _fed(bus, sub)
        wait_until(lambda: sub.thread_policy, what="the worker's policy")
        if PERMITTED:
            assert sub.thread_policy.startswith("SCHED_FIFO")
            assert _policy(sub) == os.SCHED_FIFO
        else:
            assert "not permitted" in sub.thread_policy
        assert _policy(plain) == os.SCHED_OTHER and "thread" not in plain.stats()
        assert sub.stats()["thread"] == sub.thread_policy


class GoalAgent(AgentShell[None]):
    """An agent whose control path is its goal subscription."""

    name = "rtshell"
    realtime_topics = ("goal",)

    def setup(self) -> None:
        self.sub = self.bus.subscribe("goal", lambda m: None)


@pytest.mark.parametrize("priority", [True, False], ids=["default", "priority-false"])
def test_the_shell_makes_its_realtime_topics_real_time_unless_turned_off(priority):
    cfg = _peer_cfg()
    cfg.bus.priority = priority
    agent = GoalAgent(cfg)
    try:
        agent.start()
        _fed(agent.bus, agent.sub)
        said = agent._status_reply({})["realtime"]["goal"]
        if priority:
            wait_until(lambda: agent.sub.thread_policy, what="the worker's policy")
            said = agent._status_reply({})["realtime"]["goal"]
            assert said == agent.sub.thread_policy
            expected = os.SCHED_FIFO if PERMITTED else os.SCHED_OTHER
            assert _policy(agent.sub) == expected
        else:
            assert said == "normal scheduling ([bus] priority = false)"
            assert _policy(agent.sub) == os.SCHED_OTHER and not agent.sub.realtime
    finally:
        agent.close()
