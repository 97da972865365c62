"""The supervisor's stops: an estop, the bridge gone, no pose, a pose inside an obstacle, and
the resume when every cause has cleared.

Part of :class:`agents.planner.supervisor.Supervisor` (a mixin: the state lives on the
supervisor). ``stops`` maps each active cause to its text; the robot is stopped while any is
there (an active ``Estop`` is published unless someone else's estop is the cause), and when
the last one clears the stop is released and the supervisor re-plans from the measured pose
(``recovery``).
"""

from __future__ import annotations

from common import messages
from common.messages import EventLevel, PlanReason
from common.messages import SupervisorMode as Mode

__all__ = ["StopsMixin", "PURSUING", "BUSY"]

# Modes in which the supervisor pursues a goal (a pose inside an obstacle or no pose for too
# long stops the robot), and those in which the same goal again is nothing new.
PURSUING = (Mode.EXECUTING, Mode.PLANNING)
BUSY = (Mode.EXECUTING, Mode.PLANNING, Mode.STOPPED)


class StopsMixin:
    """Stop causes, their clearing and the resume."""

    def on_estop(self, msg: messages.Estop, now: float) -> list[messages.Message]:
        """An estop seen on the bus. Our own (same ``source``) are ignored."""
        out: list[messages.Message] = []
        if msg.source == self.source:
            return out
        if msg.active:
            who = msg.source or "the bus"
            self._stop("estop", f"estop from {who}: {msg.reason}", now, out, publish=False)
        else:
            self._clear("bridge_stopped", now, out, resume=False)
            self._clear("estop", now, out)
        return self._finish(out, now)

    def on_bridge_alive(self, alive: bool, now: float) -> list[messages.Message]:
        """Liveliness of the bridge (agent ``actuator``)."""
        out: list[messages.Message] = []
        previous = self.bridge_alive
        self.bridge_alive = bool(alive)
        if not alive and previous is not False:
            self.command = None  # whatever was running is lost with the bridge
            self._stop("bridge", "the bridge (agent actuator) is gone", now, out)
        elif alive and previous is False:
            self._clear("bridge", now, out)
        return self._finish(out, now)

    def _stop(self, cause: str, text: str, now: float, out: list, publish: bool = True) -> None:
        if cause in self.stops:
            return
        self.stops[cause] = text
        if publish:
            out.append(messages.Estop(reason=text, active=True, source=self.source, stamp=now))
            self.estop_out = True
        if self.mode in BUSY:
            self._last_cycle = None  # the robot may be moved while stopped
            if self.command is not None:
                self.command = None  # the stop relaxes the limbs; its cycles no longer count
            if self.plan is not None and self.mode != Mode.STOPPED:
                self.pending = self.pending or PlanReason.RECOVERY
            self.mode = Mode.STOPPED
            self.reason = text
        self._event(out, now, "stopped", text, EventLevel.WARNING, {"cause": cause})

    def _clear(self, cause: str, now: float, out: list, resume: bool = True) -> None:
        if cause not in self.stops:
            return
        del self.stops[cause]
        text = f"cleared: {cause}"
        self._event(out, now, "stop_cleared", text, EventLevel.INFO, {"cause": cause})
        if resume and not self.stops:
            if self.mode == Mode.STOPPED:
                self._resume(now, out)
            elif self.mode == Mode.PLANNING and self.pending and self.command is None:
                self._plan(now, self.pending, out)

    def _resume(self, now: float, out: list) -> None:
        if self.estop_out:
            out.append(
                messages.Estop(
                    reason="supervisor resumes", active=False, source=self.source, stamp=now
                )
            )
            self.estop_out = False
        self.mode = Mode.PLANNING
        self.reason = "resuming"
        text = "every stop cause cleared; re-planning"
        self._event(out, now, "resumed", text, EventLevel.INFO)
        reason = PlanReason.RECOVERY if self.plans_made else (self.pending or PlanReason.INITIAL)
        self._plan(now, reason, out)
