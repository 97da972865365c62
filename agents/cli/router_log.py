"""The router's log shows what its access control denies, and not every decision.

Zenoh 1.10 logs access-control decisions only at trace level, target
``zenoh::net::routing::interceptor::access_control``: when it caches a link's permissions
for a key it prints every action, allowed or not (``<zid> on
Interface(lo)+CertCommonName(logger)+... is unauthorized to Put (ingress) on
terresoro/r1/goal``), and then one ``Using cached result: <zid> is (un)authorized to ...``
line for every message that passes the interceptor, camera frames included. Turned on as
such, that is a line per message; turned off, a denial leaves no trace at all.

So ``terresoro router`` with access control asks Zenoh for that target at trace level
(:data:`ROUTER_LOG_FILTER`) and runs its own standard output, where Zenoh's log goes, and
standard error through :class:`DenialLog`:
Zenoh's access-control lines are read, never printed; a denied message becomes one line
naming the certificate, the action and the key (``terresoro router: access control denied
logger: Put (ingress) on terresoro/r1/goal``), repeats of the same denial at most once per
``every`` seconds with their count; every other line passes unchanged.
"""

from __future__ import annotations

import os
import re
import sys
import threading
import time
from collections.abc import Callable

__all__ = ["ROUTER_LOG_FILTER", "DenialLog", "filter_output"]

# RUST_LOG syntax: errors, and the access control's decisions (read by DenialLog).
ROUTER_LOG_FILTER = "error,zenoh::net::routing::interceptor::access_control=trace"

_TARGET = "zenoh::net::routing::interceptor::access_control"
_SUBJECT = re.compile(r"access_control: (?P<zid>[0-9a-f]+) on (?P<subject>\S+) is (un)?authorized")
_DENIED = re.compile(
    r"Using cached result: (?P<zid>[0-9a-f]+) is unauthorized to (?P<action>.+?) on (?P<key>\S+)"
)
_CN = re.compile(r"CertCommonName\(([^)]*)\)")


class DenialLog:
    """Feed it the router's standard error line by line (:meth:`feed`); it writes the
    lines of the module doc through ``write``."""

    def __init__(
        self,
        write: Callable[[str], None],
        every: float = 10.0,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.write, self.every, self.clock = write, every, clock
        self.subjects: dict[str, str] = {}  # zid -> certificate name (else the subject)
        self._last: dict[tuple[str, str, str], float] = {}  # denial -> when last written
        self._held: dict[tuple[str, str, str], int] = {}  # denial -> repeats not written

    def feed(self, line: str) -> None:
        if _TARGET not in line or " ERROR " in line or " WARN " in line:
            self.write(line)  # errors of the access control itself (a bad policy) stay
            return
        if "Using cached result: " in line:  # one per message: the hot path
            if " is unauthorized to " in line:
                m = _DENIED.search(line)
                if m:
                    self._denied(m["zid"], m["action"], m["key"])
            return
        m = _SUBJECT.search(line)
        if m:
            cn = _CN.search(m["subject"])
            self.subjects[m["zid"]] = cn.group(1) if cn else m["subject"]
        # other access-control lines (allowed messages, caching notes): not printed

    def _denied(self, zid: str, action: str, key: str) -> None:
        what = (zid, action, key)
        now = self.clock()
        last = self._last.get(what)
        if last is not None and now - last < self.every:
            self._held[what] = self._held.get(what, 0) + 1
            return
        more = self._held.pop(what, 0)
        self._last[what] = now
        who = self.subjects.get(zid, "an unknown subject")
        self.write(
            f"terresoro router: access control denied {who}: {action} on {key} "
            f"(session {zid[:8]})" + (f"; {more} more since the last such line" if more else "")
        )


class _Filter:
    """A file descriptor (1 or 2) through a pipe into a :class:`DenialLog`."""

    def __init__(self, fd: int, log_factory=DenialLog):
        read, write = os.pipe()
        self.fd = fd
        self._orig = os.dup(fd)
        self._out = os.fdopen(os.dup(self._orig), "w", buffering=1, errors="replace")
        os.dup2(write, fd)
        os.close(write)
        self._lock = threading.Lock()
        self.log = log_factory(self._write)
        self._thread = threading.Thread(target=self._pump, args=(read,), daemon=True)
        self._thread.start()

    def _write(self, text: str) -> None:
        with self._lock:  # the pump's lines and the router's own (say) from two threads
            self._out.write(text + "\n")
            self._out.flush()

    def _pump(self, fd: int) -> None:
        with os.fdopen(fd, "r", errors="replace") as f:
            for line in f:
                try:
                    self.log.feed(line.rstrip("\n"))
                except Exception:  # never lose a line, never block the router's output
                    self._write(line.rstrip("\n"))

    def close(self, timeout: float = 2.0) -> None:
        """Put the descriptor back and let the pump print what is still in the pipe."""
        (sys.stdout if self.fd == 1 else sys.stderr).flush()
        os.dup2(self._orig, self.fd)  # the pipe's last writer is gone: the pump reads to EOF
        self._thread.join(timeout)
        os.close(self._orig)
        self._out.close()


class _Filters:
    def __init__(self, fds):
        self.filters = [_Filter(fd) for fd in fds]

    def say(self, text: str) -> None:
        """Print one of the router's own lines on its standard output, past the pipe: a
        line printed into the pipe can land inside a line of Zenoh's that is still being
        written, and then reads as Zenoh's (and is dropped with it)."""
        self.filters[0]._write(text)

    def close(self) -> None:
        for f in self.filters:
            f.close()


def filter_output() -> _Filters:
    """Run this process's standard output and error through :class:`DenialLog` from now
    on (Zenoh's log writes to file descriptor 1 directly); ``close()`` it before exit."""
    return _Filters((1, 2))
