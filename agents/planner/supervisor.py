"""The closed-loop supervisor: a pure, event-driven core (no threads, no clock, no Zenoh).

Paper, Sec. "Path Recalculation". The supervisor turns a plan into gait commands, follows
their progress, compares the measured pose with the plan's prediction after every gait cycle,
re-plans by policy, and stops the robot when something is unsafe.

API. Construct ``Supervisor(world, library, planner_section, supervisor_section)`` (or pass a
shared ``planner=`` to reuse its cost map across many runs). Then feed it events, each with the
time ``now`` (seconds, any monotonic origin; the same inputs give the same outputs, bar
the measured ``planning_time`` of plans):

- ``set_goal(goal, now)``: a :class:`common.messages.Goal` or ``(x, y[, radius])``;
- ``on_pose(pose, now)``: a measured :class:`common.messages.Pose`;
- ``on_gait_status(status, now)``: a :class:`common.messages.GaitStatus` from the bridge;
- ``on_estop(msg, now)``: an :class:`common.messages.Estop` seen on the bus (our own, with
  ``source`` equal to ours, are ignored);
- ``on_bridge_alive(alive, now)``: liveliness of the ``actuator`` agent;
- ``on_world(world, now)``: a new :class:`common.world.WorldMap` or ``World`` message;
- ``tick(now)``: call periodically (e.g. 10 Hz) for the pose and command timeouts.

Each returns the list of messages to publish, in order: :class:`~common.messages.GaitCommand`,
:class:`~common.messages.Plan`, :class:`~common.messages.Estop`,
:class:`~common.messages.SupervisorStatus` (whenever mode or reason change) and
:class:`~common.messages.Event`. ``status(now)`` gives the current status for a steady rate.

Behaviour.

- Chunks: a plan step is sent as gait commands of at most ``chunk_cycles`` cycles (the
  published firmware cannot be interrupted mid-command), and never past the next interval
  re-plan. The next chunk goes out when the bridge reports the command ``done``.
- Prediction: after each completed cycle (``cycle`` counts of ``gait/status``) the plan's
  predicted pose is compared with the latest measured pose (:mod:`agents.planner.prediction`).
- Re-planning, from the measured pose, each counting against ``max_replans``: by the
  ``replan`` policy (:mod:`agents.planner.replan_policy`: the paper's ``error_threshold``
  and ``interval``, or ``surprise``), and ``goal_changed`` / ``world_changed`` as soon as the
  robot can take a command (at once when idle, else when the running chunk ends);
  ``recovery`` after a stop is cleared, a command failed or a command went silent for
  ``command_timeout`` s (no ``gait/status`` at all), with a back-off after repeated failures.
- Gait statistics: every measured cycle of a gait that ran the cycle before as well (the
  first cycle after a switch carries the switch's own primitive) updates the running mean
  and covariance of that gait (:class:`~agents.planner.gait_stats.GaitStats`), reported in
  a ``gait_stats`` event with every plan; with ``learn_gaits`` the plans use the library
  blended with them.
- Next chunk: in closed loop a chunk that would enter occupied cells from the measured pose
  is re-planned instead (:mod:`agents.planner.chunk_check`, with the planner's chance
  constraint in risk mode).
- Goal: reached when a measured position lies within ``delta_goal`` of the goal: no further
  commands, mode ``reached``.
- Safety: no pose for ``pose_timeout`` s, a measured pose inside an obstacle (the world's
  obstacle cells, not the cost map's margin, which re-planning handles), the bridge gone, or
  an ``estop`` from anyone: publish an active ``Estop`` (except for someone else's estop,
  which is already out), mode ``stopped``. When every cause has cleared (a pose again, a pose
  outside obstacles, the bridge back, the estop released) the stop is released and the
  supervisor re-plans from the measured pose (``recovery``).
- ``failed``: no plan (its reason), the re-plan limit, or an open-loop miss.
- Surfaces (issue 22): given a :class:`~common.gaits.GaitLibraries` (or a ``planner=`` whose
  ``libraries`` hold two or more surfaces), each chunk's states come from the library of its
  plan step's surface (``plan.surfaces``), and with ``identify_surface`` every completed
  cycle updates the surface posterior (:mod:`agents.planner.surface_tracking`): a
  :class:`~common.messages.Surface` message per update; when the confident surface changes,
  an event ``surface_changed`` and a re-plan from the measured pose (``surface_changed``,
  as soon as the running chunk ends) on the identified surface. ``SupervisorStatus.surface``
  is the surface of the next step. With one library none of this happens (no ``Surface``
  message, the same commands as before); ``learn_gaits`` blends only a single library.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from agents.planner import uncertainty
from agents.planner.chunk_check import next_chunk_blocked
from agents.planner.gait_stats import GaitStats
from agents.planner.plan import GaitPlan
from agents.planner.planner import Planner
from agents.planner.prediction import CycleRecord, cycle_errors
from agents.planner.replan_policy import ReplanPolicy
from agents.planner.supervisor_status import distance_to_goal, event, status_of
from agents.planner.surface_tracking import SurfaceTracker, tracker_for
from common import messages, se2
from common.config import PlannerSection, SupervisorSection
from common.gaits import GaitLibraries, GaitLibrary
from common.messages import EventLevel, GaitStatusKind, PlanReason, StopCause
from common.messages import SupervisorMode as Mode
from common.world import WorldMap

__all__ = ["Supervisor"]

# Modes in which the supervisor pursues a goal (a pose inside an obstacle or no pose for too
# long stops the robot), and those in which the same goal again is nothing new.
_PURSUING = (Mode.EXECUTING, Mode.PLANNING)
_BUSY = (Mode.EXECUTING, Mode.PLANNING, Mode.STOPPED)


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


class Supervisor:
    """Event-driven closed-loop supervisor; see the module docstring for the API."""

    def __init__(
        self,
        world: WorldMap | None,
        library: GaitLibrary | GaitLibraries,
        planner_section: PlannerSection | None = None,
        supervisor_section: SupervisorSection | None = None,
        *,
        planner: Planner | None = None,
        source: str = "planner",
    ):
        # several surfaces' libraries: the planner holds them; self.library is its default's
        self._given = library
        if isinstance(library, GaitLibraries):
            library = planner.library if planner is not None else next(iter(library))
        self.library = library
        self.psec = planner_section or PlannerSection()
        self.cfg = supervisor_section or SupervisorSection()
        self.policy = ReplanPolicy(self.cfg)
        self.surprise_limit = self.policy.surprise_limit
        self.pose_cov = uncertainty.pose_covariance(self.psec.pose_std)
        self.gait_stats = GaitStats(self.pose_cov)
        self.surprised = False
        self.surprise: float | None = None  # of the last cycle
        # measured pose at the end of the last cycle, its gait's key and states
        self._last_cycle: tuple[np.ndarray, str, tuple[int, ...]] | None = None
        self.source = source
        self.planner = planner
        self.plan_library = library  # the library of the current plan (learned, or as given)
        self.world: WorldMap | None = None
        if planner is not None:
            self.world = planner.world
        elif world is not None:
            self._set_world(world)
        self.tracker: SurfaceTracker | None = tracker_for(self.planner, self.cfg)
        self.mode = Mode.IDLE
        self.reason = "no goal yet"
        self.goal: tuple[float, float, float] | None = None
        self.pose: np.ndarray | None = None
        self.pose_time: float | None = None
        self.degraded_poses = 0  # poses from one marker, not planned from
        self.plan: GaitPlan | None = None
        self.plan_id = 0
        self.plans_made = 0
        self.replans = 0
        self.step_index = 0
        self.step_done = 0
        self.plan_cycle = 0  # completed cycles of the current plan = index into predicted
        self.cycles_since_plan = 0
        self.cycles_done = 0  # over the whole run
        self.command: _Command | None = None
        self.next_command_id = 1
        self.pending: PlanReason | None = None
        self.stops: dict[str, str] = {}
        self.estop_out = False  # we published an active estop that is not released yet
        self.bridge_alive: bool | None = None
        self.position_error: float | None = None
        self.heading_error: float | None = None
        self.history: list[CycleRecord] = []
        self._last_reported: tuple[str, str] | None = None
        # Consecutive failed commands with no cycle completed in between, and when to retry:
        # a bridge that fails every command at once must not burn the re-plan limit in a second.
        self.command_failures = 0
        self.retry_at: float | None = None

    # -- policies (see agents.planner.replan_policy) ------------------------------------------
    @property
    def replan_on_error(self) -> bool:
        return self.policy.replan_on_error

    @property
    def replan_interval(self) -> int:
        return self.policy.replan_interval

    @property
    def closed_loop(self) -> bool:
        return self.policy.closed_loop

    # -- inputs ------------------------------------------------------------------------------
    def set_goal(self, goal, now: float) -> list[messages.Message]:
        """Pursue ``goal`` (a Goal message or ``(x, y[, radius])``): a new run."""
        out: list[messages.Message] = []
        if isinstance(goal, messages.Goal):
            g = (float(goal.x), float(goal.y), float(goal.radius))
        else:
            vals = [float(v) for v in goal]
            radius = vals[2] if len(vals) > 2 else self.psec.delta_goal
            g = (vals[0], vals[1], radius)
        if not all(math.isfinite(v) for v in g) or g[2] <= 0:
            raise ValueError(f"goal must be finite x, y and a radius > 0, got {goal!r}")
        if g == self.goal and self.mode in _BUSY:
            return out  # the same goal again (republished): nothing new
        had_goal = self.goal is not None
        self.goal = g
        # A new goal is the user's go-ahead after the bridge stopped a command on its own
        # (an estop, a lost bridge or pose still have to clear).
        self.stops.pop("bridge_stopped", None)
        self.replans = 0
        self.plans_made = 0
        reason = PlanReason.GOAL_CHANGED if had_goal else PlanReason.INITIAL
        if self.mode in (Mode.REACHED, Mode.FAILED, Mode.IDLE):
            self.mode = Mode.PLANNING
            self.reason = "new goal"
        self._replan_when_possible(reason, now, out)
        return self._finish(out, now)

    def on_pose(self, pose, now: float) -> list[messages.Message]:
        """A measured pose (Pose message or (x, y, theta)). A degraded pose (a Pose with
        ``markers_seen`` below 2: the camera followed one marker and held the heading) is
        not a pose to plan from: it is counted in ``degraded_poses`` and otherwise ignored,
        so the pose timeout still runs."""
        out: list[messages.Message] = []
        if isinstance(pose, messages.Pose) and pose.markers_seen < 2:
            self.degraded_poses += 1
            return out
        if isinstance(pose, messages.Pose):
            p = np.array([pose.x, pose.y, pose.theta], dtype=float)
        else:
            p = np.asarray(pose, dtype=float)[:3]
        if not np.all(np.isfinite(p)):
            return out
        self.pose = p
        self.pose_time = now
        self._clear("pose_timeout", now, out, resume=False)
        if self.planner is not None:
            inside = bool(self.planner.costmap.obstacle_at(p[0], p[1]))
            if inside and self.mode in _PURSUING:
                self._stop(
                    "collision",
                    f"measured pose ({p[0]:.3f}, {p[1]:.3f}) is inside an obstacle",
                    now,
                    out,
                )
            elif not inside:
                self._clear("collision", now, out, resume=False)
        if self.goal is not None and self.mode in _PURSUING:
            if self._distance_to_goal() <= self.goal[2]:
                self._reached(now, out)
                return self._finish(out, now)
        if not self.stops and self.mode == Mode.STOPPED:
            self._resume(now, out)
        elif self.mode == Mode.PLANNING and self.command is None and not self.stops:
            self._replan_when_possible(self.pending or PlanReason.INITIAL, now, out)
        return self._finish(out, now)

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

    def on_world(self, world, now: float) -> list[messages.Message]:
        """A new obstacle map (WorldMap or World message); a goal in it becomes the goal."""
        out: list[messages.Message] = []
        if isinstance(world, messages.World):
            try:
                world = WorldMap.from_message(world)
            except ValueError as e:  # WorldError: e.g. a degenerate polygon
                msg = f"world {world.name!r} rejected: {e}"
                self._event(out, now, "world_rejected", msg, EventLevel.ERROR)
                return self._finish(out, now)
        if self.world is not None and _same_world(self.world, world):
            return out
        try:
            self._set_world(world)
        except ValueError as e:  # e.g. too large for the cost map; keep the old world
            text = f"world {world.name!r} rejected: {e}"
            self._event(out, now, "world_rejected", text, EventLevel.ERROR)
            return self._finish(out, now)
        self._event(out, now, "world", f"new world {world.name!r}", EventLevel.INFO)
        if world.goal is not None:
            g = (float(world.goal[0]), float(world.goal[1]), float(world.goal_radius))
            if self.goal is None or g != self.goal:
                return out + self.set_goal(g, now)
        if self.goal is not None and self.mode in _PURSUING:
            reason = (
                PlanReason.WORLD_CHANGED
                if self.plans_made
                else (self.pending or PlanReason.INITIAL)
            )
            self._replan_when_possible(reason, now, out)
        return self._finish(out, now)

    def tick(self, now: float) -> list[messages.Message]:
        """Periodic checks: the pose timeout, a running command gone silent, and the retry
        after failed commands."""
        out: list[messages.Message] = []
        if self.retry_at is not None and now >= self.retry_at:
            self.retry_at = None
            if self.mode == Mode.EXECUTING and self.command is None and not self.stops:
                self._plan(now, PlanReason.RECOVERY, out)
        cmd = self.command
        if (
            cmd is not None
            and self.mode == Mode.EXECUTING
            and self.cfg.command_timeout > 0
            and now - cmd.last_heard > self.cfg.command_timeout
        ):
            self.command = None
            self._event(
                out,
                now,
                "command_timeout",
                f"no gait/status for command {cmd.command_id} for "
                f"{now - cmd.last_heard:.1f} s; re-planning",
                EventLevel.WARNING,
            )
            self._plan(now, PlanReason.RECOVERY, out)
        if self.mode in _PURSUING and self.goal is not None:
            if self.pose_time is not None and now - self.pose_time > self.cfg.pose_timeout:
                self._stop(
                    "pose_timeout",
                    f"no pose for {now - self.pose_time:.1f} s (timeout {self.cfg.pose_timeout} s)",
                    now,
                    out,
                )
        return self._finish(out, now)

    def status(self, now: float) -> messages.SupervisorStatus:
        """The current status (publish at a steady rate)."""
        return status_of(self, now)

    # -- internals ---------------------------------------------------------------------------
    def _set_world(self, world: WorldMap) -> None:
        if self.planner is None:
            self.planner = Planner(world, self._given, self.psec)
            self.library = self.planner.library
            self.plan_library = self.library
            self.tracker = tracker_for(self.planner, self.cfg)
        else:
            self.planner.set_world(world)
        self.world = world

    def _distance_to_goal(self) -> float | None:
        return distance_to_goal(self.pose, self.goal)

    def _replan_when_possible(self, reason: PlanReason, now: float, out: list) -> None:
        """Plan now if the robot can take a command, else when the running chunk ends."""
        if self.command is not None or self.stops:
            self.pending = reason
            return
        self._plan(now, reason, out)

    def _plan(self, now: float, reason: PlanReason, out: list) -> None:
        self.pending = None
        if self.goal is None:
            self.mode, self.reason = Mode.IDLE, "no goal yet"
            return
        missing = [n for n, v in (("world", self.planner), ("pose", self.pose)) if v is None]
        if missing:
            self.mode = Mode.PLANNING
            self.reason = f"waiting for a {' and a '.join(missing)}"
            self.pending = reason
            return
        if self._distance_to_goal() <= self.goal[2]:
            self._reached(now, out)
            return
        if self.plans_made > 0:
            if self.replans >= self.cfg.max_replans:
                self._fail(f"re-plan limit reached ({self.cfg.max_replans} re-plans)", now, out)
                return
            self.replans += 1
        self.plans_made += 1
        planner = self.planner
        if self.cfg.learn_gaits and self.gait_stats.report() and not self._surfaces:
            self.plan_library = self.gait_stats.library(self.library, self.cfg.learn_prior_cycles)
            planner = self.planner.with_library(self.plan_library)
        args = (tuple(self.pose), self.goal[:2], self.goal[2], reason, self.pose_cov)
        if self.tracker is not None:
            # the identified surface where the robot stands (None before any cycle: the map)
            plan = planner.plan(*args, here=self.tracker.confident or None)
        else:
            plan = planner.plan(*args)
        self.surprised = False
        self.plan_id += 1
        self.plan = plan
        out.append(plan.to_message(self.plan_id, stamp=now))
        self.step_index = self.step_done = self.plan_cycle = self.cycles_since_plan = 0
        self.position_error = 0.0 if plan.ok else None
        self.heading_error = 0.0 if plan.ok else None
        stats = self.gait_stats.report()
        if stats:
            self._event(
                out,
                now,
                "gait_stats",
                "measured cycles per gait: "
                + ", ".join(f"{g} {d['cycles']}" for g, d in stats.items())
                + (" (planning with them)" if self.cfg.learn_gaits else ""),
                EventLevel.DEBUG,
                stats,
            )
        if self.plans_made > 1:
            self._event(
                out,
                now,
                "replan",
                f"re-plan #{self.replans} ({reason}): plan {self.plan_id}",
                EventLevel.INFO,
                {"reason": reason, "plan_id": self.plan_id, "status": plan.status},
            )
        if plan.fallback:
            self._event(
                out,
                now,
                "risk_fallback",
                plan.fallback,
                EventLevel.WARNING,
                {"plan_id": self.plan_id},
            )
        if not plan.ok:
            self._fail(f"no plan: {plan.no_plan_reason}", now, out)
            return
        self.mode = Mode.EXECUTING
        self.reason = f"plan {self.plan_id} ({reason}, {plan.cycles} cycles)"
        self._send_chunk(now, out)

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

    @property
    def _surfaces(self) -> bool:
        """Whether the planner plans with several surfaces' libraries."""
        libraries = getattr(self.planner, "libraries", None)
        return libraries is not None and len(libraries) > 1

    @property
    def planning_surface(self) -> str:
        """The surface the next step is planned on (``""``: one library)."""
        plan = self.plan
        if plan is not None and plan.ok and self.step_index < len(getattr(plan, "surfaces", [])):
            return plan.surfaces[self.step_index]
        if self.tracker is not None and self.tracker.confident:
            return self.tracker.confident
        return self.library.surface if self._surfaces else ""

    def _step_gait(self, index: int):
        """``(surface, gait)`` of plan step ``index``: from the library of the step's surface
        with several libraries, else from the plan's library (``surface`` ``""``)."""
        name = self.plan.steps[index][0]
        surfaces = getattr(self.plan, "surfaces", None) or []
        if self._surfaces and index < len(surfaces):
            return surfaces[index], self.planner.library_for(surfaces[index])[name]
        return "", self.plan_library[name]

    def _identify(self, start, cmd: _Command, now: float, out: list) -> None:
        """One measured cycle of ``cmd`` from ``start`` to the measured pose: the surface
        message, and on a confident change its event and a re-plan."""
        got, switched = self.tracker.observe(
            start, self.pose, cmd.states, cmd.gait, self.world, self.source, now
        )
        out.extend(got)
        if switched and self.mode == Mode.EXECUTING and self.goal is not None:
            self._replan_when_possible(PlanReason.SURFACE_CHANGED, now, out)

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
                self.gait_stats.add(key, se2.between(last[0], self.pose))
                if self.tracker is not None:
                    self._identify(last[0], cmd, now, out)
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

    def _reached(self, now: float, out: list) -> None:
        self.mode = Mode.REACHED
        d = self._distance_to_goal()
        self.reason = f"goal reached ({d * 1000:.0f} mm from it)"
        self.pending = None
        data = {"replans": self.replans}
        self._event(out, now, "goal_reached", self.reason, EventLevel.INFO, data)

    def _fail(self, why: str, now: float, out: list) -> None:
        self.mode = Mode.FAILED
        self.reason = why
        self.pending = None
        self._event(out, now, "run_failed", why, EventLevel.ERROR, {"replans": self.replans})

    def _stop(self, cause: str, text: str, now: float, out: list, publish: bool = True) -> None:
        if cause in self.stops:
            return
        self.stops[cause] = text
        if publish:
            out.append(messages.Estop(reason=text, active=True, source=self.source, stamp=now))
            self.estop_out = True
        if self.mode in _BUSY:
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

    def _event(self, out, now, kind, text, level, data=None) -> None:
        out.append(event(self.source, now, kind, text, level, data))

    def _finish(self, out: list, now: float) -> list[messages.Message]:
        state = (self.mode, self.reason)
        if state != self._last_reported:
            self._last_reported = state
            out.append(self.status(now))
        return out


def _same_world(a: WorldMap, b: WorldMap) -> bool:
    da, db = a.to_message().to_dict(), b.to_message().to_dict()
    for d in (da, db):
        d.pop("stamp", None)
        d.pop("seq", None)
    return da == db
