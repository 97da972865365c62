"""What the bridge reports: a job's statuses (``GaitStatus``) and events (``Event``), each
to its callback; a callback's exception is logged and never reaches the bridge."""

from __future__ import annotations

import logging
from collections.abc import Callable

from agents.actuator.bridge.job import Job
from common.messages import Event, GaitStatus

log = logging.getLogger("terresoro.actuator")

__all__ = ["Reporter", "FINAL_KINDS"]

FINAL_KINDS = ("done", "error", "stopped")  # a command's last status (``done`` true)


class Reporter:
    """Builds and sends statuses and events through ``on_status`` and ``on_event``."""

    def __init__(
        self,
        on_status: Callable[[GaitStatus], None] | None = None,
        on_event: Callable[[Event], None] | None = None,
    ):
        self.on_status = on_status
        self.on_event = on_event

    def status(self, job: Job, kind: str, *, error: str = "", millis: int = -1) -> None:
        """A status of ``job``: ``accepted``, ``state``, ``cycle`` or a final kind."""
        msg = GaitStatus(
            gait=job.gait,
            cycle=job.done_cycles,
            state=job.state,
            done=kind in FINAL_KINDS,
            kind=kind,
            cycles=job.cycles,
            command_id=job.command_id,
            error=error,
            board_millis=millis,
            index=job.position,
            stop_cause=job.stop_cause if kind == "stopped" else "",
        )
        if self.on_status is not None:
            try:
                self.on_status(msg)
            except Exception:
                log.exception("status callback failed")

    def event(self, kind: str, message: str, level: str = "info", **data) -> None:
        """Log ``message`` and send it as an event of ``kind`` from the actuator."""
        log.log(logging.WARNING if level in ("warning", "error") else logging.INFO, message)
        ev = Event(kind=kind, message=message, source="actuator", level=level, data=data)
        if self.on_event is not None:
            try:
                self.on_event(ev)
            except Exception:
                log.exception("event callback failed")
