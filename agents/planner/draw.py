"""The planner figure (paper, Fig. "Trajectory planner"): cost map C(x, y) as a heatmap,
explored expansions (one colour per translation gait T1..T4 after the rotation R), the plan,
the start pose g_0 and the goal x_goal with its radius delta_goal.
"""

from __future__ import annotations

import numpy as np

from agents.planner.plan import GaitPlan
from agents.planner.planner import Planner
from common.canvas import COLORS, Canvas

__all__ = ["draw_plan"]

# Cyan, yellow, light green and orange for T1..T4, as in the paper's figure.
_GAIT_COLORS = [COLORS["cyan"], COLORS["yellow"], (120, 230, 140), COLORS["orange"]]


def draw_plan(planner: Planner, plan: GaitPlan, width: int = 1400, max_expansions: int = 400):
    """The figure as a BGR image. Expansions are drawn when the planner recorded them."""
    world = planner.world
    cm = planner.costmap
    title = f"{world.name}: " + (
        f"{len(plan.steps)} steps, {plan.cycles} cycles, {plan.cost:.0f} s ({plan.search})"
        if plan.ok
        else f"no plan: {plan.no_plan_reason}"
    )
    canvas = Canvas(0.0, 0.0, world.width, world.height, width=width, title=title[:110])
    canvas.heatmap(cm.cost, cm.resolution, (cm.origin_x, cm.origin_y), lo=0.0, hi=1.0)
    # The occupied boundary (configuration-space obstacles) as a thin outline.
    inner = cm.occupied.copy()
    inner[1:-1, 1:-1] &= (
        cm.occupied[:-2, 1:-1]
        & cm.occupied[2:, 1:-1]
        & cm.occupied[1:-1, :-2]
        & cm.occupied[1:-1, 2:]
    )
    edge = cm.occupied & ~inner
    rows, cols = np.nonzero(edge)
    if len(rows):
        xs, ys = cm.centre_of(rows, cols)
        px = canvas.to_px(xs, ys)
        ok = (
            (px[:, 0] >= 0)
            & (px[:, 0] < canvas.width)
            & (px[:, 1] >= 0)
            & (px[:, 1] < canvas.height)
        )
        canvas.image[px[ok, 1], px[ok, 0]] = COLORS["white"]
    canvas.obstacles(world, color=COLORS["red"])
    names = [t.label or t.name for t in planner.library.translations]
    for e in plan.explored[:max_expansions]:
        if e.paths is None:
            continue
        k = planner.primitives.options.samples
        for a in range(e.valid.shape[0]):
            for i in range(e.valid.shape[1]):
                ok = np.nonzero(e.valid[a, i])[0]
                if not len(ok):
                    continue
                last = (int(ok.max()) + 1) * k
                pts = np.vstack([e.rot_paths[a, -1:], e.paths[a, i, :last]])
                canvas.polyline(pts, _GAIT_COLORS[i % len(_GAIT_COLORS)], thickness=1)
    for i, n in enumerate(names):
        if plan.explored:
            canvas.add_legend(f"explored {n}", _GAIT_COLORS[i % len(_GAIT_COLORS)])
    if plan.ok and len(plan.predicted) > 1:
        fine = _fine_path(planner, plan)
        canvas.polyline(fine, COLORS["maroon"], thickness=3, label="plan")
        canvas.dots(plan.predicted[:, :2], COLORS["maroon"], radius=2)
    canvas.pose(plan.start, COLORS["pink"], label="start g0")
    canvas.cross(plan.goal[0], plan.goal[1], COLORS["green"], label="goal")
    canvas.circle(plan.goal[0], plan.goal[1], plan.goal_radius, COLORS["green"], thickness=1)
    return canvas.finish()


def _fine_path(planner: Planner, plan: GaitPlan, per_cycle: int = 6) -> np.ndarray:
    """Points along the plan's exact gait motions (``per_cycle`` per cycle)."""
    from common import se2

    g = np.asarray(plan.start, dtype=float)
    pts = [g[:2]]
    for gait, n in plan.steps:
        gt = planner.library[gait]
        s = np.arange(1, n * per_cycle + 1) / per_cycle
        rel = se2.exp(np.outer(s * gt.period, gt.twist))
        poses = se2.compose(g, rel)
        pts.extend(poses[:, :2])
        g = poses[-1]
    return np.array(pts)
