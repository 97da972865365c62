"""Process lifecycle: stop cleanly on SIGINT and SIGTERM."""

from __future__ import annotations

import signal
import threading

__all__ = ["install_stop_handlers"]


def install_stop_handlers(stop: threading.Event | None = None) -> threading.Event:
    """Make SIGINT and SIGTERM set ``stop`` (returned) instead of killing the process.

    The agent's main loop waits on the event and then closes its bus, so liveliness tokens
    are withdrawn and files are closed. A second signal exits at once.
    """
    stop = stop or threading.Event()

    def handler(signum, _frame):
        if stop.is_set():
            raise SystemExit(128 + signum)
        stop.set()

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, handler)
        signal.signal(signal.SIGTERM, handler)
    return stop
