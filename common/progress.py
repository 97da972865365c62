"""Progress of long work on a terminal and in a log file.

:class:`ProgressLine` redraws one line with ``\\r`` only where the stream is a terminal; a
file or a pipe gets a plain line at each ``step`` of the work done (5 %), or after
``interval`` seconds without one, and the last one (a log of 441 tour edges held 32 KB of
redrawn bars). :class:`Eta` says how long is left only
once it is measured: from the first unit done on (the first includes the start-up), over a
few units.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import TextIO

__all__ = ["Eta", "ProgressLine", "format_left"]


class ProgressLine:
    """One progress line: redrawn on a terminal, now and then in a file."""

    def __init__(
        self,
        stream: TextIO | None = None,
        *,
        step: float = 0.05,
        interval: float = 30.0,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.stream = stream if stream is not None else sys.stdout
        self.step = step
        self.interval = interval
        self._bucket = -1
        self.clock = clock
        try:
            self.tty = bool(self.stream.isatty())
        except (AttributeError, ValueError):
            self.tty = False
        self._last_shown: float | None = None
        self._pending = ""  # a line not written yet (a file between intervals)

    def show(self, line: str, fraction: float | None = None) -> None:
        """Show ``line`` as the current progress (``fraction`` of the work done, when
        known: a file gets a line at each ``step`` of it)."""
        if self.tty:
            self.stream.write("\r" + line)
            self.stream.flush()
            self._last_shown = 0.0
            return
        now = self.clock()
        bucket = int(fraction / self.step + 1e-9) if fraction is not None and self.step else -1
        if (
            self._last_shown is None
            or bucket > self._bucket
            or now - self._last_shown >= self.interval
        ):
            self._bucket = max(self._bucket, bucket)
            self.stream.write(line + "\n")
            self.stream.flush()
            self._last_shown, self._pending = now, ""
        else:
            self._pending = line

    def end(self) -> None:
        """Finish: a terminal's line is ended; a file gets the last line if it was not
        written yet. Nothing when nothing was shown."""
        if self.tty:
            if self._last_shown is not None:
                self.stream.write("\n")
        elif self._pending:
            self.stream.write(self._pending + "\n")
        self._pending = ""
        self.stream.flush()


class Eta:
    """Seconds left of ``total`` units, ``done`` of them done before this run began.

    The first unit done includes the start-up (agents coming up, the first command on its
    way), so the rate is measured from it on, over at least ``warmup`` more units; until
    then :meth:`left` is None (unknown), not a guess."""

    def __init__(self, total: int, done: int = 0, warmup: int = 3):
        self.total = total
        self.done_at_start = done
        self.warmup = max(1, warmup)
        self._first: tuple[int, float] | None = None

    def left(self, done: int, now: float | None = None) -> float | None:
        now = time.monotonic() if now is None else now
        if done <= self.done_at_start:
            return None
        if self._first is None:
            self._first = (done, now)
            return None
        n0, t0 = self._first
        if done - n0 < self.warmup or now <= t0:
            return None
        return (self.total - done) * (now - t0) / (done - n0)


def format_left(left: float | None) -> str:
    """``3:05 left``, or ``time left not known yet``."""
    if left is None:
        return "time left not known yet"
    m, s = divmod(int(left + 0.5), 60)
    return f"{m}:{s:02d} left"
