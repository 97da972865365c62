"""The planner agent: wires the :class:`~agents.planner.supervisor.Supervisor` to the bus.

Subscribes to ``pose``, ``goal``, ``world``, ``gait/status`` and ``estop`` and watches the
liveliness of the bridge (agent ``actuator``); feeds each into the supervisor with the
current time and publishes whatever it returns (``plan``, ``gait/command``, ``estop``,
``supervisor/status``, ``events``, and ``surface`` when it identifies the surface).
With a gait file of a library per surface (``planner_libraries``), on a world that names
surfaces the supervisor plans with every surface's library and identifies the surface after
every cycle (``[supervisor] identify_surface``); on a world that names none it plans with the
one library of ``[sim] surface``, as always. A ``world`` message that brings surfaces (or
takes them away) switches between the two (the supervisor's ``on_world``: event
``surface_libraries``, a re-plan ``world_changed``). Besides, it ticks the supervisor at 10 Hz (pose timeout)
and publishes ``supervisor/status`` at ``[supervisor] status_rate``. Malformed messages are
counted and dropped; the agent keeps running. ``terresoro/<robot>/planner/status`` answers
its counters.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
from typing import Any

from agents.planner.supervisor import Supervisor
from common import messages
from common.agent_shell import AgentShell
from common.config import Config
from common.keys import ESTOP_RELEASE
from common.robot_gaits import planner_libraries, planner_library
from common.world import WorldMap, load_world

__all__ = ["PlannerAgent", "PlannerOptions"]

log = logging.getLogger("terresoro.planner")
AGENT = "planner"
TICK = 0.1  # s between supervisor ticks


@dataclass
class PlannerOptions:
    """What ``terresoro planner`` adds to the ``[planner]`` section."""

    world: str | None = None  # instead of [planner] world
    gaits: str | None = None  # instead of [planner] gaits
    goal: tuple[float, float] | None = None  # pursued from the start
    world_goal: bool = False  # pursue the world file's goal from the start
    duration: float = 0.0  # s before it ends by itself (0: run until stopped)


def file_libraries(gaits: str, robot):
    """Every surface's library of ``gaits`` for ``robot`` when the file holds two or more;
    None otherwise (one library serves every world)."""
    libraries = planner_libraries(gaits, robot)
    return libraries if len(libraries) > 1 else None


def surface_libraries(world: WorldMap, gaits: str, robot):
    """What the planner starts with on ``world``: every surface's library of ``gaits`` for
    ``robot`` when ``world`` names surfaces and the file holds two or more; None otherwise
    (plan with one library, as always)."""
    return file_libraries(gaits, robot) if world.has_surfaces else None


class PlannerAgent(AgentShell[PlannerOptions]):
    """The bus shell around one supervisor. All supervisor calls hold one lock."""

    name = AGENT
    realtime_topics = ("pose",)  # the control path: common/agent_shell.py

    def __init__(self, cfg: Config, options: PlannerOptions | None = None, *, bus=None):
        opts = options or PlannerOptions()
        self.world: WorldMap = load_world(opts.world or cfg.planner.world)
        if opts.world_goal and opts.goal is None and self.world.goal is None:
            raise ValueError(f"world {self.world.name!r} has no goal (--world-goal)")
        # the robot's library for its surface; another robot's library is refused here
        gaits, robot = opts.gaits or cfg.planner.gaits, cfg.robot.description()
        self.library = planner_library(gaits, robot, cfg.sim.surface)
        # the file's libraries per surface: the supervisor plans with them while the world
        # names surfaces (a world message may bring or take them), else with self.library
        self.libraries = file_libraries(gaits, robot)
        self.sup = Supervisor(
            self.world,
            self.library,
            cfg.planner,
            cfg.supervisor,
            source=AGENT,
            libraries=self.libraries,
        )
        self._lock = threading.Lock()
        self.malformed = 0
        self.errors = 0
        self.published = 0
        self._subs = []
        super().__init__(cfg, opts, bus=bus)

    def setup(self) -> None:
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
            self.bus.subscribe("estop", self._on_estop, on_error=on_err),
            self.bus.subscribe(ESTOP_RELEASE, lambda m: self.feed(s.on_estop, m), on_error=on_err),
        ]
        self.bus.watch_alive("actuator", lambda alive: self.feed(s.on_bridge_alive, alive))

    def _on_estop(self, msg: messages.Estop) -> None:
        # A secure deployment releases on estop/release only (who may put there is the
        # router's policy): a release on estop is someone who may not release.
        if msg.active or not self.cfg.bus.certs:
            self.feed(self.sup.on_estop, msg)
        else:
            log.warning("estop release from %r on 'estop' ignored (secure deployment)", msg.source)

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
                if isinstance(msg, messages.Estop) and not msg.active and self.cfg.bus.certs:
                    self.bus.publisher(ESTOP_RELEASE).put(msg)
                else:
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

    def started(self) -> None:
        """Pursue the goal of the options (or the world's) from the start."""
        opts = self.options
        if opts.goal is not None:
            self.feed(self.sup.set_goal, opts.goal)
        elif opts.world_goal:
            self.feed(self.sup.set_goal, (*self.world.goal, self.world.goal_radius))

    def run(self, stop: threading.Event) -> int:
        """Tick and publish status until ``stop`` is set (or ``duration`` s passed)."""
        status_rate, duration = self.cfg.supervisor.status_rate, self.options.duration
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
        return 0

    def status(self) -> dict[str, Any]:
        return {
            "mode": self.sup.mode,
            "replans": self.sup.replans,
            "malformed": self.malformed,
            "errors": self.errors,
            "published": self.published,
        }
