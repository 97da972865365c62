"""The supervisor's surfaces (issue 22): which library each step is sent with, the surface
identified after every cycle, and the switch of library with its re-plan.

Part of :class:`agents.planner.supervisor.Supervisor` (a mixin: the state lives on the
supervisor; the posterior itself is :mod:`agents.planner.surface_tracking`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from common.messages import PlanReason
from common.messages import SupervisorMode as Mode

if TYPE_CHECKING:
    from agents.planner.supervisor_commands import _Command

__all__ = ["SurfacesMixin"]


class SurfacesMixin:
    """Several surfaces' libraries: the planning surface and identification."""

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
        message, and on a confident change its event and a re-plan."""
        got, switched = self.tracker.observe(
            start, self.pose, cmd.states, cmd.gait, self.world, self.source, now
        )
        out.extend(got)
        if switched and self.mode == Mode.EXECUTING and self.goal is not None:
            self._replan_when_possible(PlanReason.SURFACE_CHANGED, now, out)
