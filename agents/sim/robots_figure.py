"""A figure of the simulated robots as the overhead camera sees them: each robot
description's limbs (N, limb 1 along the body's +x) and markers, in a few limb states.

    python -m agents.sim.robots_figure [--robot terresoro4 --robot terresoro3] [-o FILE]

One row per robot, one column per state (all limbs relaxed, limb 1 alone curled, all
curled); the frames are rendered by :func:`agents.sim.render.render_frame` through a camera
that sees 40 cm x 30 cm of floor, each marker numbered in the layout's order, the heading
drawn as an arrow. The row title gives the layout's rotational symmetry (the description's
``markers.symmetry``), from which the localizer's identity rule follows: one frame tells an
asymmetric layout's markers apart, continuity a symmetric one's.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from agents.sim.render import CameraModel, marker_points, render_frame
from common.figures import new_figure, save_figure
from common.robot import RobotError, load_robot

__all__ = ["draw_robots", "main"]

FLOOR = (0.40, 0.30)  # m of floor the figure's camera sees
POSE = (0.20, 0.15, math.radians(15))


def _states(robot) -> list[tuple[str, int]]:
    n = robot.limbs
    one = robot.state_of([1] + [0] * (n - 1))
    return [
        (f"state 1 ({0:0{n}b}): relaxed", 1),
        (f"state {one} ({one - 1:0{n}b}): limb 1 curled", one),
        (f"state {robot.n_states} ({robot.n_states - 1:0{n}b}): all curled", robot.n_states),
    ]


def draw_robots(robots, path: str | Path) -> Path:
    """Draw the figure of the module doc for ``robots`` (:class:`common.robot.Robot`) to
    ``path`` (.png, .pdf or .svg); returns the path."""
    camera = CameraModel.fit_floor(*FLOOR, width=480, height=360, margin=0.0, tilt=0.0)
    fig = new_figure(9.0, 3.0 * len(robots))
    axes = fig.subplots(len(robots), 3, squeeze=False)
    for row, robot in zip(axes, robots, strict=True):
        for ax, (title, state) in zip(row, _states(robot), strict=True):
            img = render_frame(
                None, POSE, state, camera, np.random.default_rng(0), tether=False, robot=robot
            )
            ax.imshow(img[:, :, ::-1])
            px = camera.world_to_pixel(marker_points(POSE, robot.marker_layout))
            for k, (u, v) in enumerate(px):
                ax.annotate(str(k + 1), (u, v), xytext=(4, -4), textcoords="offset points",
                            color="white", fontsize=7)  # fmt: skip
            hub = camera.world_to_pixel([POSE[:2]])[0]
            tip = camera.world_to_pixel(
                [(POSE[0] + 0.07 * math.cos(POSE[2]), POSE[1] + 0.07 * math.sin(POSE[2]))]
            )[0]
            ax.annotate("", tip, hub, arrowprops={"arrowstyle": "->", "color": "white"})
            ax.set_title(title, fontsize=8)
            ax.set_axis_off()
        sym = robot.marker_symmetry
        kind = "asymmetric" if sym == 1 else f"{sym}-fold symmetric"
        row[0].text(
            -0.05, 0.5, f"{robot.name}\n{robot.limbs} limbs, {robot.marker_count} markers\n{kind}",
            transform=row[0].transAxes, ha="right", va="center", fontsize=8,
        )  # fmt: skip
    return save_figure(fig, path)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--robot", action="append", help="robot description, repeatable (terresoro4, terresoro3)"
    )
    ap.add_argument("-o", "--out", default="sim-robots.png", help="figure file (sim-robots.png)")
    args = ap.parse_args(argv)
    try:
        robots = [load_robot(r) for r in (args.robot or ["terresoro4", "terresoro3"])]
    except RobotError as exc:
        print(f"robots_figure: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {draw_robots(robots, args.out)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
