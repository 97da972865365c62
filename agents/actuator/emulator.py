"""A Python emulator of the robot's board, in both dialects, with a time-scale factor.

:class:`Board` runs one firmware program on its own thread against a virtual clock
(``millis()`` runs ``speed`` times faster than the wall clock) and talks bytes:
``receive(data)`` is what the host sent, the ``write`` callback gets what the board sends.
Every limb-state change is reported to ``on_limbs(state, millis)`` (state 1..16), which is
how the simulator's robot body follows the board.

- ``legacy`` emulates the published sketch: the 16-line boot banner, the 5 s start-up delay,
  words ended by a space or by 1 s of silence, ``define``/``start`` replies, 450 ms per state
  of which 50 ms unspool, a 63-byte receive buffer that nothing reads during the boot delay
  or while a ``start`` runs (further bytes are lost), no interruption, no stop.
- ``v1`` emulates ``firmware/terresoro/terresoro.ino`` through :class:`V1Firmware`, a
  line-for-line model of the sketch's non-blocking loop.

Output is paced at the serial baud rate (scaled by ``speed``). Faults for tests: drop or
corrupt the next output bytes, go silent, reset. Transports: :class:`PtyServer` (a pty
whose path pyserial opens) and :class:`TcpServer` (``socket://127.0.0.1:PORT``).

No Zenoh in here; ``agents/actuator/cli.py`` adds the bus for ``--publish-limbs``.
"""

from __future__ import annotations

import collections
import os
import random
import socket
import threading
import time
import tty
from collections.abc import Callable

from agents.actuator import protocol as P

__all__ = ["Board", "V1Firmware", "PtyServer", "TcpServer", "BoardReset"]

LEGACY_BOOT_DELAY_MS = 5000
LEGACY_WORD_TIMEOUT_MS = 1000
LEGACY_STATE_MS = 450
LEGACY_UNSPOOL_MS = 50
LEGACY_MAX_STATES = 32  # values kept per slot by the emulator (the sketch's array is small)


class BoardReset(Exception):
    """Raised inside the firmware thread to restart the program (reset or shutdown)."""


class V1Firmware:
    """The v1 sketch's logic, clocked by the caller: ``on_line`` and ``poll`` take the
    board's ``millis()`` and return the bytes to send. Mirrors ``terresoro.ino``."""

    def __init__(self, set_limbs: Callable[[int, int], None]):
        self._set_limbs = set_limbs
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
        self.last_rx = 0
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

    def on_line(self, line: bytes, now: int) -> bytes:
        line = bytes(line).rstrip(b"\r")
        if not line:
            return b""  # an empty line is no command (a host's stray line end)
        cmd = P.decode_v1_command(line)
        if isinstance(cmd, str):
            # Refusals carry the id once it is known (after the checksum and the id word).
            known = cmd in ("verb", "args", "range") or (cmd == "syntax" and P.v1_line_id(line))
            rid = P.v1_line_id(line) if known else 0
            return P.encode_v1_reply(P.V1Reply("nack", rid, (), cmd))
        self.last_rx = now
        self.armed = True
        ack = P.encode_v1_reply(P.V1Reply("ack", cmd.id))
        a = cmd.args
        if cmd.verb == "hb":
            return ack
        if cmd.verb == "hello":
            return P.encode_v1_reply(
                P.V1Reply("ack", cmd.id, (P.V1_VERSION, P.V1_SLOTS, P.V1_MAX_STATES))
            )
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

    def poll(self, now: int) -> bytes:
        out = b""
        if self.armed and now - self.last_rx >= self.heartbeat_ms:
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

    def next_deadline(self, now: int) -> int | None:
        """The next millis() at which ``poll`` has something to do (None: nothing planned)."""
        times = []
        if self.armed:
            times.append(self.last_rx + self.heartbeat_ms)
        if self.running:
            times.append(self.state_start + self.state_ms)
        return min(times) if times else None


class Board:
    """An emulated board running ``dialect`` (``legacy`` or ``v1``).

    ``write(data)`` receives the board's output; ``on_limbs(state, millis)`` every limb-state
    change. ``speed`` > 1 runs the board's clock faster than the wall clock.
    """

    def __init__(
        self,
        dialect: str = "legacy",
        *,
        speed: float = 1.0,
        baud: int = 9600,
        write: Callable[[bytes], None] | None = None,
        on_limbs: Callable[[int, int], None] | None = None,
        seed: int = 0,
    ):
        if dialect not in ("legacy", "v1"):
            raise ValueError(f"dialect {dialect!r} is not legacy or v1")
        if not speed > 0:
            raise ValueError(f"speed {speed} must be > 0")
        self.dialect = dialect
        self.speed = float(speed)
        self.baud = int(baud)
        self.write = write
        self.on_limbs = on_limbs
        self._rng = random.Random(seed)
        self._cond = threading.Condition()
        self._rx: collections.deque[int] = collections.deque()
        self._busy = False  # nothing reads the receive buffer (legacy boot delay, start)
        self._reset = False
        self._closed = False
        self._t0 = time.monotonic()
        self._thread: threading.Thread | None = None
        self._write_lock = threading.Lock()
        # Fault injection.
        self.silent = False
        self._drop = 0
        self._corrupt = 0
        # Observations.
        self.limbs = 1
        self.changes: list[tuple[float, int]] = []  # (time.monotonic(), state)
        self.rx_lost = 0
        self.boots = 0
        self.received = b""

    # -- clock ------------------------------------------------------------------------------
    def millis(self) -> int:
        return int((time.monotonic() - self._t0) * 1000.0 * self.speed)

    def _wall(self, ms: float) -> float:
        return ms / 1000.0 / self.speed

    # -- host side --------------------------------------------------------------------------
    def start(self) -> Board:
        self._thread = threading.Thread(
            target=self._main, name=f"board-{self.dialect}", daemon=True
        )
        self._thread.start()
        return self

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5)

    def receive(self, data: bytes) -> None:
        """Bytes from the host."""
        with self._cond:
            self.received += bytes(data)
            for b in bytes(data):
                if self._busy and len(self._rx) >= P.LEGACY_RX_BUFFER:
                    self.rx_lost += 1
                else:
                    self._rx.append(b)
            self._cond.notify_all()

    def reset(self) -> None:
        """Reset the board (as the reset button or opening a USB serial port does)."""
        with self._cond:
            self._reset = True
            self._rx.clear()  # a reset board has an empty buffer; later bytes do arrive
            self._cond.notify_all()

    def drop_output(self, n: int) -> None:
        """Lose the next ``n`` bytes the board sends."""
        self._drop += int(n)

    def corrupt_output(self, n: int) -> None:
        """Replace the next ``n`` bytes the board sends by random ones."""
        self._corrupt += int(n)

    def wait_for_limbs(self, state: int, timeout: float = 5.0) -> float | None:
        """Wait until the limbs are in ``state``; return time.monotonic() of that change."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                if self.limbs == state and self.changes:
                    return self.changes[-1][0]
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(left)

    # -- board side -------------------------------------------------------------------------
    def _set_limbs(self, state: int, millis: int) -> None:
        with self._cond:
            self.limbs = state
            self.changes.append((time.monotonic(), state))
            self._cond.notify_all()
        if self.on_limbs is not None:
            try:
                self.on_limbs(state, millis)
            except Exception:  # an observer's bug must not kill the board
                pass

    def _emit(self, data: bytes, paced: bool = True) -> None:
        """Send bytes, applying faults, at the baud rate (10 bits per byte)."""
        if not data:
            return
        out = bytearray()
        for b in data:
            if self._drop > 0:
                self._drop -= 1
                continue
            if self._corrupt > 0:
                self._corrupt -= 1
                b = self._rng.randrange(256)
            out.append(b)
        if self.silent or not out:
            return
        with self._write_lock:
            if self.write is not None:
                try:
                    self.write(bytes(out))
                except OSError:
                    pass  # nobody listening: a board's TX pin does not care
        if paced:
            self._sleep_ms(len(data) * 10 * 1000.0 / self.baud)

    def _check(self) -> None:
        if self._reset or self._closed:
            raise BoardReset

    def _sleep_ms(self, ms: float) -> None:
        """delay(ms): the program sleeps; reset and close interrupt it."""
        deadline = time.monotonic() + self._wall(ms)
        with self._cond:
            while True:
                self._check()
                left = deadline - time.monotonic()
                if left <= 0:
                    return
                self._cond.wait(left)

    def _main(self) -> None:
        while True:
            with self._cond:
                if self._closed:
                    return
                self._reset = False
                self._busy = False
            self._t0 = time.monotonic()
            self.boots += 1
            try:
                if self.dialect == "legacy":
                    self._legacy()
                else:
                    self._v1()
            except BoardReset:
                continue

    # legacy: the published sketch ---------------------------------------------------------
    def _read_byte(self, timeout_ms: float | None) -> int | None:
        deadline = None if timeout_ms is None else time.monotonic() + self._wall(timeout_ms)
        with self._cond:
            while not self._rx:
                self._check()
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    return None
                self._cond.wait(left if left is not None else 0.5)
            return self._rx.popleft()

    def _wait_available(self) -> None:
        with self._cond:
            while not self._rx:
                self._check()
                self._cond.wait(0.5)

    def _read_word(self) -> str:
        """Serial.readStringUntil(' '): a byte at a time, 1 s timeout per byte."""
        chars = []
        while True:
            b = self._read_byte(LEGACY_WORD_TIMEOUT_MS)
            if b is None or b == 0x20:
                return bytes(chars).decode("latin-1")
            chars.append(b)

    @staticmethod
    def _to_int(word: str) -> int:
        """Arduino String.toInt(): the leading integer, 0 when there is none."""
        s = word.lstrip()
        n, sign, i = 0, 1, 0
        if s[:1] in ("-", "+"):
            sign = -1 if s[0] == "-" else 1
            i = 1
        digits = ""
        while i < len(s) and s[i].isdigit():
            digits += s[i]
            i += 1
        if digits:
            n = int(digits)
        v = sign * n
        # toInt returns a long; the sketch keeps it in an int (16 bits)
        return ((v + 2**15) % 2**16) - 2**15

    def _legacy(self) -> None:
        slots: list[list[int]] = [[] for _ in P.LEGACY_SLOTS]
        self._set_limbs(1, self.millis())
        self._emit(P.legacy_banner())
        with self._cond:
            self._busy = True
        self._sleep_ms(LEGACY_BOOT_DELAY_MS)
        while True:
            with self._cond:
                self._busy = False
            self._wait_available()  # if (Serial.available()) ...
            word = self._read_word()
            if word == "define":
                slot = self._read_word()
                index = (
                    P.LEGACY_SLOTS.index(slot) if len(slot) == 1 and slot in P.LEGACY_SLOTS else -1
                )
                values = []
                while True:
                    w = self._read_word()
                    if w == "end":
                        break
                    values.append(((self._to_int(w) + 128) % 256) - 128)
                self._emit(f"The index is {index}\r\n".encode())
                stored = [v for v in values if v != 0][:LEGACY_MAX_STATES]
                if index >= 0:
                    slots[index] = stored
                for v in stored:
                    self._emit(f"{v}\r\n".encode())
                self._emit(b"#Defined\r\n")
            elif word == "start":
                slot = self._read_word()
                count = self._to_int(self._read_word())
                index = (
                    P.LEGACY_SLOTS.index(slot) if len(slot) == 1 and slot in P.LEGACY_SLOTS else -1
                )
                states = [s for s in (slots[index] if index >= 0 else []) if 1 <= s <= 16]
                with self._cond:
                    self._busy = True
                for _ in range(max(0, count)):
                    for s in states:
                        t_begin = self.millis()
                        self._set_limbs(s, t_begin)
                        self._emit(P.legacy_state_begin(s))
                        # the state's 450 ms (its last 50 ms unspooling) from its begin
                        left = LEGACY_STATE_MS - (self.millis() - t_begin)
                        self._sleep_ms(max(0.0, left))
                        self._emit(b"\r\n")
                self._emit(P.legacy_completed(slot, count))

    # v1: the project's sketch ---------------------------------------------------------------
    def _v1(self) -> None:
        fw = V1Firmware(self._set_limbs)
        self.firmware = fw
        self._emit(fw.boot(self.millis()))
        line = bytearray()
        overflow = False
        while True:
            now = self.millis()
            self._emit(fw.poll(now), paced=False)
            deadline = fw.next_deadline(self.millis())
            with self._cond:
                self._check()
                if not self._rx:
                    wait = 0.5
                    if deadline is not None:
                        wait = min(wait, max(0.0, self._wall(deadline - self.millis())))
                    if wait > 0:
                        self._cond.wait(wait)
                    self._check()
                data = bytes(self._rx)
                self._rx.clear()
            for b in data:
                if b == 0x0A:
                    if overflow:
                        out = P.encode_v1_reply(P.V1Reply("nack", 0, (), "toolong"))
                    else:
                        out = fw.on_line(bytes(line), self.millis())
                    line.clear()
                    overflow = False
                    self._emit(out, paced=False)
                elif len(line) < P.V1_MAX_LINE:
                    line.append(b)
                else:
                    overflow = True


# ---------------------------------------------------------------------------------------------
# Transports.


class PtyServer:
    """Serves a board on a pseudo-terminal; ``path`` is what the host opens."""

    def __init__(self, board: Board):
        self.board = board
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        tty.setraw(self._master)
        self.path = os.ttyname(self._slave)
        self._closed = False
        board.write = self._write
        self._thread = threading.Thread(target=self._read_loop, name="pty-server", daemon=True)
        self._thread.start()

    def _write(self, data: bytes) -> None:
        if not self._closed:
            os.write(self._master, data)

    def _read_loop(self) -> None:
        import select

        while not self._closed:
            try:
                r, _, _ = select.select([self._master], [], [], 0.2)
                if not r:
                    continue
                data = os.read(self._master, 4096)
            except OSError:
                return
            if data:
                self.board.receive(data)

    def close(self) -> None:
        """Close the pty (to the host this looks like the cable being pulled)."""
        if self._closed:
            return
        self._closed = True
        self._thread.join(timeout=2)
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass


class TcpServer:
    """Serves a board on a TCP port (``socket://HOST:PORT`` for pyserial), one client at a
    time. With ``reset_on_connect`` each new connection resets the board, like opening the
    USB serial port of a real Arduino does."""

    def __init__(self, board: Board, host: str = "127.0.0.1", port: int = 0, reset_on_connect=True):
        self.board = board
        self.reset_on_connect = reset_on_connect
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._sock.bind((host, port))
        self._sock.listen(1)
        self._sock.settimeout(0.2)
        self.host, self.port = self._sock.getsockname()[:2]
        self.url = f"socket://{self.host}:{self.port}"
        self._client: socket.socket | None = None
        self._lock = threading.Lock()
        self._closed = False
        self.accepting = True
        self.connections = 0
        board.write = self._write
        self._thread = threading.Thread(target=self._serve, name="tcp-server", daemon=True)
        self._thread.start()

    def _write(self, data: bytes) -> None:
        with self._lock:
            c = self._client
        if c is not None:
            try:
                c.sendall(data)
            except OSError:
                pass

    def _serve(self) -> None:
        while not self._closed:
            try:
                conn, _ = self._sock.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            if not self.accepting:
                conn.close()
                continue
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            conn.settimeout(0.2)
            with self._lock:
                self._client = conn
            if self.reset_on_connect:
                self.board.reset()
            self.connections += 1  # counted after the reset: bytes sent from now on arrive
            while not self._closed:
                try:
                    data = conn.recv(4096)
                except TimeoutError:
                    with self._lock:
                        if self._client is not conn:
                            break
                    continue
                except OSError:
                    break
                if not data:
                    break
                self.board.receive(data)
            with self._lock:
                if self._client is conn:
                    self._client = None
            try:
                conn.close()
            except OSError:
                pass

    def unplug(self) -> None:
        """Drop the current client (the host sees the cable pulled)."""
        with self._lock:
            c, self._client = self._client, None
        if c is not None:
            try:
                c.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            c.close()

    def close(self) -> None:
        self._closed = True
        self.unplug()
        try:
            self._sock.close()
        except OSError:
            pass
        self._thread.join(timeout=2)
