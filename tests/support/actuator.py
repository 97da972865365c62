"""Helpers shared by the actuator tests (no tests here): an emulated board on a pty or TCP,
and a recorder of what a bridge reports."""

from __future__ import annotations

import threading
import time

from agents.actuator.bridge import Bridge, BridgeConfig
from agents.actuator.emulator import Board, PtyServer, TcpServer
from common.messages import GaitCommand

SPEED = 20.0  # the emulated board runs 20x: legacy's 5 s boot is 0.25 s, a state 22.5 ms


class Recorder:
    """Collects statuses and events from a bridge (thread-safe)."""

    def __init__(self):
        self.statuses = []
        self.events = []
        self._lock = threading.Lock()

    def status(self, msg):
        with self._lock:
            self.statuses.append(msg)

    def event(self, ev):
        with self._lock:
            self.events.append(ev)

    def of(self, command_id):
        with self._lock:
            return [s for s in self.statuses if s.command_id == command_id]

    def final(self, command_id):
        done = [s for s in self.of(command_id) if s.done]
        return done[-1] if done else None

    def kinds(self, command_id):
        return [s.kind for s in self.of(command_id)]

    def event_kinds(self):
        with self._lock:
            return [e.kind for e in self.events]


def serve(dialect: str, transport: str, speed: float = SPEED, **kw):
    """(board, server, url) of a started emulated board."""
    board = Board(dialect, speed=speed, **kw)
    if transport == "pty":
        server = PtyServer(board)
        url = server.path
    else:
        server = TcpServer(board)
        url = server.url
    board.start()
    return board, server, url


def bridge_for(url: str, dialect: str, rec: Recorder, speed: float = SPEED, **kw) -> Bridge:
    cfg = dict(
        port=url,
        dialect=dialect,
        reply_timeout=2.0,
        banner_wait=0.2,
        reconnect_interval=0.05,
        reconnect_max=0.2,
        heartbeat_interval=0.1,
        # The board's watchdog counts wall time at any speed-up (emulator/v1_sketch.py).
        heartbeat_timeout=2.0,
    )
    cfg.update(kw)
    return Bridge(BridgeConfig(**cfg), on_status=rec.status, on_event=rec.event).start()


def command(gait="G", states=(3, 15, 1), cycles=2, command_id=1, **kw) -> GaitCommand:
    return GaitCommand(gait=gait, states=list(states), cycles=cycles, command_id=command_id, **kw)


def wait_ready(bridge: Bridge, timeout: float = 10.0) -> None:
    from support import wait_until

    wait_until(lambda: bridge.ready, timeout=timeout, what="bridge ready")


def expected_kinds(states, cycles):
    kinds = ["accepted"]
    for _ in range(cycles):
        kinds += ["state"] * len(states) + ["cycle"]
    return kinds + ["done"]


def now() -> float:
    return time.monotonic()
