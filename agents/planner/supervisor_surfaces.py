"""The supervisor's surfaces (issue 22): which library each step is sent with, the surface
identified after every cycle, the switch of library with its re-plan, a world that gains or
loses surfaces, and the gait statistics per surface.

Part of :class:`agents.planner.supervisor.Supervisor` (a mixin: the state lives on the
supervisor; the posterior itself is :mod:`agents.planner.surface_tracking`).

- **A world that gains surfaces later.** Given the gait file's libraries
  (``Supervisor(..., libraries=)``, what the planner agent passes), a world that names
  surfaces is planned with every surface's library (identification on when
  ``identify_surface`` is), a world that names none with the one library, as if the
  supervisor had started on it: a world message that crosses between the two makes a new
  planner and tracker, an event ``surface_libraries`` (``data``: ``surfaces``, ``library``,
  ``identify``) and the world's re-plan (``world_changed``).
- **Gait statistics per surface.** With several libraries each measured cycle counts for
  the surface the filter is confident of after that cycle (the floor under the hub is not
  known to the robot; with identification off, the surface of the step that commanded it),
  under the gait of that surface's library with the commanded states (``gait@surface``; a
  surface with no such gait takes nothing). ``learn_gaits`` blends each surface's
  statistics into that surface's library; the ``gait_stats`` event reports them per surface
  (``data``: ``{surface: {gait: figures}}``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from agents.planner.gait_stats import surface_key
from agents.planner.planner import Planner
from agents.planner.surface_tracking import tracker_for
from common.gaits import GaitLibraries, GaitLibrary
from common.messages import EventLevel, PlanReason
from common.messages import SupervisorMode as Mode

if TYPE_CHECKING:
    from agents.planner.supervisor_commands import _Command

__all__ = ["SurfacesMixin"]


class SurfacesMixin:
    """Several surfaces' libraries: the planning surface, identification, a world that
    gains or loses surfaces, and the gait statistics per surface."""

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

    def _identify(self, start, cmd: _Command, now: float, out: list) -> None:
        """One measured cycle of ``cmd`` from ``start`` to the measured pose: the surface
        message, and on a confident change its event and a re-plan (dropped again when the
        surface switches back before it is made: :meth:`_switched_back`)."""
        before = self.tracker.confident
        got, switched = self.tracker.observe(
            start, self.pose, cmd.states, cmd.gait, self.world, self.source, now
        )
        out.extend(got)
        if not switched or self.mode != Mode.EXECUTING or self.goal is None:
            return
        if self._switched_back():
            return
        if self.pending is None and self.command is not None:
            # the re-plan waits for the running chunk: remember what it was asked against
            self._surface_pending = (self.plan_id, before)
        self._replan_when_possible(PlanReason.SURFACE_CHANGED, now, out)

    def _switched_back(self) -> bool:
        """Whether the confident surface is back to the one the current plan was made on
        before the re-plan its switch asked for was made (a switch and its switch back
        within one chunk, on noise or on a robot stepping over an edge and back): the
        re-plan is dropped (True), the plan goes on as it was. Measured on
        ``patch3_carpet`` at noise 2 (``docs/surfaces.md``, "`patch3_carpet` at noise 2
        with region trust on"): 75 of 408 switch re-plans in 50 runs were such, and opened
        with 7.8 cycles of rotation on average against 4.4 for the others. A change that
        holds to the chunk's end is re-planned for as before."""
        asked = self._surface_pending
        self._surface_pending = None
        if asked is None or self.pending != PlanReason.SURFACE_CHANGED:
            return False
        plan_id, left = asked
        if plan_id != self.plan_id or self.tracker.confident != left:
            self._surface_pending = asked  # another surface again: the re-plan stands
            return False
        return self.withdraw_replan(PlanReason.SURFACE_CHANGED)

    # -- a world that gains or loses surfaces ------------------------------------------------
    def _use_planner(self, planner) -> None:
        """Plan with ``planner`` from now on (and identify with a tracker of its libraries)."""
        self.planner = planner
        self.library = planner.library
        self.plan_library = self.library
        self.plan_libraries = None
        self.tracker = tracker_for(planner, self.cfg)

    def _switch_libraries(self, world) -> bool:
        """On ``world``, the gait file's libraries if it names surfaces, else the one library:
        a new planner when that changes (True). False without the file's libraries."""
        libs = self.surface_libraries
        several = bool(world.has_surfaces)
        if libs is None or self.planner is None or several == self._surfaces:
            return False
        self._use_planner(Planner(world, libs if several else self._one_library, self.psec))
        return True

    def _libraries_event(self, world, now: float, out: list) -> None:
        """The event ``surface_libraries``: what the world's switch changed."""
        if self._surfaces:
            surfaces = list(self.planner.libraries.surfaces)
            named = ", ".join(world.all_surface_names())
            text = (
                f"world {world.name!r} names surfaces ({named}): planning with every surface's "
                f"library ({', '.join(surfaces)}); "
                + ("identifying the surface" if self.tracker is not None else "identification off")
            )
        else:
            surfaces = []
            text = (
                f"world {world.name!r} names no surface: planning with one library "
                f"({self.library.surface or self.library.name}); no identification"
            )
        data = {
            "surfaces": surfaces,
            "library": self.library.surface or self.library.name,
            "identify": self.tracker is not None,
        }
        self._event(out, now, "surface_libraries", text, EventLevel.INFO, data)

    # -- gait statistics per surface ---------------------------------------------------------
    def _plan_library_of(self, surface: str) -> GaitLibrary:
        """The library a step on ``surface`` of the current plan came from (learned or not)."""
        learned = self.plan_libraries
        if learned is not None and surface in learned.surfaces:
            return learned[surface]
        return self.planner.library_for(surface)

    def _add_gait_stats(self, cmd: _Command, delta) -> None:
        """One measured cycle of ``cmd``: for its gait, or with several libraries for the
        gait of the confident surface's library with its states (module docstring)."""
        if not cmd.surface or not self._surfaces:
            self.gait_stats.add(cmd.gait, delta)
            return
        surface = (self.tracker.confident if self.tracker is not None else "") or cmd.surface
        lib = self.planner.library_for(surface)
        same = [g.name for g in lib if tuple(int(s) for s in g.states) == cmd.states]
        if same:
            gait = cmd.gait if cmd.gait in same else same[0]
            self.gait_stats.add(surface_key(gait, surface), delta)

    def _learned_planner(self):
        """The planner with the measured statistics blended in: the one library, or each
        surface's into its own library."""
        n0 = self.cfg.learn_prior_cycles
        if not self._surfaces:
            self.plan_library = self.gait_stats.library(self.library, n0)
            return self.planner.with_library(self.plan_library)
        given = self.planner.libraries
        learned = GaitLibraries(robot=given.robot, description=given.description)
        for lib in given:
            learned.add(
                self.gait_stats.library(lib, n0, lib.surface), given.sources.get(lib.surface, "")
            )
        self.plan_libraries = learned
        return self.planner.with_library(learned)

    def _gait_stats_event(self, now: float, out: list) -> None:
        """The ``gait_stats`` event (with every plan): per gait, or per surface."""
        stats = self.gait_stats.report()
        if not stats:
            return
        learning = " (planning with them)" if self.cfg.learn_gaits else ""
        if not any("@" in key for key in stats):
            text = ", ".join(f"{g} {d['cycles']}" for g, d in stats.items())
            self._event(
                out, now, "gait_stats", f"measured cycles per gait: {text}{learning}",
                EventLevel.DEBUG, stats,
            )  # fmt: skip
            return
        per = self.gait_stats.by_surface()
        text = "; ".join(
            f"{s or 'unnamed'}: " + ", ".join(f"{g} {d['cycles']}" for g, d in gaits.items())
            for s, gaits in per.items()
        )
        self._event(
            out, now, "gait_stats", f"measured cycles per surface: {text}{learning}",
            EventLevel.DEBUG, per,
        )  # fmt: skip
