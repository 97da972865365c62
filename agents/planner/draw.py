"""The planner figure (paper, Fig. "Trajectory planner"): cost map C(x, y) as a heatmap
(dark blue low, yellow high) with the configuration-space obstacles outlined, the obstacles,
explored expansions (one colour per translation gait T1..T4 after the rotation R), the plan
(dark red), the start pose g_0 and the goal x_goal with its radius delta_goal. A world with
surfaces shows them over the cost map as the planner is told them (the map layer's regions
filled, the map-only ones hatched, the floor-only ones dashed: :mod:`common.surface_style`).
"""

from __future__ import annotations

import numpy as np

from agents.planner.plan import GaitPlan
from agents.planner.planner import Planner
from common.figures import (
    COLORS,
    draw_goal,
    draw_path,
    draw_points,
    draw_pose,
    draw_world,
    new_figure,
)
from common.surface_style import draw_surfaces

__all__ = ["draw_plan"]

# Cyan, yellow, light green and orange for T1..T4, as in the paper's figure.
_GAIT_COLORS = ["#00bed2", "#f0d200", "#8ce678", "#ff8c00"]


def draw_plan(planner: Planner, plan: GaitPlan, max_expansions: int = 400, dpi: float = 140):
    """The figure as a matplotlib ``Figure`` (10 x 6 in: 1400 x 840 px at the default
    dpi). Expansions are drawn when the planner recorded them (``record=True``)."""
    from matplotlib.collections import LineCollection

    world = planner.world
    cm = planner.costmap
    title = f"{world.name}: " + (
        f"{len(plan.steps)} steps, {plan.cycles} cycles, {plan.cost:.0f} s ({plan.search})"
        if plan.ok
        else f"no plan: {plan.no_plan_reason}"
    )
    fig = new_figure(10.0, 6.0, dpi=dpi)
    ax = fig.add_subplot(label="plan")
    ax.set_title(title[:110])
    h, w = cm.cost.shape
    extent = (
        cm.origin_x,
        cm.origin_x + w * cm.resolution,
        cm.origin_y,
        cm.origin_y + h * cm.resolution,
    )
    heat = ax.imshow(
        cm.cost,
        cmap="viridis",
        vmin=0.0,
        vmax=1.0,
        origin="lower",
        extent=extent,
        interpolation="nearest",
        zorder=0,
    )
    fig.colorbar(heat, ax=ax, shrink=0.8, label="cost C(x, y)")
    # The configuration-space obstacles (cost above the threshold) as a thin white outline.
    if cm.occupied.any() and not cm.occupied.all():
        xs = cm.origin_x + (np.arange(w) + 0.5) * cm.resolution
        ys = cm.origin_y + (np.arange(h) + 0.5) * cm.resolution
        ax.contour(
            xs,
            ys,
            cm.occupied.astype(float),
            levels=[0.5],
            colors="white",
            linewidths=0.8,
            zorder=1,
        )
    draw_surfaces(ax, world, fill_floor=False, zorder=1.5)  # nothing for a world without
    draw_world(ax, world)
    names = [t.label or t.name for t in planner.library.translations]
    segments: list[list[np.ndarray]] = [[] for _ in names]
    k = planner.primitives.options.samples
    for e in plan.explored[:max_expansions]:
        if e.paths is None:
            continue
        for a in range(e.valid.shape[0]):
            for i in range(e.valid.shape[1]):
                ok = np.nonzero(e.valid[a, i])[0]
                if not len(ok):
                    continue
                last = (int(ok.max()) + 1) * k
                pts = np.vstack([e.rot_paths[a, -1:, :2], e.paths[a, i, :last, :2]])
                segments[i % len(segments)].append(pts)
    for i, n in enumerate(names):
        if segments[i]:
            color = _GAIT_COLORS[i % len(_GAIT_COLORS)]
            ax.add_collection(
                LineCollection(
                    segments[i], colors=color, linewidths=0.8, label=f"explored {n}", zorder=3
                )
            )
    if plan.ok and len(plan.predicted) > 1:
        draw_path(
            ax,
            _fine_path(planner, plan),
            color=COLORS["planned"],
            width=3.0,
            label="plan",
            zorder=4,
        )
        draw_points(ax, plan.predicted, color=COLORS["planned"], size=3, zorder=4)
    if plan.ok and len(plan.covariance) > 1:
        _draw_ellipses(ax, planner, plan)
    draw_pose(ax, plan.start, color=COLORS["abandoned"], label="start g0")
    draw_goal(ax, plan.goal, plan.goal_radius, label="goal")
    ax.legend(loc="best", fontsize="small", framealpha=0.85)
    return fig


def _draw_ellipses(ax, planner: Planner, plan: GaitPlan, most: int = 40) -> None:
    """Position ellipses at confidence 1 - risk along the plan (at most ``most``): dashed,
    the distribution the plan predicts from its start (the supervisor's surprise test);
    solid, in risk mode, the ones the chance constraint checked, each step started again
    from a measured pose's covariance. The predicted rings grow large and cross walls:
    thin, half-transparent outlines under the obstacles (zorder 1.5: above the cost map
    and its outline, below the obstacles at 2), so they do not hide the map. The checked
    rings clear the obstacles by the chance constraint: on top, over the plan."""
    from matplotlib.collections import LineCollection

    from agents.planner import uncertainty

    k = planner.primitives.scale
    pct = f"{100 * (1 - planner.primitives.options.risk):g}%"
    every = max(1, int(np.ceil((len(plan.predicted) - 1) / most)))
    idx = np.arange(every, len(plan.predicted), every)

    def rings(cov):
        s = uncertainty.position_covariance(plan.predicted[idx], cov[idx])
        return [
            uncertainty.ellipse_points(plan.predicted[i], c, k) for i, c in zip(idx, s, strict=True)
        ]

    ax.add_collection(
        LineCollection(
            rings(plan.covariance), colors="white", linewidths=0.7, linestyles="--",
            alpha=0.6, label=f"predicted {pct} ellipse", zorder=1.5,
        )
    )  # fmt: skip
    if plan.mode == "risk" and not plan.fallback:
        p0 = plan.covariance[0]
        libs = _step_libraries(planner, plan)
        checked = uncertainty.predict_covariance(p0, plan.steps, libs, plan.step_starts)
        ax.add_collection(
            LineCollection(
                rings(checked), colors="#ff3cc8", linewidths=1.0, alpha=0.8,
                label=f"checked {pct} ellipse (per step)", zorder=5,
            )
        )  # fmt: skip


def _step_libraries(planner: Planner, plan: GaitPlan) -> list:
    """The library each step was planned with: its surface's across surfaces, else the one."""
    surfaces = list(getattr(plan, "surfaces", []) or [])
    if not surfaces:
        return [planner.library] * len(plan.steps)
    return [planner.library_for(s) for s in surfaces]


def _fine_path(planner: Planner, plan: GaitPlan, per_cycle: int = 6) -> np.ndarray:
    """Points along the plan's exact gait motions (``per_cycle`` per cycle)."""
    from common import se2

    g = np.asarray(plan.start, dtype=float)
    pts = [g[:2]]
    for (gait, n), lib in zip(plan.steps, _step_libraries(planner, plan), strict=True):
        gt = lib[gait]
        s = np.arange(1, n * per_cycle + 1) / per_cycle
        rel = se2.exp(np.outer(s * gt.period, gt.twist))
        poses = se2.compose(g, rel)
        pts.extend(poses[:, :2])
        g = poses[-1]
    return np.array(pts)
