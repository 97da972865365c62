"""The supervisor's commands: a plan's steps sent as chunks of gait commands, the bridge's
``gait/status`` followed cycle by cycle, and what each completed cycle measures.

Part of :class:`agents.planner.supervisor.Supervisor` (a mixin: the state lives on the
supervisor; see its module docstring for the behaviour). A plan step is sent as gait
commands of at most ``chunk_cycles`` cycles (the published firmware cannot be interrupted
mid-command) and never past the next interval re-plan; the next chunk goes out when the
bridge reports the command ``done``. After each completed cycle the plan's prediction is
compared with the measured pose (:mod:`agents.planner.prediction`), the gait statistics and
the surface posterior are updated, and when the chunk ends the re-plan policy decides.
"""

from __future__ import annotations

from dataclasses import dataclass

from agents.planner.chunk_check import next_chunk_blocked
from agents.planner.prediction import CycleRecord, cycle_errors
from common import messages, se2
from common.messages import EventLevel, GaitStatusKind, PlanReason, StopCause
from common.messages import SupervisorMode as Mode

__all__ = ["CommandsMixin"]


@dataclass
class _Command:
    command_id: int
    gait: str
    cycles: int
    sent: float
    last_heard: float
    completed: int = 0
    states: tuple[int, ...] = ()
    surface: str = ""  # the library its states came from ("": the one library)


class CommandsMixin:
    """Chunks, gait statuses and completed cycles of the supervisor."""

    def on_gait_status(self, st: messages.GaitStatus, now: float) -> list[messages.Message]:
        """Progress of the running command (statuses of other commands are ignored)."""
        out: list[messages.Message] = []
        cmd = self.command
        if cmd is None:
            return out
        if st.command_id != cmd.command_id and not (st.command_id < 0 and st.gait == cmd.gait):
            return out
        cmd.last_heard = now
        if st.kind == GaitStatusKind.ERROR:
            self.command = None
            self.command_failures += 1
            delay = self.policy.retry_delay(self.command_failures)
            self._event(
                out,
                now,
                "gait_error",
                f"gait command {cmd.command_id} failed: {st.error}"
                + (f"; retrying in {delay:.1f} s" if delay else ""),
                EventLevel.WARNING,
            )
            if self.mode == Mode.EXECUTING:
                if delay:
                    self.retry_at = now + delay
                    self.reason = f"{self.command_failures} commands failed; retry in {delay:.1f} s"
                else:
                    self._plan(now, PlanReason.RECOVERY, out)
            return self._finish(out, now)
        if st.kind == GaitStatusKind.STOPPED:
            self.command = None
            if st.stop_cause == StopCause.SUPERVISOR_LOST:
                # The bridge stopped because it could not hear us (its watchdog) or saw us
                # leave; that we hear it now means the outage is over: no user go-ahead to
                # wait for, re-plan from the measured pose.
                self._event(
                    out,
                    now,
                    "bridge_lost_us",
                    f"the bridge stopped gait command {cmd.command_id} while it could not "
                    f"hear the supervisor ({st.error}); re-planning from the measured pose",
                    EventLevel.WARNING,
                )
                if self.mode == Mode.EXECUTING:
                    self._replan_when_possible(PlanReason.RECOVERY, now, out)
                return self._finish(out, now)
            if not self.stops and self.mode == Mode.EXECUTING:
                # The bridge has already relaxed the limbs: no estop of ours on top.
                self._stop(
                    "bridge_stopped", "the bridge stopped the gait command", now, out, publish=False
                )
            return self._finish(out, now)
        finished = st.kind == GaitStatusKind.DONE or st.done
        completed = cmd.cycles if finished else min(int(st.cycle), cmd.cycles)
        while cmd.completed < completed:
            cmd.completed += 1
            self._cycle_completed(cmd, now, out)
        if finished:
            self.command = None
            switch = False
            if self.plan is not None and self.step_index < len(self.plan.steps):
                if self.step_done >= self.plan.steps[self.step_index][1]:
                    self.step_index += 1
                    self.step_done = 0
                    switch = True
            self._after_chunk(now, switch, out)
        return self._finish(out, now)

    def _send_chunk(self, now: float, out: list) -> None:
        plan = self.plan
        if plan is None or self.step_index >= len(plan.steps) or self.stops:
            return
        name = plan.steps[self.step_index][0]
        cycles = self._next_chunk_cycles()
        surface, gait = self._step_gait(self.step_index)
        states = tuple(int(s) for s in gait.states)
        cmd = _Command(self.next_command_id, name, int(cycles), now, now, 0, states, surface)
        self.next_command_id += 1
        self.command = cmd
        out.append(
            messages.GaitCommand(
                gait=name,
                states=[int(s) for s in gait.states],
                cycles=cmd.cycles,
                command_id=cmd.command_id,
                state_duration=gait.state_duration,
                plan_id=self.plan_id,
                source=self.source,
                stamp=now,
            )
        )

    def _step_gait(self, index: int):
        """``(surface, gait)`` of plan step ``index``: from the library of the step's surface
        with several libraries, else from the plan's library (``surface`` ``""``)."""
        name = self.plan.steps[index][0]
        surfaces = getattr(self.plan, "surfaces", None) or []
        if self._surfaces and index < len(surfaces):
            return surfaces[index], self._plan_library_of(surfaces[index])[name]
        return "", self.plan_library[name]

    def _cycle_completed(self, cmd: _Command, now: float, out: list) -> None:
        self.command_failures = 0
        self.cycles_done += 1
        if self.plan is None or not self.plan.ok:
            return
        self.step_done += 1
        self.cycles_since_plan += 1
        self.plan_cycle = min(self.plan_cycle + 1, len(self.plan.predicted) - 1)
        pred = self.plan.predicted[self.plan_cycle]
        pe = he = sur = None
        meas = None
        if self.pose is not None:
            meas = tuple(float(v) for v in self.pose)
            cov = self.plan.covariance
            errors = cycle_errors(
                self.pose,
                pred,
                cov[self.plan_cycle] if len(cov) > self.plan_cycle else None,
                self.pose_cov,
            )
            pe, he, sur = errors.position, errors.heading, errors.surprise
            self.position_error, self.heading_error = pe, he
            if sur is not None:
                self.surprise = sur
                if self.policy.is_surprise(sur):
                    self.surprised = True
            # one library: stats per gait name, as before; several: per gait and surface
            key = f"{cmd.gait}@{cmd.surface}" if cmd.surface else cmd.gait
            last = self._last_cycle
            self._last_cycle = (self.pose.copy(), key, cmd.states)
            if last is not None and last[1] == key and last[2] == cmd.states:
                if self.tracker is not None:
                    self._identify(last[0], cmd, now, out)
                # after the identification: several surfaces' cycles go to the one it holds
                self._add_gait_stats(cmd, se2.between(last[0], self.pose))
        self.history.append(
            CycleRecord(
                self.plan_id,
                self.plan_cycle,
                cmd.gait,
                tuple(float(v) for v in pred),
                meas,
                pe,
                he,
                now,
                sur,
            )
        )

    def _after_chunk(self, now: float, switch: bool, out: list) -> None:
        if self.mode != Mode.EXECUTING:
            return
        if self.pending:
            self._plan(now, self.pending, out)
            return
        if self.plan is None or self.step_index >= len(self.plan.steps):
            if self.closed_loop:
                self._plan(now, PlanReason.ERROR_THRESHOLD, out)
            else:
                d = self._distance_to_goal()
                where = f"{d * 1000:.0f} mm" if d is not None else "an unknown distance"
                self._fail(f"plan completed {where} from the goal (re-planning off)", now, out)
            return
        reason = self.policy.reason_after_chunk(
            cycles_since_plan=self.cycles_since_plan,
            surprised=self.surprised,
            switch=switch,
            position_error=self.position_error or 0.0,
            next_chunk_blocked=self._next_chunk_blocked,
        )
        if reason is not None:
            self._plan(now, reason, out)
        else:
            self._send_chunk(now, out)

    def _next_chunk_cycles(self) -> int:
        name, n = self.plan.steps[self.step_index]
        return self.policy.chunk_cycles(n - self.step_done, self.cycles_since_plan)

    def _next_chunk_blocked(self) -> bool:
        """Whether the next chunk, run from the measured pose, would enter occupied cells."""
        if self.pose is None or self.planner is None:
            return False
        gait = self._step_gait(self.step_index)[1]
        return next_chunk_blocked(
            self.pose,
            gait,
            self._next_chunk_cycles(),
            self.planner.costmap,
            self.psec,
            self.pose_cov,
        )
