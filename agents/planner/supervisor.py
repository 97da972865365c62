"""The closed-loop supervisor: a pure, event-driven core (no threads, no clock, no Zenoh).

Paper, Sec. "Path Recalculation". The supervisor turns a plan into gait commands, follows
their progress, compares the measured pose with the plan's prediction after every gait cycle,
re-plans by policy, and stops the robot when something is unsafe.

API. Construct ``Supervisor(world, library, planner_section, supervisor_section)`` (or pass a
shared ``planner=`` to reuse its cost map across many runs; ``libraries=``, the gait file's
libraries per surface, to plan with them while the world names surfaces). Then feed it
events, each with the time ``now`` (seconds, any monotonic origin; the same inputs give the
same outputs, bar the measured ``planning_time`` of plans):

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
  message, the same commands as before). Given the gait file's libraries (``libraries=``),
  a world message that brings surfaces switches to every surface's library and one that
  takes them away back to ``library`` (event ``surface_libraries``, the world's re-plan);
  with several libraries the gait statistics are kept per surface, each cycle for the
  surface confident at it, and ``learn_gaits`` blends each surface's into its library
  (:mod:`agents.planner.supervisor_surfaces`).
"""

from __future__ import annotations

import math

import numpy as np

from agents.planner import uncertainty
from agents.planner.gait_stats import GaitStats
from agents.planner.plan import GaitPlan
from agents.planner.planner import Planner
from agents.planner.prediction import CycleRecord
from agents.planner.replan_policy import ReplanPolicy
from agents.planner.supervisor_commands import CommandsMixin, _Command
from agents.planner.supervisor_status import distance_to_goal, event, status_of
from agents.planner.supervisor_stops import BUSY as _BUSY
from agents.planner.supervisor_stops import PURSUING as _PURSUING
from agents.planner.supervisor_stops import StopsMixin
from agents.planner.supervisor_surfaces import SurfacesMixin
from agents.planner.surface_tracking import SurfaceTracker, tracker_for
from common import messages
from common.config import PlannerSection, SupervisorSection
from common.gaits import GaitLibraries, GaitLibrary
from common.messages import EventLevel, PlanReason
from common.messages import SupervisorMode as Mode
from common.world import WorldMap

__all__ = ["Supervisor"]


class Supervisor(CommandsMixin, StopsMixin, SurfacesMixin):
    """Event-driven closed-loop supervisor; see the module docstring for the API. The
    commands, the stops and the surfaces live in their mixins (``supervisor_commands``,
    ``supervisor_stops``, ``supervisor_surfaces``)."""

    def __init__(
        self,
        world: WorldMap | None,
        library: GaitLibrary | GaitLibraries,
        planner_section: PlannerSection | None = None,
        supervisor_section: SupervisorSection | None = None,
        *,
        planner: Planner | None = None,
        source: str = "planner",
        libraries: GaitLibraries | None = None,
    ):
        # several surfaces' libraries: the planner holds them; self.library is its default's
        self._given = library
        if isinstance(library, GaitLibraries):
            library = planner.library if planner is not None else next(iter(library))
        self.library = library
        # the gait file's libraries per surface: planned with while the world names surfaces,
        # `library` while it names none (a world message switches, both ways)
        self.surface_libraries = libraries if libraries is not None and len(libraries) > 1 else None
        self._one_library = library
        self.plan_libraries: GaitLibraries | None = None  # learned ones (several surfaces)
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
        # a surface switch's waiting re-plan: (plan_id, the surface before the switch)
        self._surface_pending: tuple[int, str] | None = None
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
        if self.tracker is not None:  # the map's surfaces walked within a cycle (issue 22)
            self.tracker.note_pose(self.world, p)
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
            switched = self._set_world(world)
        except ValueError as e:  # e.g. too large for the cost map; keep the old world
            text = f"world {world.name!r} rejected: {e}"
            self._event(out, now, "world_rejected", text, EventLevel.ERROR)
            return self._finish(out, now)
        self._event(out, now, "world", f"new world {world.name!r}", EventLevel.INFO)
        if switched:
            self._libraries_event(world, now, out)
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
    def _set_world(self, world: WorldMap) -> bool:
        """Plan on ``world`` from now on; True when that switched between one library and
        every surface's (``surface_libraries``; raises, keeping the old world, on a world the
        libraries cannot plan on)."""
        switched = False
        if self.planner is None:
            libs = self.surface_libraries
            given = libs if libs is not None and world.has_surfaces else self._given
            self._use_planner(Planner(world, given, self.psec))
        else:
            switched = self._switch_libraries(world)
            if not switched:
                self.planner.set_world(world)
        self.world = world
        return switched

    def _distance_to_goal(self) -> float | None:
        return distance_to_goal(self.pose, self.goal)

    def request_replan(self, reason: PlanReason, now: float) -> list[messages.Message]:
        """Re-plan for ``reason`` from outside (an evaluation arm told the true surface): now
        if the robot can take a command, else when the running chunk ends; the messages."""
        out: list[messages.Message] = []
        self._replan_when_possible(reason, now, out)
        return out

    def withdraw_replan(self, reason: PlanReason) -> bool:
        """Drop a re-plan for ``reason`` that waits for the running chunk (an evaluation arm
        told the true surface, whose hub is back on the surface its plan was told, as a
        switch and its switch back drop theirs: ``supervisor_surfaces``); whether one was."""
        if self.pending != reason:
            return False
        self.pending = None
        return True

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
        if self.cfg.learn_gaits and self.gait_stats.report():
            planner = self._learned_planner()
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
        self._gait_stats_event(now, out)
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
