"""One shell for every agent process: open, start, run, close, liveliness and status.

Every agent (camera, planner, actuator bridge, board emulator, recorder, replay, sim, view)
is a subclass of :class:`AgentShell` and lives the same way:

``Agent(cfg, options, bus=None)``
    loads and checks what the agent needs (files, settings: a bad one fails here, before
    any session opens), then opens the bus of ``cfg.bus`` unless one is handed in;
:meth:`~AgentShell.start`
    wires the agent to the bus (the subclass's :meth:`~AgentShell.setup`), then serves
    ``terresoro/<robot>/<agent>/status`` with :meth:`~AgentShell.status` and declares the
    liveliness token ``terresoro/<robot>/alive/<agent>`` (with its ``info`` reply: host,
    pid, version), so that "alive" means "ready"; then :meth:`~AgentShell.started` sends
    what a ready agent says first (the sim's world, the planner's goal);
:meth:`~AgentShell.run`
    works until ``stop`` is set, or until the agent's work ends by itself (a video file
    read to its end, a log replayed), and returns the process's exit code;
:meth:`~AgentShell.close`
    undoes it all (subclass's :meth:`~AgentShell.teardown`, then the bus: undeclaring the
    token, so others see the agent go); idempotent.

An agent's control path (:attr:`~AgentShell.realtime_topics`, the planner's ``pose``) runs
real time where the OS allows it: the subscriptions of those topics get a worker thread and
Zenoh's receive threads under ``SCHED_FIFO`` (:mod:`common.realtime`), unless ``[bus]
priority = false``; the status reply's ``realtime`` says what each got.

:func:`run_agent` is what every ``terresoro <agent>`` command calls: start, run until
SIGINT/SIGTERM (:func:`common.lifecycle.install_stop_handlers`), close.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any, ClassVar, Generic, TypeVar

from common.bus import Bus, BusConfig
from common.lifecycle import install_stop_handlers

__all__ = ["AgentShell", "run_agent"]

OptionsT = TypeVar("OptionsT")  # what an agent's command adds to its configuration


class AgentShell(Generic[OptionsT]):
    """Base of the project's agents. Subclasses set :attr:`name` and override the hooks
    they need (:meth:`setup`, :meth:`started`, :meth:`run`, :meth:`status`,
    :meth:`teardown`); the shell keeps the order of things the same for all.

    ``cfg`` is a :class:`common.config.Config`; ``options`` what the agent's command adds
    to it (a dataclass of the agent's own, or None). A ``bus`` handed in becomes the
    agent's: :meth:`close` closes it.
    """

    #: The agent's name: its liveliness token ``alive/<name>`` and ``<name>/status``.
    name: ClassVar[str] = ""
    #: False where the agent's own component already answers ``<name>/status`` (the
    #: recorder's and the replayer's, which tests drive on a bus of their own).
    serves_status: ClassVar[bool] = True
    #: Topics on the agent's control path (the planner's ``pose``): their subscriptions'
    #: worker threads and Zenoh's receive threads run real time where the OS allows it
    #: (:mod:`common.realtime`), unless ``[bus] priority = false`` (``--no-priority``,
    #: ``--set bus.priority=false``). What each obtained is in the status reply.
    realtime_topics: ClassVar[tuple[str, ...]] = ()

    def __init__(self, cfg: Any, options: OptionsT | None = None, *, bus: Bus | None = None):
        self.cfg = cfg
        self.options = options
        self._closed = False
        self.bus: Bus | None = bus if bus is not None else self.open_bus()
        if isinstance(self.bus, Bus) and self.name:
            # Its events go on events/<name>, the key a secure deployment lets only this
            # agent's host put on (common.keys); before setup() declares any publisher.
            self.bus.source = self.name
            if self.realtime_topics and getattr(cfg.bus, "priority", True):
                self.bus.realtime_topics = frozenset(self.realtime_topics)

    def open_bus(self) -> Bus | None:
        """The agent's bus, from ``cfg.bus``. An agent that needs none (a board emulator
        serving only its serial port) returns None: it then has no token and no status
        reply either."""
        # Alive only once started (below): a token declared with the session would mean
        # "connected", not "ready".
        return Bus(BusConfig.from_section(self.cfg.bus))

    # -- the hooks -------------------------------------------------------------------------
    def setup(self) -> None:
        """Subscribe, declare publishers and queryables (before the token)."""

    def started(self) -> None:
        """What the agent says first, once alive (after the token)."""

    def run(self, stop: threading.Event) -> int:
        """Work until ``stop`` is set; return the exit code. By default: wait (agents driven
        by their subscriptions)."""
        stop.wait()
        return 0

    def status(self) -> dict[str, Any]:
        """The agent's counters, answered on ``<name>/status``. Runs on Zenoh's thread:
        read counters, take no long lock. Readable after :meth:`close` too (the command
        prints its summary from it)."""
        return {}

    def teardown(self) -> None:
        """Stop the agent's own threads and close its files and ports (before the bus)."""

    # -- the life --------------------------------------------------------------------------
    def start(self) -> None:
        """Wire the agent, serve its status and declare it alive."""
        self.setup()
        if self.bus is not None:
            if self.serves_status:
                self.bus.serve(self.bus.keys.service(self.name, "status"), self._status_reply)
            self.bus.declare_alive(self.name)
        self.started()

    def _status_reply(self, _request: dict) -> dict[str, Any]:
        reply = self.status()
        if self.realtime_topics and self.bus is not None:
            reply.setdefault("realtime", self.realtime_status())
        return reply

    def realtime_status(self) -> dict[str, str]:
        """Per real-time topic, what its subscription's thread obtained (the policy, or
        why not: not permitted, turned off, no sample yet)."""
        out: dict[str, str] = {}
        wanted = self.bus.realtime_topics if self.bus is not None else frozenset()
        for topic in self.realtime_topics:
            if topic not in wanted:
                out[topic] = "normal scheduling ([bus] priority = false)"
                continue
            key = self.bus.keys.topic(topic)
            subs = [s for s in self.bus.subscriptions() if s.keyexpr == key and s.realtime]
            out[topic] = next((s.thread_policy for s in subs if s.thread_policy), "no sample yet")
        return out

    def close(self) -> None:
        """Tear the agent down and close its bus (the token goes with it). Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self.teardown()
        finally:
            if self.bus is not None:
                self.bus.close()


A = TypeVar("A", bound=AgentShell)


def run_agent(
    agent: A,
    stop: threading.Event | None = None,
    *,
    on_ready: Callable[[A], None] | None = None,
) -> int:
    """Start ``agent``, run it until ``stop`` is set (SIGINT and SIGTERM set it, in the main
    thread) or its work ends, and close it, whatever happened. ``on_ready(agent)`` runs once
    it is alive (the command prints its first line there). Returns :meth:`AgentShell.run`'s
    exit code."""
    stop = install_stop_handlers(stop)
    try:
        agent.start()
        if on_ready is not None:
            on_ready(agent)
        return agent.run(stop)
    finally:
        agent.close()
