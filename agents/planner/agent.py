"""The planner agent: wires the :class:`~agents.planner.supervisor.Supervisor` to the bus.

Subscribes to ``pose``, ``goal``, ``world``, ``gait/status`` and ``estop`` and watches the
liveliness of the bridge (agent ``actuator``); feeds each into the supervisor with the
current time and publishes whatever it returns (``plan``, ``gait/command``, ``estop``,
``supervisor/status``, ``events``). Besides, it ticks the supervisor at 10 Hz (pose timeout)
and publishes ``supervisor/status`` at ``[supervisor] status_rate``. Malformed messages are
counted and dropped; the agent keeps running.
"""

from __future__ import annotations

import logging
import sys
import threading
import time

from agents.planner.supervisor import Supervisor
from common import messages
from common.bus import Bus, BusConfig
from common.config import Config
from common.gaits import load_library
from common.lifecycle import install_stop_handlers
from common.world import WorldMap, load_world

__all__ = ["PlannerAgent", "run_agent"]

log = logging.getLogger("terresoro.planner")
AGENT = "planner"
TICK = 0.1  # s between supervisor ticks


class PlannerAgent:
    """The bus shell around one supervisor. All supervisor calls hold one lock."""

    def __init__(self, bus: Bus, supervisor: Supervisor):
        self.bus = bus
        self.sup = supervisor
        self._lock = threading.Lock()
        self.malformed = 0
        self.errors = 0
        self.published = 0
        self._subs = []

    def start(self) -> None:
        """Subscribe and watch the bridge."""
        s = self.sup
        on_err = self._on_malformed
        self._subs = [
            self.bus.subscribe("pose", lambda m: self.feed(s.on_pose, m), on_error=on_err),
            self.bus.subscribe("goal", lambda m: self.feed(s.set_goal, m), on_error=on_err),
            self.bus.subscribe("world", lambda m: self.feed(s.on_world, m), on_error=on_err),
            self.bus.subscribe(
                "gait/status", lambda m: self.feed(s.on_gait_status, m), on_error=on_err
            ),
            self.bus.subscribe("estop", lambda m: self.feed(s.on_estop, m), on_error=on_err),
        ]
        self.bus.watch_alive("actuator", lambda alive: self.feed(s.on_bridge_alive, alive))

    def _on_malformed(self, err: messages.MessageError) -> None:
        with self._lock:
            self.malformed += 1
            n = self.malformed
        if n <= 5 or n % 100 == 0:
            log.warning("dropped malformed message (%d so far): %s", n, err)

    def feed(self, handler, *args) -> None:
        """Call a supervisor handler with ``now`` and publish its outputs."""
        with self._lock:
            try:
                out = handler(*args, time.time())
            except Exception:  # a bug or a bad value must not stop the loop
                self.errors += 1
                log.exception("supervisor handler %s failed", getattr(handler, "__name__", ""))
                return
            self._publish(out)

    def _publish(self, out) -> None:
        for msg in out:
            try:
                self.bus.publish(msg)
                self.published += 1
            except Exception:
                self.errors += 1
                log.exception("could not publish %s", type(msg).__name__)

    def tick(self) -> None:
        self.feed(self.sup.tick)

    def publish_status(self) -> None:
        with self._lock:
            self._publish([self.sup.status(time.time())])

    def run(self, stop: threading.Event, status_rate: float, duration: float = 0.0) -> None:
        """Tick and publish status until ``stop`` is set (or ``duration`` s passed)."""
        period = 1.0 / status_rate if status_rate > 0 else 0.0
        t0 = time.monotonic()
        next_status = t0
        while not stop.is_set():
            now = time.monotonic()
            if duration and now - t0 >= duration:
                break
            self.tick()
            if period and now >= next_status:
                self.publish_status()
                next_status = max(next_status + period, now)
            wait = TICK if not period else min(TICK, max(0.0, next_status - time.monotonic()))
            stop.wait(wait)


def run_agent(
    cfg: Config,
    *,
    world: str | None = None,
    gaits: str | None = None,
    goal: tuple[float, float] | None = None,
    world_goal: bool = False,
    duration: float = 0.0,
) -> int:
    """``terresoro planner``: run until SIGINT/SIGTERM (or ``duration`` s)."""
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    stop = install_stop_handlers()
    world_map: WorldMap = load_world(world or cfg.planner.world)
    library = load_library(gaits or cfg.planner.gaits)
    sup = Supervisor(world_map, library, cfg.planner, cfg.supervisor, source=AGENT)
    # Alive only once subscribed (agent.start), so that "alive" means "ready".
    bus = Bus(BusConfig.from_section(cfg.bus))
    agent = PlannerAgent(bus, sup)
    try:
        agent.start()
        bus.declare_alive(AGENT)
        if goal is not None:
            agent.feed(sup.set_goal, goal)
        elif world_goal:
            if world_map.goal is None:
                raise ValueError(f"world {world_map.name!r} has no goal (--world-goal)")
            agent.feed(sup.set_goal, (*world_map.goal, world_map.goal_radius))
        print(
            f"terresoro planner: world {world_map.name}, gaits {library.name}, robot "
            f"{cfg.bus.robot}; waiting for goal, pose and gait status",
            flush=True,
        )
        agent.run(stop, cfg.supervisor.status_rate, duration)
    finally:
        bus.close()
    print(
        f"terresoro planner: stopped (mode {sup.mode}, {sup.replans} re-plans, "
        f"{agent.malformed} malformed messages dropped)",
        file=sys.stderr,
        flush=True,
    )
    return 0
