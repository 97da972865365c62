"""The paper's Fig. 5 panels, drawn from a log alone (``terresoro plot`` and the demo).

Three panels, as in the paper's closed-loop figure:

1. *scene*: obstacles (red), the measured path (cyan), start and end pose, the target
   (green X) with its acceptance circle of radius delta_goal;
2. *paths*: the measured path (blue) against the planned path (maroon): the part of every
   plan that was executed, with the abandoned rest of re-planned plans dotted pink, gait
   switches (blue dots) and path recalculations (red);
3. *errors*: position error |p - p_hat| (m) and heading error |theta - theta_hat| (deg)
   between the measured pose and the plan's predicted pose, against time, with the
   re-plans marked (the sudden corrections).

:func:`plot_run` takes decoded messages (from a log or collected live), :func:`plot_file`
reads a log. Both return a BGR image (save it with ``common.canvas.save_png``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from common.canvas import COLORS, Canvas, TimePanel, hstack, vstack
from common.messages import (
    GaitCommand,
    GaitStatus,
    Goal,
    Message,
    MessageError,
    Plan,
    Pose,
    SupervisorStatus,
    World,
    decode_for_key,
)

__all__ = ["RunData", "collect", "plot_run", "plot_file"]


@dataclass
class RunData:
    """The messages of one run that the figure needs, sorted by time."""

    poses: list[Pose] = field(default_factory=list)
    plans: list[Plan] = field(default_factory=list)
    statuses: list[SupervisorStatus] = field(default_factory=list)
    commands: list[GaitCommand] = field(default_factory=list)
    gait_statuses: list[GaitStatus] = field(default_factory=list)
    world: World | None = None
    goal: Goal | None = None

    @property
    def t0(self) -> float:
        stamps = [m.stamp for m in (self.poses[:1] + self.plans[:1] + self.statuses[:1]) if m]
        return min(stamps) if stamps else 0.0


def collect(messages: Iterable) -> RunData:
    """Sort decoded messages into a :class:`RunData`.

    Items may be messages, ``(key, message)`` pairs, or anything else (ignored).
    """
    run = RunData()
    for item in messages:
        msg = item[1] if isinstance(item, tuple) and len(item) == 2 else item
        if isinstance(msg, Pose):
            run.poses.append(msg)
        elif isinstance(msg, Plan):
            run.plans.append(msg)
        elif isinstance(msg, SupervisorStatus):
            run.statuses.append(msg)
        elif isinstance(msg, GaitCommand):
            run.commands.append(msg)
        elif isinstance(msg, GaitStatus):
            run.gait_statuses.append(msg)
        elif isinstance(msg, World):
            run.world = msg  # the last one wins: the map the run ended with
        elif isinstance(msg, Goal):
            run.goal = msg
    for lst in (run.poses, run.plans, run.statuses, run.commands, run.gait_statuses):
        lst.sort(key=lambda m: m.stamp)
    return run


def _goal(run: RunData) -> tuple[float, float, float] | None:
    if run.goal is not None:
        return run.goal.x, run.goal.y, run.goal.radius
    for p in reversed(run.plans):
        if p.goal:
            return p.goal[0], p.goal[1], p.goal_radius
    if run.world is not None and run.world.goal is not None:
        return run.world.goal[0], run.world.goal[1], run.world.goal_radius
    return None


def _extent(run: RunData, whole_world: bool = True) -> tuple[float, float, float, float]:
    """The scene's extent: the whole floor, or (``whole_world=False``) the run's paths."""
    if run.world is not None and whole_world:
        return 0.0, 0.0, run.world.width, run.world.height
    pts = [(p.x, p.y) for p in run.poses]
    pts += [(q[0], q[1]) for p in run.plans for q in p.predicted]
    g = _goal(run)
    if g:
        pts.append((g[0], g[1]))
    if not pts:
        return 0.0, 0.0, 1.0, 1.0
    a = np.asarray(pts)
    lo, hi = a.min(axis=0), a.max(axis=0)
    pad = max(0.05, 0.1 * float(max(hi - lo)))
    # Room above for the legend, which the canvas draws in the top-left corner.
    top = hi[1] + pad + 0.35 * float(max(hi - lo) + 2 * pad)
    x0, y0, x1, y1 = lo[0] - pad, lo[1] - pad, hi[0] + pad, top
    if run.world is not None:  # never beyond the floor
        x0, y0 = max(x0, 0.0), max(y0, 0.0)
        x1, y1 = min(x1, run.world.width), min(y1, run.world.height)
    return x0, y0, x1, y1


def _pose_at(run: RunData, t: float) -> tuple[float, float] | None:
    """The measured position at time ``t`` (the last pose at or before it)."""
    if not run.poses:
        return None
    stamps = np.array([p.stamp for p in run.poses])
    i = int(np.searchsorted(stamps, t, side="right")) - 1
    p = run.poses[max(0, i)]
    return p.x, p.y


def _executed_split(plan: Plan, next_plan: Plan | None) -> int:
    """How many predicted poses of ``plan`` were executed before ``next_plan`` replaced it:
    the index of the predicted pose nearest to where the next plan started."""
    pred = np.asarray(plan.predicted, float)
    if next_plan is None or len(pred) == 0:
        return len(pred)
    start = np.asarray(next_plan.start[:2], float)
    d = np.hypot(pred[:, 0] - start[0], pred[:, 1] - start[1])
    return int(np.argmin(d)) + 1


def _scene_base(run: RunData, title: str, width: int, whole_world: bool = True) -> Canvas:
    x0, y0, x1, y1 = _extent(run, whole_world)
    c = Canvas(x0, y0, x1, y1, width=width, title=title)
    if run.world is not None:
        from common.world import WorldMap

        c.obstacles(WorldMap.from_message(run.world), color=COLORS["red"])
    g = _goal(run)
    if g:
        c.circle(g[0], g[1], g[2], COLORS["green"], thickness=2)
        c.cross(g[0], g[1], COLORS["green"], label="target, acceptance circle")
    return c


def _scene_panel(run: RunData, width: int) -> np.ndarray:
    c = _scene_base(run, "scene: start, end, path", width)
    if run.poses:
        path = [(p.x, p.y) for p in run.poses]
        c.polyline(path, COLORS["cyan"], thickness=3, label="measured path")
        first, last = run.poses[0], run.poses[-1]
        c.pose((first.x, first.y, first.theta), COLORS["orange"], label="start pose")
        c.pose((last.x, last.y, last.theta), COLORS["purple"], label="end pose")
    elif run.world is not None and run.world.start is not None:
        c.pose(run.world.start, COLORS["orange"], label="start pose")
    return c.finish()


def _paths_panel(run: RunData, width: int) -> np.ndarray:
    # Zoomed on the run, as in the paper's middle panels.
    c = _scene_base(run, "measured vs planned path", width, whole_world=False)
    ok_plans = [p for p in run.plans if p.status == "ok" and p.predicted]
    for i, plan in enumerate(ok_plans):
        nxt = ok_plans[i + 1] if i + 1 < len(ok_plans) else None
        pred = np.asarray(plan.predicted, float)
        k = _executed_split(plan, nxt)
        if k < len(pred):
            c.polyline(pred[k - 1 :, :2], COLORS["pink"], thickness=2, dashed=True)
            c.add_legend("abandoned plan", COLORS["pink"])
        c.polyline(pred[:k, :2], COLORS["maroon"], thickness=2, label="planned path")
    if run.poses:
        c.polyline([(p.x, p.y) for p in run.poses], COLORS["blue"], 2, label="measured path")
    switches = _gait_switch_times(run)
    pts = [p for p in (_pose_at(run, t) for t in switches) if p is not None]
    if pts:
        c.dots(pts, COLORS["blue"], radius=5, label="gait switch")
    replans = [p for p in ok_plans[1:]]
    if replans:
        rp = [(p.start[0], p.start[1]) for p in replans]
        c.dots(rp, COLORS["red"], radius=6, label=f"re-plan ({len(replans)})")
    return c.finish()


def _gait_switch_times(run: RunData) -> list[float]:
    """Times at which a different gait began (from commands; else from gait statuses)."""
    out, last = [], None
    source = run.commands or [s for s in run.gait_statuses if s.kind in ("accepted", "state")]
    for m in source:
        if m.gait != last:
            if last is not None:
                out.append(m.stamp)
            last = m.gait
    return out


def _error_panels(run: RunData, width: int) -> np.ndarray:
    t0 = run.t0
    st = [s for s in run.statuses]
    t = [s.stamp - t0 for s in st]
    pos = [s.position_error if s.position_error is not None else math.nan for s in st]
    head = [math.degrees(s.heading_error) if s.heading_error is not None else math.nan for s in st]
    replan_t = [p.stamp - t0 for p in run.plans[1:]]
    p1 = TimePanel(width, 300, "position error", "m")
    p1.line(t, pos, COLORS["blue"], "position error")
    p2 = TimePanel(width, 300, "orientation error", "deg")
    p2.line(t, np.abs(head), COLORS["maroon"], "heading error")
    for panel in (p1, p2):
        for rt in replan_t:
            panel.vline(rt, COLORS["red"], "re-plan")
    imgs = [p1.render(), p2.render()]
    if not st:
        import cv2

        for img in imgs:
            cv2.putText(
                img,
                "no supervisor/status in this log",
                (80, 150),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.6,
                COLORS["grey"],
                1,
                cv2.LINE_AA,
            )
    return vstack(imgs)


def plot_run(messages: Iterable, title: str | None = None, panel_width: int = 640) -> np.ndarray:
    """The Fig. 5 row for one run (scene | paths | errors) as a BGR image.

    ``messages``: decoded messages (or ``(key, message)`` pairs) of the run; poses, plans,
    supervisor statuses, gait commands/statuses, world and goal are used, the rest ignored.
    """
    run = messages if isinstance(messages, RunData) else collect(messages)
    row = hstack(
        [
            _scene_panel(run, panel_width),
            _paths_panel(run, panel_width),
            _error_panels(run, panel_width),
        ]
    )
    if not title:
        return row
    import cv2

    band = np.full((40, row.shape[1], 3), 255, np.uint8)
    cv2.putText(
        band, title, (10, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.8, COLORS["black"], 2, cv2.LINE_AA
    )
    return vstack([band, row])


def read_run(path: str | os.PathLike, robot: str | None = None) -> RunData:
    """The run's messages from a log (malformed payloads skipped); only ``robot``'s keys
    when given, else the robot of the first pose."""
    from agents.recorder.log_reader import read_messages

    wanted = {"pose", "plan", "supervisor/status", "gait/command", "gait/status", "world", "goal"}
    items = []
    for m in read_messages(path):
        parts = m.key.split("/", 2)
        if len(parts) != 3 or parts[2] not in wanted:
            continue
        if robot is not None and parts[1] != robot:
            continue
        try:
            items.append((parts[1], decode_for_key(m.key, m.payload)))
        except MessageError:
            continue
    if robot is None:
        robots = [r for r, v in items if isinstance(v, Pose)] or [r for r, _ in items]
        robot = robots[0] if robots else None
    return collect(v for r, v in items if r == robot and isinstance(v, Message))


def plot_file(
    path: str | os.PathLike, title: str | None = None, robot: str | None = None
) -> np.ndarray:
    """:func:`plot_run` of the log at ``path`` (titled with its file name by default)."""
    from pathlib import Path

    run = read_run(path, robot)
    if not (run.poses or run.plans or run.statuses):
        from agents.recorder.log_reader import LogError

        raise LogError(f"{path}: no poses, plans or supervisor statuses to plot")
    return plot_run(run, title=title if title is not None else Path(path).name)
