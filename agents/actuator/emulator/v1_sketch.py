"""The project's sketch (the ``v1`` dialect, ``firmware/terresoro/terresoro.ino``), as the
emulated board runs it: :class:`V1Firmware`, a line-for-line model of the sketch's
non-blocking loop, and :func:`run_v1`, the loop that feeds it the board's bytes.

Two clocks. On a real board both are ``millis()``; the emulator can run ``speed`` times
fast, and then they part:

- the gait's timing (``state_ms``, the ``st``/``cyc``/``done`` stamps) runs on the board's
  clock, ``speed`` times the wall clock, so a tour at 20x takes a twentieth of the time;
- the heartbeat watchdog (``heartbeat_ms`` since the last valid line) counts **wall**
  milliseconds, as a real board's ``millis()`` would at 1x: the host beats in wall time (the
  bridge every ``heartbeat_interval`` s), so ``heartbeat_timeout`` means the same wall
  seconds at any speed-up and a host need not scale it. At 20x the limbs are relaxed
  ``heartbeat_ms`` wall milliseconds after the host went quiet, while the board's own clock
  (and the ``stopped`` reply's stamp) has gone on 20 times as far.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

from agents.actuator import protocol as P

if TYPE_CHECKING:
    from agents.actuator.emulator.board import Board

__all__ = ["V1Firmware", "run_v1"]


class V1Firmware:
    """The v1 sketch's logic, clocked by the caller: ``on_line`` and ``poll`` take the
    board's ``millis()`` and return the bytes to send. Mirrors ``terresoro.ino``, built for
    ``limbs`` limbs (``-DTERRESORO_LIMBS``): states 1..2^N, and N in the hello reply when it
    is not four."""

    def __init__(self, set_limbs: Callable[[int, int], None], limbs: int = P.DEFAULT_LIMBS):
        self._set_limbs = set_limbs
        self.limb_count = P.check_limbs(limbs)
        self.slots: list[list[int]] = [[] for _ in range(P.V1_SLOTS)]
        self.transition_ms = 450
        self.unspool_ms = 50
        self.heartbeat_ms = 2000
        self.limbs = 1
        self.run_id = 0
        self.running = False
        self.slot = 0
        self.cycles = 0
        self.done = 0
        self.index = 0
        self.state_start = 0
        self.state_ms = 450
        self.last_rx = 0  # wall ms (the watchdog's clock, module doc) of the last valid line
        self.armed = False  # the heartbeat watchdog runs after the first valid command

    def boot(self, now: int) -> bytes:
        self._limbs(1, now)
        return P.encode_v1_reply(P.V1Reply("hello", 0, (P.V1_VERSION, now), "terresoro"))

    def _limbs(self, state: int, now: int) -> None:
        if state != self.limbs or now == 0:
            self.limbs = state
            self._set_limbs(state, now)

    def _relax(self, reason: str, now: int) -> bytes:
        was_running = self.running
        self.running = False
        self._limbs(1, now)
        rid = self.run_id if was_running else 0
        return P.encode_v1_reply(P.V1Reply("stopped", rid, (self.done if rid else 0, now), reason))

    def _begin_state(self, now: int) -> bytes:
        state = self.slots[self.slot][self.index]
        self.state_start = now
        self._limbs(state, now)
        return P.encode_v1_reply(P.V1Reply("st", self.run_id, (self.done, state, now)))

    def on_line(self, line: bytes, now: int, wall: int | None = None) -> bytes:
        """Answer one received line at board time ``now`` and wall time ``wall`` (ms; None:
        ``now``, a board at 1x)."""
        line = bytes(line).rstrip(b"\r")
        if not line:
            return b""  # an empty line is no command (a host's stray line end)
        cmd = P.decode_v1_command(line, self.limb_count)
        if isinstance(cmd, str):
            # Refusals carry the id once it is known (after the checksum and the id word).
            known = cmd in ("verb", "args", "range") or (cmd == "syntax" and P.v1_line_id(line))
            rid = P.v1_line_id(line) if known else 0
            return P.encode_v1_reply(P.V1Reply("nack", rid, (), cmd))
        self.last_rx = now if wall is None else wall
        self.armed = True
        ack = P.encode_v1_reply(P.V1Reply("ack", cmd.id))
        a = cmd.args
        if cmd.verb == "hb":
            return ack
        if cmd.verb == "hello":
            return P.encode_v1_reply(P.V1Reply("ack", cmd.id, P.hello_ack_args(self.limb_count)))
        if cmd.verb == "stop":
            return ack + self._relax("stop", now)
        if cmd.verb == "cfg":
            self.transition_ms, self.unspool_ms, self.heartbeat_ms = a
            return ack
        if cmd.verb == "def":
            if self.running and self.slot == a[0]:
                return P.encode_v1_reply(P.V1Reply("nack", cmd.id, (), "busy"))
            self.slots[a[0]] = list(a[1:])
            return ack
        if cmd.verb == "run":
            if self.running:
                return P.encode_v1_reply(P.V1Reply("nack", cmd.id, (), "busy"))
            if not self.slots[a[0]]:
                return P.encode_v1_reply(P.V1Reply("nack", cmd.id, (), "slot"))
            self.run_id, self.slot, self.cycles = cmd.id, a[0], a[1]
            self.state_ms = a[2] if len(a) == 3 else self.transition_ms
            self.done, self.index = 0, 0
            if self.cycles == 0:
                return ack + P.encode_v1_reply(P.V1Reply("done", cmd.id, (0, now)))
            self.running = True
            return ack + self._begin_state(now)
        return P.encode_v1_reply(P.V1Reply("nack", cmd.id, (), "verb"))  # not reached

    def poll(self, now: int, wall: int | None = None) -> bytes:
        """What the loop does at board time ``now``, the watchdog at wall time ``wall`` (ms;
        None: ``now``)."""
        wall = now if wall is None else wall
        out = b""
        if self.armed and wall - self.last_rx >= self.heartbeat_ms:
            self.armed = False
            if self.running or self.limbs != 1:
                out += self._relax("heartbeat", now)
        if self.running and now - self.state_start >= self.state_ms:
            self.index += 1
            if self.index >= len(self.slots[self.slot]):
                self.index = 0
                self.done += 1
                out += P.encode_v1_reply(P.V1Reply("cyc", self.run_id, (self.done, now)))
                if self.done >= self.cycles:
                    self.running = False
                    return out + P.encode_v1_reply(P.V1Reply("done", self.run_id, (self.done, now)))
            out += self._begin_state(now)
        return out

    def next_deadline(self, now: int, wall: int | None = None, speed: float = 1.0) -> int | None:
        """The next board millis() at which ``poll`` has something to do (None: nothing
        planned); the watchdog's wall deadline is turned into board time at ``speed``."""
        times = []
        if self.armed:
            left = self.last_rx + self.heartbeat_ms - (now if wall is None else wall)
            times.append(now + math.ceil(max(left, 0) * speed))
        if self.running:
            times.append(self.state_start + self.state_ms)
        return min(times) if times else None


def run_v1(board: Board, fw: V1Firmware) -> None:
    """The v1 sketch's loop on ``board``: poll ``fw``, read lines (over-long ones are
    refused), answer; until ``BoardReset`` ends it."""
    board.send(fw.boot(board.millis()))
    line = bytearray()
    overflow = False
    while True:
        now = board.millis()
        board.send(fw.poll(now, board.wall_millis()), paced=False)
        deadline = fw.next_deadline(board.millis(), board.wall_millis(), board.speed)
        data = board.read_all(deadline)
        for b in data:
            if b == 0x0A:
                if overflow:
                    out = P.encode_v1_reply(P.V1Reply("nack", 0, (), "toolong"))
                else:
                    out = fw.on_line(bytes(line), board.millis(), board.wall_millis())
                line.clear()
                overflow = False
                board.send(out, paced=False)
            elif len(line) < P.V1_MAX_LINE:
                line.append(b)
            else:
                overflow = True
