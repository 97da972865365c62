"""The emulated board itself: its clock, its serial port (a receive buffer, output paced at
the baud rate, injected faults) and its limbs, on the thread that runs its program.

The programs (:mod:`.legacy_sketch`, :mod:`.v1_sketch`) use the board-side methods
(``millis``, ``delay``, ``send``, ``read_byte``, ``wait_available``, ``read_all``,
``set_limbs``, ``set_busy``); a test or a transport uses the host side (``receive``, the
``write`` callback, ``reset`` and the faults).
"""

from __future__ import annotations

import collections
import random
import threading
import time
from collections.abc import Callable

from agents.actuator import protocol as P
from agents.actuator.emulator.legacy_sketch import run_legacy
from agents.actuator.emulator.v1_sketch import V1Firmware, run_v1

__all__ = ["Board", "BoardReset"]


class BoardReset(Exception):
    """Raised inside the firmware thread to restart the program (reset or shutdown)."""


class Board:
    """An emulated board running ``dialect`` (``legacy`` or ``v1``) with ``limb_count``
    limbs (states 1..2^N; legacy: the published sketch, four limbs only).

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
        limbs: int = P.DEFAULT_LIMBS,
    ):
        if dialect not in ("legacy", "v1"):
            raise ValueError(f"dialect {dialect!r} is not legacy or v1")
        try:
            P.check_limbs(limbs)
        except P.ProtocolError as e:
            raise ValueError(f"emulated board: {e}") from None
        if dialect == "legacy" and limbs != 4:
            raise ValueError(
                f"the legacy dialect is the published four-limb sketch; a {limbs}-limb board "
                "speaks v1 (--dialect v1)"
            )
        self.limb_count = limbs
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
        """The board's clock: ms since boot, ``speed`` times the wall clock."""
        return int((time.monotonic() - self._t0) * 1000.0 * self.speed)

    def wall_millis(self) -> int:
        """Wall ms since boot: what ``millis()`` is at 1x, the v1 watchdog's clock."""
        return int((time.monotonic() - self._t0) * 1000.0)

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

    # -- board side: what a sketch (legacy_sketch.py, v1_sketch.py) runs on ---------------
    def set_limbs(self, state: int, millis: int) -> None:
        """The program drives the limbs to ``state``: recorded, and told to ``on_limbs``."""
        with self._cond:
            self.limbs = state
            self.changes.append((time.monotonic(), state))
            self._cond.notify_all()
        if self.on_limbs is not None:
            try:
                self.on_limbs(state, millis)
            except Exception:  # an observer's bug must not kill the board
                pass

    def set_busy(self, busy: bool) -> None:
        """Whether nothing reads the receive buffer now (legacy boot delay, a ``start``):
        while busy, bytes past its 63 are lost."""
        with self._cond:
            self._busy = busy

    def send(self, data: bytes, paced: bool = True) -> None:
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
            self.delay(len(data) * 10 * 1000.0 / self.baud)

    def _check(self) -> None:
        if self._reset or self._closed:
            raise BoardReset

    def delay(self, ms: float) -> None:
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
                    run_legacy(self)
                else:
                    self.firmware = V1Firmware(self.set_limbs, self.limb_count)
                    run_v1(self, self.firmware)
            except BoardReset:
                continue

    def read_byte(self, timeout_ms: float | None) -> int | None:
        """The next received byte, or None after ``timeout_ms`` (None: wait for ever)."""
        deadline = None if timeout_ms is None else time.monotonic() + self._wall(timeout_ms)
        with self._cond:
            while not self._rx:
                self._check()
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    return None
                self._cond.wait(left if left is not None else 0.5)
            return self._rx.popleft()

    def wait_available(self) -> None:
        """Wait until a byte has been received (``if (Serial.available())`` in a loop)."""
        with self._cond:
            while not self._rx:
                self._check()
                self._cond.wait(0.5)

    def read_all(self, deadline: int | None) -> bytes:
        """Every byte received so far; when there is none, wait for some until board time
        ``deadline`` (millis; at most 0.5 s of wall time, None: that long)."""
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
        return data
