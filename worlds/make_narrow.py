"""Write the narrow-passage worlds (worlds/narrow1..3.toml) for ``terresoro eval``.

    python worlds/make_narrow.py

A wall 30 mm thick across the floor at x = 1.0 m with one gap centred on the line from the
start to the goal. Gaps are in robot widths: the simulated body is a disc of 20 mm radius,
40 mm wide. Each world plans with a 25 mm clearance (its ``dilation``, which ``terresoro
eval`` uses as the planner's clearance): the default 50 mm would close every gap under
100 mm. ``narrow3``'s wall leaves a 300 mm way round at the top as well, so a planner may
choose between the 1.5-width gap and a detour.
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from common.world import Obstacle, WorldMap  # noqa: E402

WIDTH, HEIGHT = 2.0412288, 1.1481912  # the shipped worlds' floor
ROBOT_WIDTH = 0.040  # m, the sim body's disc
WALL_X, WALL_HALF_W = 1.0, 0.015
GAP_Y = 0.57
DILATION = 0.025  # m

# name -> (gap in robot widths, top of the wall (m; the floor's height: no way round))
NARROW = {"narrow1": (3.0, HEIGHT), "narrow2": (2.25, HEIGHT), "narrow3": (1.5, 0.85)}


def narrow_world(name: str, widths: float, top: float) -> WorldMap:
    gap = widths * ROBOT_WIDTH
    below = GAP_Y - gap / 2
    above = GAP_Y + gap / 2
    obstacles = [
        Obstacle(WALL_X, below / 2, WALL_HALF_W, below / 2),
        Obstacle(WALL_X, (above + top) / 2, WALL_HALF_W, (top - above) / 2),
    ]
    way_round = "; a 300 mm way round at the top" if top < HEIGHT else ""
    return WorldMap(
        name,
        WIDTH,
        HEIGHT,
        obstacles=obstacles,
        start=(0.55, GAP_Y, 0.0),
        goal=(1.45, GAP_Y),
        goal_radius=0.05,
        dilation=DILATION,
        description=f"a wall with a {gap * 1000:.0f} mm gap ({widths:g} robot widths)" + way_round,
    )


def main() -> int:
    for name, (widths, top) in NARROW.items():
        w = narrow_world(name, widths, top)
        w.save(HERE / f"{name}.toml")
        print(f"wrote {HERE / (name + '.toml')}: {w.description}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
