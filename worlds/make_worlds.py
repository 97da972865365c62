"""Derive the shipped worlds (worlds/world1..4.toml) from the reference measurements.

    python worlds/make_worlds.py [--reference ../shared/data/reference]

Obstacles come from ``worlds.json`` (centres, half-sizes and angles in mm, converted to m).
Start and goal are not part of the reference data: they are chosen here (``SCENARIOS``) to
reproduce the paper's maneuvers and kept in this script so that a re-run gives the same files.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from common.world import MM_PER_PX, Obstacle, WorldMap  # noqa: E402

# name -> (description, start (x, y, theta), goal (x, y), goal radius), metres and radians.
# Chosen so that the lattice planner reproduces the paper's maneuvers (checked by
# tests/unit/test_planner.py::test_shipped_scenarios_reproduce_the_papers_maneuvers):
# world1 a zig over the top end of the first wall; world2 a zig-zag, under the first
# obstacle and over the second; world3 through the gap between the lower and the upper
# obstacle; world4 through the gap between two offset obstacles.
SCENARIOS = {
    "world1": ("zig around one obstacle", (0.20, 0.30, 0.0), (0.75, 0.30), 0.05),
    "world2": ("zig-zag between two obstacles", (0.20, 0.20, 0.0), (1.50, 0.80), 0.05),
    "world3": ("through the gap between two obstacles", (0.20, 0.60, 0.0), (0.95, 0.60), 0.05),
    "world4": (
        "through the gap between two offset obstacles",
        (0.20, 0.80, 0.0),
        (1.60, 0.40),
        0.05,
    ),
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reference", default=str(HERE.parent.parent / "shared/data/reference"))
    args = ap.parse_args()
    data = json.loads((Path(args.reference) / "worlds.json").read_text())
    for name, (desc, start, goal, radius) in SCENARIOS.items():
        w = data[name]
        px_w, px_h = w["image_size_px"]
        obstacles = [
            Obstacle(
                o["center_mm"][0] / 1000.0,
                o["center_mm"][1] / 1000.0,
                o["half_size_mm"][0] / 1000.0,
                o["half_size_mm"][1] / 1000.0,
                o["angle_rad"],
            )
            for o in w["obstacles"]
        ]
        world = WorldMap(
            name=name,
            width=px_w * MM_PER_PX / 1000.0,
            height=px_h * MM_PER_PX / 1000.0,
            obstacles=obstacles,
            start=start,
            goal=goal,
            goal_radius=radius,
            dilation=w["obstacle_dilation_mm"] / 1000.0,
            description=f"{desc} (obstacles from the reference {w['image']})",
        )
        out = HERE / f"{name}.toml"
        out.write_text(world.to_toml())
        print(f"wrote {out}: {len(obstacles)} obstacles")
    return 0


if __name__ == "__main__":
    sys.exit(main())
