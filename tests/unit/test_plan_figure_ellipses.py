"""The risk plan figure's position ellipses leave the map readable (issue 24): where a ring
crosses an obstacle, the obstacle's pixels stay the obstacle's colour."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from matplotlib.colors import to_rgb

from agents.evaluation.evaluate import world_clearance
from agents.planner.draw import draw_plan
from agents.planner.planner import Planner
from common.config import Config
from common.figures import COLORS
from common.gaits import load_library
from common.world import load_world


def _ring_pixels_inside_obstacles(fig, label: str, margin_px: float = 3.0):
    """RGB of the rendered pixels where the ``label`` rings pass at least ``margin_px``
    inside an obstacle (antialiased edges left out)."""
    fig.canvas.draw()
    ax = fig.axes[0]
    rgba = np.asarray(fig.canvas.buffer_rgba())
    height = rgba.shape[0]
    (rings,) = [c for c in ax.collections if c.get_label() == label]
    red = to_rgb(COLORS["obstacle"])
    obstacles = [p for p in ax.patches if np.allclose(p.get_facecolor()[:3], red)]
    paths = [p.get_path().transformed(p.get_transform()) for p in obstacles]
    out = []
    for seg in rings.get_segments():
        # Dense samples along each ring, so the dashes' gaps cannot hide a crossing.
        seg = np.asarray(seg)
        t = np.linspace(0, len(seg) - 1, 20 * len(seg))
        dense = np.column_stack([np.interp(t, np.arange(len(seg)), seg[:, i]) for i in range(2)])
        px = ax.transData.transform(dense)
        for x, y in px:
            if any(p.contains_point((x, y), radius=-2 * margin_px) for p in paths):
                out.append(rgba[int(round(height - y)), int(round(x)), :3])
    return np.array(out, dtype=float)


@pytest.mark.slow
def test_risk_plan_figure_keeps_obstacles_visible_under_the_ellipses():
    w = load_world("world1")
    lib = load_library("published")
    section = dataclasses.replace(world_clearance(Config(), w).planner, mode="risk")
    planner = Planner(w, lib, section)
    plan = planner.plan(w.start, w.goal, w.goal_radius)
    assert plan.ok and plan.mode == "risk"
    fig = draw_plan(planner, plan)
    red = 255 * np.array(to_rgb(COLORS["obstacle"]))
    pixels = _ring_pixels_inside_obstacles(fig, "predicted 99% ellipse")
    # world1's predicted rings cross the first wall: the check has something to look at.
    assert len(pixels) > 50, len(pixels)
    off = np.linalg.norm(pixels - red, axis=1)
    hidden = float(np.mean(off > 40))
    assert hidden < 0.02, f"{hidden:.0%} of the obstacle pixels under the rings are not red"
    # The checked rings clear the obstacles (the chance constraint): none pass inside one.
    assert len(_ring_pixels_inside_obstacles(fig, "checked 99% ellipse (per step)")) == 0
