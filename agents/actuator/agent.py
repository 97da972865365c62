"""The actuator agents: the serial bridge and the board emulator on the bus.

:class:`ActuatorAgent` puts the bus on one side of :class:`~agents.actuator.bridge.Bridge`:
it subscribes ``gait/command`` and ``estop``, feeds the bridge's watchdog with every
``supervisor/status``, watches the supervisor's liveliness (agent ``planner``), publishes
``gait/status`` and ``events``, and answers ``terresoro/<robot>/actuator/status`` with the
bridge's counters. Malformed messages are counted and dropped by the bus; the bridge
survives every serial fault.

:class:`EmulatorAgent` serves an emulated :class:`~agents.actuator.emulator.Board` on a
loopback TCP port or a pty; with ``publish_limbs`` it is on the bus (agent ``emulator``)
and publishes every limb change on ``sim/limbs``, else it needs no bus at all.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
from typing import Any

from agents.actuator.bridge import Bridge, BridgeConfig
from agents.actuator.protocol import bits_of
from agents.actuator.robot_fit import check_dialect
from common.agent_shell import AgentShell, run_agent
from common.config import Config
from common.keys import ESTOP_RELEASE
from common.messages import Event, EventLevel

log = logging.getLogger("terresoro.actuator")

__all__ = ["ActuatorAgent", "EmulatorAgent", "EmulatorOptions", "bridge_config", "run_actuator"]

SUPERVISOR_AGENT = "planner"


def bridge_config(cfg: Config) -> BridgeConfig:
    """The bridge settings of the ``[actuator]`` section and the robot description
    (``[robot] kind``: the limb count, the dialects); raises ValueError when bad."""
    a = cfg.actuator
    robot = cfg.robot.description()
    return BridgeConfig(
        port=a.port,
        dialect=check_dialect(robot, a.dialect or None, "actuator dialect"),
        limbs=robot.limbs,
        robot=robot.name,
        baud=a.baud,
        reply_timeout=a.reply_timeout,
        reconnect_interval=a.reconnect_interval,
        reconnect_max=a.reconnect_max,
        heartbeat_interval=a.heartbeat_interval,
        heartbeat_timeout=a.heartbeat_timeout,
        unspool_duration=a.unspool_duration,
        state_duration=a.state_duration,
        chunk_cycles=a.chunk_cycles,
        banner_wait=a.banner_wait,
        watchdog=a.watchdog,
        command_sources=tuple(a.command_sources),
    )


class ActuatorAgent(AgentShell[None]):
    """The bridge agent: gait commands from the bus to the board, statuses back."""

    name = "actuator"

    def __init__(self, cfg: Config, options: None = None, *, bus=None):
        self.bcfg = bridge_config(cfg)
        self.bridge: Bridge | None = None
        self._subs = []
        super().__init__(cfg, options, bus=bus)

    def setup(self) -> None:
        bus = self.bus
        status_pub = bus.publisher("gait/status")
        event_pub = bus.publisher("events")
        bridge = self.bridge = Bridge(self.bcfg, on_status=status_pub.put, on_event=event_pub.put)
        bridge.start()

        # A secure deployment's router lets anyone press (estop) but only the planner's and
        # the operators' hosts put on estop/release: a release on estop is then refused.
        secured = bool(self.cfg.bus.certs)

        def on_estop(msg) -> None:
            if secured and not msg.active:
                text = (
                    f"estop release from {msg.source or 'an unnamed source'} on 'estop' "
                    f"dropped: a secure deployment releases on '{ESTOP_RELEASE}' only"
                )
                log.warning(text)
                event_pub.put(
                    Event(kind="estop_release_refused", message=text, source="actuator",
                          level=EventLevel.WARNING, data={"from": msg.source})
                )  # fmt: skip
                return
            bridge.estop(msg.reason, active=msg.active)

        def on_release(msg) -> None:
            bridge.estop(msg.reason, active=msg.active)

        def on_supervisor(alive: bool) -> None:
            if not alive:
                bridge.stop("supervisor (agent 'planner') disappeared", cause="supervisor_lost")
                bridge.disarm_watchdog()

        # The supervisor's steady status feeds the watchdog (queue 1: only "it spoke" counts).
        self._subs = [
            bus.subscribe("gait/command", bridge.submit),
            bus.subscribe("estop", on_estop),
            bus.subscribe(ESTOP_RELEASE, on_release),
            bus.subscribe("supervisor/status", lambda _msg: bridge.heartbeat(), queue=1),
        ]
        bus.watch_alive(SUPERVISOR_AGENT, on_supervisor)

    def status(self) -> dict[str, Any]:
        out = self.bridge.stats() if self.bridge is not None else {}
        out["malformed"] = sum(s.malformed for s in self._subs)
        out["last_malformed"] = next((s.last_error for s in self._subs if s.last_error), "")
        return out

    def teardown(self) -> None:
        if self.bridge is not None:
            self.bridge.close()


def run_actuator(cfg: Config, stop: threading.Event | None = None, ready=None) -> int:
    """Run the bridge agent in this process until ``stop`` is set; ``ready(bridge)`` once it
    is alive (tests drive the bridge so)."""
    on_ready = (lambda agent: ready(agent.bridge)) if ready is not None else None
    return run_agent(ActuatorAgent(cfg), stop, on_ready=on_ready)


@dataclass
class EmulatorOptions:
    """What ``terresoro actuator emulate`` serves."""

    dialect: str = "legacy"
    speed: float = 1.0  # board clock speed factor
    baud: int = 9600  # paces the output
    listen: str | None = "127.0.0.1:7600"  # loopback HOST:PORT (with pty False)
    pty: bool = False  # serve on a pty instead
    publish_limbs: bool = False  # on the bus, publishing sim/limbs
    reset_on_connect: bool = True  # reset the board when a TCP client connects
    log_limbs: bool = False  # print every limb change
    limbs: int = 4  # the board's limb count (the robot description's; legacy: 4 only)


class EmulatorAgent(AgentShell[EmulatorOptions]):
    """An emulated board on a TCP port or a pty, on the bus only with ``publish_limbs``."""

    name = "emulator"

    def __init__(self, cfg: Config, options: EmulatorOptions | None = None, *, bus=None):
        opts = options or EmulatorOptions()
        self.address = None
        if not opts.pty:
            host, _, port = (opts.listen or "127.0.0.1:7600").rpartition(":")
            host = host or "127.0.0.1"
            if host not in ("127.0.0.1", "localhost", "::1"):
                raise ValueError(f"--listen {opts.listen}: the emulator serves on loopback only")
            self.address = (host, int(port))
        self.board = None
        self.server = None
        self.where = ""
        self._pub = None
        # The board's thread and the command's both print; print() writes the text and its
        # newline separately, so without the lock one's line could land inside the other's.
        self._out = threading.Lock()
        super().__init__(cfg, opts, bus=bus)

    def open_bus(self):
        return super().open_bus() if self.options.publish_limbs else None

    def say(self, text: str) -> None:
        """Print a line, never inside another thread's."""
        with self._out:
            print(text, flush=True)

    def _on_limbs(self, state: int, millis: int) -> None:
        opts = self.options
        if opts.log_limbs:
            # Board time and wall time (Unix s): a log read later tells when the robot moved.
            self.say(
                f"limbs {state:2d} {bits_of(state, opts.limbs)} at {millis} ms, "
                f"wall {time.time():.3f}"
            )
        if self._pub is not None:
            from common.messages import LimbState

            source = f"emulator-{opts.dialect}"
            self._pub.put(LimbState(state=state, board_millis=millis, source=source))

    def setup(self) -> None:
        from agents.actuator.emulator import Board, PtyServer, TcpServer

        opts = self.options
        if self.bus is not None:
            self._pub = self.bus.publisher("sim/limbs")
        self.board = Board(
            opts.dialect,
            speed=opts.speed,
            baud=opts.baud,
            on_limbs=self._on_limbs,
            limbs=opts.limbs,
        )
        if opts.pty:
            self.server = PtyServer(self.board)
            self.where = self.server.path
        else:
            host, port = self.address
            self.server = TcpServer(self.board, host, port, reset_on_connect=opts.reset_on_connect)
            self.where = self.server.url
        self.board.start()

    def status(self) -> dict[str, Any]:
        return {
            "dialect": self.options.dialect,
            "speed": self.options.speed,
            "serving": self.where,
            "limbs": self.board.limbs if self.board is not None else 1,
            "limb_count": self.options.limbs,
        }

    def teardown(self) -> None:
        if self.server is not None:
            self.server.close()
        if self.board is not None:
            self.board.close()
