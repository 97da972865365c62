"""The view's text and number channels: supervisor status, gait status, plans and the
surface posterior as JSON
(with their JSON Schemas, for Foxglove's Plot and Raw Message panels), events, re-plans and
mode changes as ``foxglove.Log`` lines (Log panel); and goals published from Foxglove's 3D
panel turned into bus goals."""

from __future__ import annotations

import json
import math
from typing import Any

from foxglove.messages import Log, LogLevel

from adapters.foxglove.scene import timestamp
from common import messages as m

__all__ = [
    "SUPERVISOR_SCHEMA",
    "GAIT_SCHEMA",
    "PLAN_SCHEMA",
    "SURFACE_SCHEMA",
    "supervisor_json",
    "surface_json",
    "status_line",
    "gait_json",
    "plan_json",
    "event_log",
    "text_log",
    "plan_summary",
    "GoalError",
    "GOAL_TOPICS",
    "goal_from_client",
]

# A number that may be unknown: declared "number" and left out of the message while unknown.
# The open-source Foxglove viewers (Lichtblick, the old Studio) read a property's "type" only
# as one string and refuse the whole channel for ["number", "null"] ("Unsupported type").
_MAYBE_NUMBER = {"type": "number"}
_MAYBE_FIELDS = ("distance_to_goal", "position_error", "heading_error", "heading_error_deg")
_TIME = {
    "type": "object",
    "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}},
    "required": ["sec", "nsec"],
}


def _schema(
    title: str, description: str, props: dict[str, Any], optional: tuple[str, ...] = ()
) -> dict[str, Any]:
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "description": description,
        "type": "object",
        "properties": {"timestamp": _TIME, **props},
        "required": ["timestamp", *(p for p in props if p not in optional)],
    }


SUPERVISOR_SCHEMA = _schema(
    "terresoro.view.SupervisorStatus",
    "Closed-loop supervisor status: errors between the measured pose and the plan's "
    "prediction (m, rad and degrees), distance to the goal (m); left out while unknown.",
    {
        "mode": {"type": "string"},
        "distance_to_goal": _MAYBE_NUMBER,
        "position_error": _MAYBE_NUMBER,
        "heading_error": _MAYBE_NUMBER,
        "heading_error_deg": _MAYBE_NUMBER,
        "replans": {"type": "integer"},
        "plan_id": {"type": "integer"},
        "gait": {"type": "string"},
        "cycles_done": {"type": "integer"},
        "reason": {"type": "string"},
        "surface": {"type": "string"},
    },
    optional=(*_MAYBE_FIELDS, "surface"),
)
GAIT_SCHEMA = _schema(
    "terresoro.view.GaitStatus",
    "Progress of the running gait command; limbs is the state's limb bits, limb 1 first.",
    {
        "gait": {"type": "string"},
        "kind": {"type": "string"},
        "cycle": {"type": "integer"},
        "cycles": {"type": "integer"},
        "state": {"type": "integer"},
        "limbs": {"type": "string"},
        "done": {"type": "boolean"},
        "command_id": {"type": "integer"},
        "error": {"type": "string"},
    },
)
PLAN_SCHEMA = _schema(
    "terresoro.view.Plan",
    "A gait plan: its steps (gait, cycles), why it was made, its cost and planning time.",
    {
        "plan_id": {"type": "integer"},
        "reason": {"type": "string"},
        "status": {"type": "string"},
        "steps": {
            "type": "array",
            "items": {
                "type": "object",
                "properties": {"gait": {"type": "string"}, "cycles": {"type": "integer"}},
                "required": ["gait", "cycles"],
            },
        },
        "total_cycles": {"type": "integer"},
        "cost": {"type": "number"},
        "planning_time": {"type": "number"},
        "expansions": {"type": "integer"},
        "no_plan_reason": {"type": "string"},
    },
)


# The posterior per surface as a list (the surfaces are the robot's, known only when the
# messages come): a Plot series picks one with a filter,
# ``/r1/surface.probabilities[:]{surface=="carpet"}.p``.
SURFACE_SCHEMA = _schema(
    "terresoro.view.Surface",
    "What the robot walks on, after each gait cycle: the posterior probability p of every "
    "surface, the most likely and the confident one (what the supervisor plans with), the "
    "probability of the confident one, the map's surface at the pose, and the cycles since "
    "the last change point; switched is true on the cycle the confident surface changed.",
    {
        "probabilities": {
            "type": "array",
            "items": {
                "type": "object",
                "properties": {"surface": {"type": "string"}, "p": {"type": "number"}},
                "required": ["surface", "p"],
            },
        },
        "most_likely": {"type": "string"},
        "confident": {"type": "string"},
        "confident_p": {"type": "number"},
        "map_surface": {"type": "string"},
        "cycles_since_change": {"type": "integer"},
        "cycle": {"type": "integer"},
        "gait": {"type": "string"},
        "switched": {"type": "boolean"},
    },
)


def _time(stamp: float) -> dict[str, int]:
    t = timestamp(stamp)
    return {"sec": t.sec, "nsec": t.nsec}


def supervisor_json(s: m.SupervisorStatus) -> dict[str, Any]:
    """The supervisor status as plain JSON (the paper's Fig. 5 errors over time); an error
    or distance not known yet is left out (a gap in a plot), not null."""
    he = s.heading_error
    out = {
        "timestamp": _time(s.stamp),
        "mode": s.mode,
        "distance_to_goal": s.distance_to_goal,
        "position_error": s.position_error,
        "heading_error": he,
        "heading_error_deg": None if he is None else math.degrees(he),
        "replans": s.replans,
        "plan_id": s.plan_id,
        "gait": s.gait,
        "cycles_done": s.cycles_done,
        "reason": s.reason,
    }
    if s.surface:  # one library: no surface, the channel's messages as before
        out["surface"] = s.surface
    return {k: v for k, v in out.items() if v is not None or k not in _MAYBE_FIELDS}


def surface_json(s: m.Surface) -> dict[str, Any]:
    """The surface posterior as plain JSON (:data:`SURFACE_SCHEMA`)."""
    probs = s.probabilities
    return {
        "timestamp": _time(s.stamp),
        "probabilities": [{"surface": k, "p": float(v)} for k, v in probs.items()],
        "most_likely": s.most_likely,
        "confident": s.confident,
        "confident_p": float(probs.get(s.confident, 0.0)),
        "map_surface": s.map_surface,
        "cycles_since_change": s.cycles_since_change,
        "cycle": s.cycle,
        "gait": s.gait,
        "switched": s.switched,
    }


def status_line(s: m.SupervisorStatus, surface: m.Surface | None = None) -> str:
    """The line drawn on the camera image: the mode, the distance to the goal and, with
    several surfaces, the surface the next step is planned on with its probability (from
    the latest ``surface`` message), e.g. ``executing  goal 12.3 cm  on carpet (p 0.97)``."""
    d = s.distance_to_goal
    line = s.mode + (f"  goal {d * 100:.1f} cm" if d is not None else "")
    if s.surface:
        line += f"  on {s.surface}"
        if surface is not None and s.surface in surface.probabilities:
            line += f" (p {surface.probabilities[s.surface]:.2f})"
    return line


def gait_json(g: m.GaitStatus, limbs: int = 4) -> dict[str, Any]:
    """A gait status as plain JSON; ``limbs`` is the state's N limb bits (``limbs`` of the
    robot description), limb 1 first."""
    return {
        "timestamp": _time(g.stamp),
        "gait": g.gait,
        "kind": g.kind,
        "cycle": g.cycle,
        "cycles": g.cycles,
        "state": g.state,
        "limbs": f"{g.state - 1:0{limbs}b}" if 1 <= g.state <= 1 << limbs else "",
        "done": g.done,
        "command_id": g.command_id,
        "error": g.error,
    }


def plan_json(p: m.Plan) -> dict[str, Any]:
    """A plan's summary as plain JSON (its predicted poses are drawn in the 3D scene)."""
    return {
        "timestamp": _time(p.stamp),
        "plan_id": p.plan_id,
        "reason": p.reason,
        "status": p.status,
        "steps": [{"gait": s.gait, "cycles": s.cycles} for s in p.steps],
        "total_cycles": sum(s.cycles for s in p.steps),
        "cost": p.cost,
        "planning_time": p.planning_time,
        "expansions": p.expansions,
        "no_plan_reason": p.no_plan_reason,
    }


def plan_summary(p: m.Plan) -> str:
    """One line saying what a plan is, e.g. ``plan 3 (error_threshold): Gx4 Rx2``."""
    if p.status != "ok":
        return f"plan {p.plan_id} ({p.reason}): no plan: {p.no_plan_reason or 'unknown reason'}"
    steps = " ".join(f"{s.gait}x{s.cycles}" for s in p.steps) or "(empty)"
    return f"plan {p.plan_id} ({p.reason}): {steps}, cost {p.cost:.2f}"


_LEVELS = {
    "debug": LogLevel.Debug,
    "info": LogLevel.Info,
    "warning": LogLevel.Warning,
    "error": LogLevel.Error,
}


def text_log(stamp: float, level: str, name: str, message: str) -> Log:
    """A ``foxglove.Log`` line; ``level`` one of debug, info, warning, error."""
    return Log(
        timestamp=timestamp(stamp),
        level=_LEVELS.get(level, LogLevel.Info),
        message=message,
        name=name,
    )


def event_log(e: m.Event) -> Log:
    """A bus event as a Log line: ``kind: message`` from its source."""
    text = f"{e.kind}: {e.message}" if e.message else e.kind
    return text_log(e.stamp, e.level, e.source or "events", text)


# -------------------------------------------------------------------------------------------
# Goals from Foxglove.

# Foxglove's 3D panel publishes clicked points on /clicked_point and poses on
# /move_base_simple/goal by default; /<robot>/goal is the view's own.
GOAL_TOPICS = ("/clicked_point", "/move_base_simple/goal")


class GoalError(ValueError):
    """A message from a Foxglove client that is not a goal; the text says why."""


def _xy(obj: Any) -> tuple[float, float] | None:
    if isinstance(obj, dict) and "x" in obj and "y" in obj:
        x, y = obj["x"], obj["y"]
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (x, y)):
            return float(x), float(y)
        raise GoalError(f"x and y must be numbers, got {x!r} and {y!r}")
    return None


def goal_from_client(data: bytes, *, max_size: int = 65536) -> tuple[float, float, str]:
    """(x, y, frame_id) of a point or pose published by a Foxglove client as JSON.

    Accepts what Foxglove's 3D panel publishes (``geometry_msgs/PointStamped``: ``point``;
    ``PoseStamped``: ``pose.position``; ``PoseWithCovarianceStamped``:
    ``pose.pose.position``), Foxglove's ``Point3InFrame`` / ``PoseInFrame``, and a plain
    ``{"x": .., "y": ..}``. The frame is ``header.frame_id`` or ``frame_id`` ('' if none).
    Raises :class:`GoalError` naming what is wrong.
    """
    if len(data) > max_size:
        raise GoalError(f"message of {len(data)} bytes is too large for a goal")
    try:
        doc = json.loads(bytes(data).decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise GoalError(f"not JSON ({e})") from None
    if not isinstance(doc, dict):
        raise GoalError(f"must be a JSON object, got {type(doc).__name__}")
    header = doc.get("header")
    frame = header.get("frame_id", "") if isinstance(header, dict) else doc.get("frame_id", "")
    if not isinstance(frame, str):
        raise GoalError("frame_id must be a string")
    pose = doc.get("pose")
    candidates = [doc.get("point"), doc]
    if isinstance(pose, dict):
        inner = pose.get("pose")
        candidates[1:1] = [
            pose.get("position"),
            inner.get("position") if isinstance(inner, dict) else None,
        ]
    for c in candidates:
        xy = _xy(c)
        if xy is not None:
            x, y = xy
            if not (math.isfinite(x) and math.isfinite(y)):
                raise GoalError(f"x and y must be finite, got {x} and {y}")
            return x, y, frame
    raise GoalError(
        "no position in it (expected point.x/y, pose.position.x/y, pose.pose.position.x/y or x/y)"
    )
