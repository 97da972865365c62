"""The paper's Fig. 5 panels, drawn from a log alone (``terresoro plot`` and the demo).

Three panels, as in the paper's closed-loop figure:

1. *scene*: obstacles (red), the measured path (cyan), start and end pose, the target
   (green X) with its acceptance circle of radius delta_goal; on a world with surfaces, the
   floor coloured by surface (:mod:`common.surface_style`: one colour per surface, map-only
   regions hatched, floor-only ones dashed), on this panel and the next;
2. *paths*: the measured path (blue) against the planned path (maroon): the part of every
   plan that was executed, with the abandoned rest of re-planned plans dotted pink, gait
   switches (blue dots) and path recalculations (red);
3. *errors*: position error |p - p_hat| (m) and heading error |theta - theta_hat| (deg)
   between the measured pose and the plan's predicted pose, against the robot's time, with
   the re-plans marked (the sudden corrections).

Time is the robot's, read off the messages' stamps (capture times): real seconds on the
robot, simulated seconds in a simulated run (the sim's clock, from its ``sim/truth``
messages or ``sim_status`` events, runs ``speed`` times faster than the stamps), from zero
at the run's first pose, plan or status. See :func:`robot_clock`.

:func:`plot_run` takes decoded messages (from a log or collected live), :func:`plot_file`
reads a log. Both return a matplotlib ``Figure``; save it with
``common.figures.save_figure(fig, "run.png")`` (or ``.pdf``, ``.svg``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from agents.recorder.log_robot import description_of, kind_of_events
from common.codec import decode_for_key
from common.figures import (
    COLORS,
    draw_goal,
    draw_path,
    draw_points,
    draw_pose,
    draw_world,
    new_figure,
)
from common.keys import base_topic
from common.messages import (
    Event,
    GaitCommand,
    GaitStatus,
    GaitStatusKind,
    Goal,
    Message,
    MessageError,
    Plan,
    PlanStatus,
    Pose,
    SimTruth,
    SupervisorStatus,
    World,
)
from common.surface_style import draw_surfaces

__all__ = ["RunData", "RobotClock", "collect", "robot_clock", "plot_run", "plot_file"]

# Axes labels of the figure, for whoever looks for a panel in ``fig.axes``.
PANELS = ("scene", "paths", "position error", "heading error")


@dataclass
class RunData:
    """The messages of one run that the figure needs, sorted by time."""

    poses: list[Pose] = field(default_factory=list)
    plans: list[Plan] = field(default_factory=list)
    statuses: list[SupervisorStatus] = field(default_factory=list)
    commands: list[GaitCommand] = field(default_factory=list)
    gait_statuses: list[GaitStatus] = field(default_factory=list)
    truths: list[SimTruth] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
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
    lists = {
        Pose: run.poses,
        Plan: run.plans,
        SupervisorStatus: run.statuses,
        GaitCommand: run.commands,
        GaitStatus: run.gait_statuses,
        SimTruth: run.truths,
        Event: run.events,
    }
    for item in messages:
        msg = item[1] if isinstance(item, tuple) and len(item) == 2 else item
        if type(msg) in lists:
            lists[type(msg)].append(msg)
        elif isinstance(msg, World):
            run.world = msg  # the last one wins: the map the run ended with
        elif isinstance(msg, Goal):
            run.goal = msg
    for lst in lists.values():
        lst.sort(key=lambda m: m.stamp)
    return run


@dataclass(frozen=True)
class RobotClock:
    """Message stamps to the robot's seconds since the run's start: ``rate * (stamp - t0)``.

    ``rate`` is 1 on a real robot and the sim's speed in a simulated run; ``label`` names
    the axis accordingly."""

    t0: float
    rate: float = 1.0
    simulated: bool = False

    def __call__(self, stamps) -> np.ndarray:
        return self.rate * (np.asarray(stamps, dtype=float) - self.t0)

    @property
    def label(self) -> str:
        return "sim time (s)" if self.simulated else "time (s)"


def robot_clock(run: RunData) -> RobotClock:
    """The run's clock. In a simulated run the sim's clock is fitted (least squares, a
    straight line) to its ``(stamp, sim_time)`` samples: ``sim/truth`` messages and
    ``sim_status`` events; with fewer than two samples the ``sim_started`` event's speed is
    used. Without any of them the run is real and its time is the stamps'."""
    samples = [(m.stamp, m.sim_time) for m in run.truths]
    sim_events = [e for e in run.events if e.source == "sim"]
    samples += [
        (e.stamp, float(e.data["sim_time"]))
        for e in sim_events
        if e.kind == "sim_status" and isinstance(e.data.get("sim_time"), int | float)
    ]
    if len(samples) >= 2:
        s = np.asarray(samples, dtype=float)
        dt = s[:, 0] - s[0, 0]  # fit on small numbers: stamps are ~1.8e9 s
        if np.ptp(dt) > 0:
            rate = float(np.polyfit(dt, s[:, 1], 1)[0])
            if math.isfinite(rate) and rate > 0:
                return RobotClock(run.t0, rate, simulated=True)
    for e in sim_events:
        speed = e.data.get("speed") if e.kind == "sim_started" else None
        if isinstance(speed, int | float) and math.isfinite(speed) and speed > 0:
            return RobotClock(run.t0, float(speed), simulated=True)
    return RobotClock(run.t0)


def _goal(run: RunData) -> tuple[float, float, float] | None:
    if run.goal is not None:
        return run.goal.x, run.goal.y, run.goal.radius
    for p in reversed(run.plans):
        if p.goal:
            return p.goal[0], p.goal[1], p.goal_radius
    if run.world is not None and run.world.goal is not None:
        return run.world.goal[0], run.world.goal[1], run.world.goal_radius
    return None


def _run_extent(run: RunData) -> tuple[float, float, float, float]:
    """The extent of the run's paths and goal, padded (the zoomed panel's)."""
    pts = [(p.x, p.y) for p in run.poses]
    pts += [(q[0], q[1]) for p in run.plans for q in p.predicted]
    g = _goal(run)
    if g:
        pts += [(g[0] - g[2], g[1] - g[2]), (g[0] + g[2], g[1] + g[2])]
    if not pts:
        return 0.0, 0.0, 1.0, 1.0
    a = np.asarray(pts)
    lo, hi = a.min(axis=0), a.max(axis=0)
    pad = max(0.05, 0.08 * float(max(hi - lo)))
    x0, y0, x1, y1 = lo[0] - pad, lo[1] - pad, hi[0] + pad, hi[1] + pad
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


def _gait_switch_times(run: RunData) -> list[float]:
    """Times at which a different gait began (from commands; else from gait statuses)."""
    out, last = [], None
    source = run.commands or [
        s for s in run.gait_statuses if s.kind in (GaitStatusKind.ACCEPTED, GaitStatusKind.STATE)
    ]
    for m in source:
        if m.gait != last:
            if last is not None:
                out.append(m.stamp)
            last = m.gait
    return out


def _legend_below(ax) -> None:
    # Below the axes and their x label, so that it hides nothing of the scene (constrained
    # layout makes room for it): anchored a fixed 30 points under the axes, whatever their
    # height.
    from matplotlib.transforms import offset_copy

    below = offset_copy(ax.transAxes, fig=ax.figure, y=-30, units="points")
    ax.legend(
        loc="upper center",
        bbox_to_anchor=(0.5, 0.0),
        bbox_transform=below,
        ncol=3,
        fontsize="small",
        frameon=False,
    )


def _scene_base(ax, run: RunData, title: str) -> None:
    """Obstacles and goal; the axes are the whole floor when the log holds the world."""
    ax.set_title(title)
    if run.world is not None:
        draw_surfaces(ax, run.world)  # nothing for a world that names no surface
        draw_world(ax, run.world)
    else:
        x0, y0, x1, y1 = _run_extent(run)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    g = _goal(run)
    if g:
        draw_goal(ax, g[:2], g[2], label="target, acceptance circle")


def _measured_path(ax, run: RunData, panel: str, color: str, **kw) -> None:
    # Its SVG group is named, for scripts that restyle the path in a paper's figure.
    points = [(p.x, p.y) for p in run.poses]
    draw_path(ax, points, color=color, label="measured path", gid=f"{panel}-measured-path", **kw)


LIMB_LENGTH = 0.115  # m, hub centre to a relaxed limb's tip (the sim's renderer draws the same)


def _draw_limbs(ax, pose, robot, color: str, name: str) -> None:
    """The robot's N limbs at ``pose``: limb 1 along the body's +x, the others every 360/N
    degrees counter-clockwise (``common/robot.py``); one SVG group per pose."""
    x, y, t = (float(v) for v in pose[:3])
    for k in range(robot.limbs):
        a = t + 2 * math.pi * k / robot.limbs
        ax.plot([x, x + LIMB_LENGTH * math.cos(a)], [y, y + LIMB_LENGTH * math.sin(a)],
                color=color, lw=3.0, alpha=0.55, solid_capstyle="round", zorder=5,
                gid=f"scene-{name}-limb-{k + 1}")  # fmt: skip


def _scene_panel(ax, run: RunData, robot=None) -> None:
    _scene_base(ax, run, "scene: start, end, path")
    if run.poses:
        _measured_path(ax, run, "scene", COLORS["measured"], width=2.5)
        first, last = run.poses[0], run.poses[-1]
        for p, name in ((first, "start"), (last, "end")):
            draw_pose(
                ax, (p.x, p.y, p.theta), color=COLORS[name], label=f"{name} pose", length=0.08
            )
            if robot is not None:
                _draw_limbs(ax, (p.x, p.y, p.theta), robot, COLORS[name], name)
    elif run.world is not None and run.world.start is not None:
        draw_pose(ax, run.world.start, color=COLORS["start"], label="start pose")
    _legend_below(ax)


def _paths_panel(ax, run: RunData) -> None:
    # Zoomed on the run, as in the paper's middle panels.
    _scene_base(ax, run, "measured vs planned path")
    x0, y0, x1, y1 = _run_extent(run)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ok_plans = [p for p in run.plans if p.status == PlanStatus.OK and p.predicted]
    labelled = set()

    def once(label: str) -> str | None:
        if label in labelled:
            return None
        labelled.add(label)
        return label

    for i, plan in enumerate(ok_plans):
        nxt = ok_plans[i + 1] if i + 1 < len(ok_plans) else None
        pred = np.asarray(plan.predicted, float)
        k = _executed_split(plan, nxt)
        if k < len(pred):
            draw_path(
                ax,
                pred[k - 1 :],
                color=COLORS["abandoned"],
                style=":",
                label=once("abandoned plan"),
            )
        draw_path(ax, pred[:k], color=COLORS["planned"], label=once("planned path"))
    if run.poses:
        _measured_path(ax, run, "paths", COLORS["executed"], zorder=3.5)
    pts = [p for p in (_pose_at(run, t) for t in _gait_switch_times(run)) if p is not None]
    draw_points(ax, pts, color=COLORS["executed"], label="gait switch", size=5)
    replans = ok_plans[1:]
    draw_points(
        ax,
        [p.start[:2] for p in replans],
        color=COLORS["replan"],
        size=7,
        zorder=4.5,
        label=f"re-plan ({len(replans)})",
    )
    _legend_below(ax)


def _error_panels(ax_pos, ax_head, run: RunData) -> None:
    clock = robot_clock(run)
    st = run.statuses
    t = clock([s.stamp for s in st])
    pos = [s.position_error if s.position_error is not None else math.nan for s in st]
    head = [
        abs(math.degrees(s.heading_error)) if s.heading_error is not None else math.nan for s in st
    ]
    replan_t = clock([p.stamp for p in run.plans[1:]])
    for ax, values, color, name, unit in (
        (ax_pos, pos, COLORS["executed"], "position error", "m"),
        (ax_head, head, COLORS["heading"], "heading error", "deg"),
    ):
        ax.set_title(name)
        ax.set_ylabel(f"{name} ({unit})")
        ax.grid(True, color="#e1e1e1", lw=0.8)
        if len(st):
            ax.plot(t, values, color=color, lw=1.8, label=name)
        else:
            ax.text(
                0.5,
                0.5,
                "no supervisor/status in this log",
                transform=ax.transAxes,
                ha="center",
                va="center",
                color=COLORS["note"],
            )
        for i, rt in enumerate(replan_t):
            ax.axvline(rt, color=COLORS["replan"], lw=1.5, label="re-plan" if i == 0 else None)
        ax.set_ylim(bottom=0.0)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="best", fontsize="small", framealpha=0.85)
    ax_head.set_xlabel(clock.label)
    if len(t):  # time zero (the run's first message) in view, even before the first status
        ax_pos.set_xlim(left=min(0.0, float(np.min(t))))


def run_robot(run: RunData, robot_kind: str | None = None):
    """The robot description the figure draws the limbs of: ``robot_kind`` when given, else
    the kind the run's ``sim_started`` event names; None for the paper's four-limb robot
    (whose figure stays as it always was: poses as arrows, no limbs)."""
    kind = robot_kind or kind_of_events(run.events)
    desc = description_of(kind, "the run") if kind else None
    return None if desc is None or desc.name == "terresoro4" else desc


def plot_run(
    messages: Iterable, title: str | None = None, dpi: float = 120, robot_kind: str | None = None
):
    """The Fig. 5 row for one run (scene | paths | errors) as a matplotlib ``Figure``
    (16 x 5.6 in: 1920 x 672 px at the default dpi).

    ``messages``: decoded messages (or ``(key, message)`` pairs) of the run; poses, plans,
    supervisor statuses, gait commands/statuses, sim truths and events (for the sim's
    clock), world and goal are used, the rest ignored. The axes are labelled (``get_label``)
    with the names in :data:`PANELS`. Another robot than the paper's (``robot_kind``, or
    the kind the sim's ``sim_started`` event names) is drawn with its N limbs at the start
    and end poses.
    """
    run = messages if isinstance(messages, RunData) else collect(messages)
    fig = new_figure(16.0, 5.6, dpi=dpi)
    gs = fig.add_gridspec(2, 3, width_ratios=[1.25, 1.0, 1.0])
    scene = fig.add_subplot(gs[:, 0], label=PANELS[0])
    paths = fig.add_subplot(gs[:, 1], label=PANELS[1])
    ax_pos = fig.add_subplot(gs[0, 2], label=PANELS[2])
    ax_head = fig.add_subplot(gs[1, 2], sharex=ax_pos, label=PANELS[3])
    _scene_panel(scene, run, run_robot(run, robot_kind))
    _paths_panel(paths, run)
    _error_panels(ax_pos, ax_head, run)
    if title:
        fig.suptitle(title, fontweight="bold")
    return fig


def read_run(path: str | os.PathLike, robot: str | None = None) -> RunData:
    """The run's messages from a log (malformed payloads skipped); only ``robot``'s keys
    when given, else the robot of the first pose."""
    from agents.recorder.log_reader import read_messages

    wanted = {
        "pose",
        "plan",
        "supervisor/status",
        "gait/command",
        "gait/status",
        "world",
        "goal",
        "sim/truth",
        "events",
    }
    items = []
    for m in read_messages(path):
        parts = m.key.split("/", 2)
        if len(parts) != 3 or base_topic(parts[2]) not in wanted:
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
    path: str | os.PathLike,
    title: str | None = None,
    robot: str | None = None,
    robot_kind: str | None = None,
):
    """:func:`plot_run` of the log at ``path`` (titled with its file name by default);
    ``robot_kind`` as in :func:`plot_run`."""
    from pathlib import Path

    run = read_run(path, robot)
    if not (run.poses or run.plans or run.statuses):
        from agents.recorder.log_reader import LogError

        raise LogError(f"{path}: no poses, plans or supervisor statuses to plot")
    title = title if title is not None else Path(path).name
    return plot_run(run, title=title, robot_kind=robot_kind)
