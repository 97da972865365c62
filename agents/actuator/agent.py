"""The actuator agent: the bus on one side, :class:`~agents.actuator.bridge.Bridge` on the other.

Subscribes ``gait/command`` and ``estop``, feeds the bridge's watchdog with every
``supervisor/status``, watches the supervisor's liveliness (agent ``planner``), publishes ``gait/status`` and ``events``, and answers
``terresoro/<robot>/actuator/status`` with the bridge's counters. Malformed messages are
counted and dropped by the bus; the bridge survives every serial fault.
"""

from __future__ import annotations

import logging
import threading
import time

from agents.actuator.bridge import Bridge, BridgeConfig
from common.config import Config

log = logging.getLogger("terresoro.actuator")

__all__ = ["bridge_config", "run_actuator", "run_emulator"]

SUPERVISOR_AGENT = "planner"


def bridge_config(cfg: Config) -> BridgeConfig:
    """The bridge settings of the ``[actuator]`` section (raises ValueError when bad)."""
    a = cfg.actuator
    return BridgeConfig(
        port=a.port,
        dialect=a.dialect,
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


def run_actuator(cfg: Config, stop: threading.Event | None = None, ready=None) -> int:
    """Run the bridge agent until ``stop`` is set (SIGINT/SIGTERM from the CLI)."""
    from common.bus import Bus, BusConfig
    from common.lifecycle import install_stop_handlers

    bcfg = bridge_config(cfg)
    stop = install_stop_handlers(stop)
    # Alive only once subscribed (below), so that "alive" means "ready for commands".
    bus = Bus(BusConfig.from_section(cfg.bus))
    try:
        status_pub = bus.publisher("gait/status")
        event_pub = bus.publisher("events")
        bridge = Bridge(bcfg, on_status=status_pub.put, on_event=event_pub.put)
        bridge.start()

        def on_estop(msg) -> None:
            bridge.estop(msg.reason, active=msg.active)

        def on_supervisor(alive: bool) -> None:
            if not alive:
                bridge.stop("supervisor (agent 'planner') disappeared", cause="supervisor_lost")
                bridge.disarm_watchdog()

        # The supervisor's steady status feeds the watchdog (queue 1: only "it spoke" counts).
        subs = [
            bus.subscribe("gait/command", bridge.submit),
            bus.subscribe("estop", on_estop),
            bus.subscribe("supervisor/status", lambda _msg: bridge.heartbeat(), queue=1),
        ]
        bus.watch_alive(SUPERVISOR_AGENT, on_supervisor)

        def status(_req: dict) -> dict:
            out = bridge.stats()
            out["malformed"] = sum(s.malformed for s in subs)
            out["last_malformed"] = next((s.last_error for s in subs if s.last_error), "")
            return out

        bus.serve(bus.keys.service("actuator", "status"), status)
        bus.declare_alive("actuator")
        print(
            f"terresoro actuator: {bcfg.dialect} board on {bcfg.port} at {bcfg.baud} baud",
            flush=True,
        )
        if ready is not None:
            ready(bridge)
        stop.wait()
        bridge.close()
    finally:
        bus.close()
    return 0


def run_emulator(
    cfg: Config,
    *,
    dialect: str,
    speed: float,
    baud: int,
    listen: str | None,
    pty: bool,
    publish_limbs: bool,
    reset_on_connect: bool,
    log_limbs: bool,
    stop: threading.Event | None = None,
) -> int:
    """Serve an emulated board (TCP or pty) until ``stop``; optionally publish its limbs."""
    from agents.actuator.emulator import Board, PtyServer, TcpServer
    from common.lifecycle import install_stop_handlers

    stop = install_stop_handlers(stop)
    bus = None
    pub = None
    if publish_limbs:
        from common.bus import Bus, BusConfig

        bus = Bus(BusConfig.from_section(cfg.bus), agent="emulator")
        pub = bus.publisher("sim/limbs")

    # The board's thread and this one both print; print() writes the text and its newline
    # separately, so without the lock one's line could land inside the other's.
    out = threading.Lock()

    def say(text: str) -> None:
        with out:
            print(text, flush=True)

    def on_limbs(state: int, millis: int) -> None:
        if log_limbs:
            # Board time and wall time (Unix s): a log read later tells when the robot moved.
            say(
                f"limbs {state:2d} {format(state - 1, '04b')} at {millis} ms, wall {time.time():.3f}"
            )
        if pub is not None:
            from common.messages import LimbState

            pub.put(LimbState(state=state, board_millis=millis, source=f"emulator-{dialect}"))

    board = Board(dialect, speed=speed, baud=baud, on_limbs=on_limbs)
    try:
        if pty:
            server = PtyServer(board)
            where = server.path
        else:
            host, _, port = (listen or "127.0.0.1:7600").rpartition(":")
            host = host or "127.0.0.1"
            if host not in ("127.0.0.1", "localhost", "::1"):
                raise ValueError(f"--listen {listen}: the emulator serves on loopback only")
            server = TcpServer(board, host, int(port), reset_on_connect=reset_on_connect)
            where = server.url
        board.start()
        say(
            f"terresoro actuator emulate: {dialect} board at {speed:g}x on {where}"
            + (" (publishing sim/limbs)" if pub is not None else "")
        )
        stop.wait()
        server.close()
        board.close()
    finally:
        if bus is not None:
            bus.close()
    return 0
