"""What the supervisor says about itself: its :class:`~common.messages.SupervisorStatus` (at a
steady rate, and whenever its mode or reason change) and its :class:`~common.messages.Event` s.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from common.messages import Event, EventLevel, SupervisorStatus

if TYPE_CHECKING:
    from agents.planner.supervisor import Supervisor

__all__ = ["distance_to_goal", "status_of", "event"]


def distance_to_goal(pose, goal) -> float | None:
    """Distance (m) from the measured position to the goal's centre; None while either is
    unknown."""
    if goal is None or pose is None:
        return None
    return math.hypot(pose[0] - goal[0], pose[1] - goal[1])


def status_of(sup: Supervisor, now: float) -> SupervisorStatus:
    """The status of ``sup`` at ``now``: mode and reason, errors against the plan's
    prediction, distance to the goal, re-plans and progress, and the surface of the next step
    (``""`` with one library: the status keeps its bytes)."""
    return SupervisorStatus(
        mode=sup.mode,
        distance_to_goal=distance_to_goal(sup.pose, sup.goal),
        position_error=sup.position_error,
        heading_error=sup.heading_error,
        replans=sup.replans,
        plan_id=sup.plan_id if sup.plan is not None else -1,
        gait=sup.command.gait if sup.command is not None else "",
        cycles_done=sup.cycles_done,
        reason=sup.reason,
        stamp=now,
        surface=sup.planning_surface,
    )


def event(
    source: str,
    now: float,
    kind: str,
    text: str,
    level: EventLevel,
    data: dict[str, Any] | None = None,
) -> Event:
    """An event of the supervisor: ``kind`` the tag (``replan``, ``stopped``...), ``text``
    the sentence, ``data`` the details."""
    return Event(
        kind=kind, message=text, source=source, level=level, data=dict(data or {}), stamp=now
    )
