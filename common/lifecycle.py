"""Process lifecycle: stop cleanly on SIGINT and SIGTERM."""

from __future__ import annotations

import signal
import threading

__all__ = ["Interrupted", "current_stop", "install_stop_handlers", "stop_signal"]

# The event the installed handlers set, and the signal that set it: code that blocks before
# the agent's main loop (waiting for the router) looks here so that a signal ends the wait.
_current: threading.Event | None = None
_signum: int | None = None


class Interrupted(KeyboardInterrupt):
    """A stop was asked for (SIGINT or SIGTERM) while the process was still getting ready;
    the command exits ``128 + signum`` (:attr:`exit_code`)."""

    def __init__(self, signum: int | None, what: str = ""):
        super().__init__(what)
        self.signum = signum if signum is not None else signal.SIGINT
        self.what = what

    @property
    def exit_code(self) -> int:
        return 128 + int(self.signum)


def current_stop() -> threading.Event | None:
    """The event :func:`install_stop_handlers` last installed (None before)."""
    return _current


def stop_signal() -> int | None:
    """The signal that set :func:`current_stop`'s event (None if none came)."""
    return _signum


def install_stop_handlers(stop: threading.Event | None = None) -> threading.Event:
    """Make SIGINT and SIGTERM set ``stop`` (returned) instead of killing the process.

    The agent's main loop waits on the event and then closes its bus, so liveliness tokens
    are withdrawn and files are closed. A second signal exits at once.
    """
    global _current
    stop = stop or threading.Event()

    def handler(signum, _frame):
        global _signum
        if stop.is_set():
            raise SystemExit(128 + signum)
        _signum = signum
        stop.set()

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, handler)
        signal.signal(signal.SIGTERM, handler)
        _current = stop
    return stop


def keep_large_buffers() -> bool:
    """Make glibc's malloc keep megabyte-sized buffers in the heap for reuse.

    A 640x480 BGR frame is ~1 MB and is copied a few times on its way through the bus. By
    default glibc serves such blocks with fresh ``mmap`` calls and unmaps them when freed,
    so every copy of every frame pays ~250 page faults (about 0.2 ms a copy here). Raising
    the mmap and trim thresholds lets freed frame buffers be reused instead: for a process
    handling frames at 15-30 Hz this takes ~0.8 ms off the capture-to-pose latency. Returns
    False (and changes nothing) where the C library is not glibc.
    """
    import ctypes
    import ctypes.util

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    m_trim_threshold, m_mmap_threshold = -1, -3  # from <malloc.h>
    ok = mallopt(m_mmap_threshold, 32 * 1024 * 1024) == 1
    ok = mallopt(m_trim_threshold, 256 * 1024 * 1024) == 1 and ok
    return ok
