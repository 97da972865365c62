"""The agent shell on real Zenoh sessions (peers on loopback, no router): the token appears
once started and goes at close, the status reply, a stop event ending run."""

from __future__ import annotations

import threading

import pytest
from support import free_port, wait_until

from common.agent_shell import AgentShell, run_agent
from common.bus import Bus, BusConfig
from common.config import Config

NAME = "shelltest"


class Ticker(AgentShell[None]):
    """Counts the ticks of its run; records the order of the hooks."""

    name = NAME

    def __init__(self, cfg, options=None, *, bus=None, fail_setup=False):
        self.calls: list[str] = []
        self.ticks = 0
        self.fail_setup = fail_setup
        super().__init__(cfg, options, bus=bus)

    def setup(self) -> None:
        self.calls.append("setup")
        if self.fail_setup:
            raise ValueError("cannot set up")

    def started(self) -> None:
        self.calls.append("started")

    def run(self, stop: threading.Event) -> int:
        self.calls.append("run")
        while not stop.wait(0.01):
            self.ticks += 1
        return 3

    def status(self) -> dict:
        return {"ticks": self.ticks}

    def teardown(self) -> None:
        self.calls.append("teardown")


@pytest.fixture
def peers():
    """An agent's configuration listening on a free loopback port, and a peer bus
    connected to it."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    cfg = Config()
    cfg.bus.mode, cfg.bus.connect, cfg.bus.listen = "peer", [], [endpoint]
    yield cfg, lambda: Bus(BusConfig(mode="peer", connect=[endpoint]))


def test_start_declares_the_token_and_close_withdraws_it(peers):
    cfg, observer_bus = peers
    agent = Ticker(cfg)
    with observer_bus() as observer:
        wait_until(lambda: list(observer.session.info.peers_zid()), what="the peers linked")
        assert not observer.is_alive(NAME)  # connected, not yet ready
        agent.start()
        wait_until(lambda: observer.is_alive(NAME), what="the token")
        (info,) = [a for a in observer.alive_agents(timeout=1.0) if a["agent"] == NAME]
        assert info["robot"] == "r1" and info["pid"] > 0
        (reply,) = observer.query(observer.keys.service(NAME, "status"))
        assert reply == {"ticks": 0}
        agent.close()
        agent.close()  # idempotent
        wait_until(lambda: not observer.is_alive(NAME), what="the token gone")
    assert agent.calls == ["setup", "started", "teardown"]


def test_run_agent_runs_until_stop_and_closes(peers):
    cfg, observer_bus = peers
    agent = Ticker(cfg)
    stop = threading.Event()
    ready = threading.Event()
    codes = []
    thread = threading.Thread(
        target=lambda: codes.append(run_agent(agent, stop, on_ready=lambda a: ready.set()))
    )
    with observer_bus() as observer:
        thread.start()
        assert ready.wait(10)
        wait_until(lambda: observer.is_alive(NAME), what="the token")
        wait_until(
            lambda: observer.query(observer.keys.service(NAME, "status"))[0]["ticks"] > 2,
            what="ticks in the status reply",
        )
        assert thread.is_alive()  # runs until stopped
        stop.set()
        thread.join(timeout=10)
        assert not thread.is_alive() and codes == [3]
        wait_until(lambda: not observer.is_alive(NAME), what="the token gone")
    assert agent.calls == ["setup", "started", "run", "teardown"]
    assert agent.status()["ticks"] > 2  # readable after close


def test_a_failing_setup_closes_the_agent_without_a_token(peers):
    cfg, observer_bus = peers
    agent = Ticker(cfg, fail_setup=True)
    with pytest.raises(ValueError, match="cannot set up"):
        run_agent(agent, threading.Event())
    assert agent.calls == ["setup", "teardown"]
    with observer_bus() as observer:
        assert not observer.is_alive(NAME)
