"""Make the shipped worlds with surfaces (issue 22): ``worlds/<name>.toml`` for each of
:data:`WORLDS`, on the reference floor (2.04 x 1.15 m), no obstacles.

    python worlds/make_surface_worlds.py [--check]

Per robot, three kinds (``docs/surfaces.md``, "Worlds"):

- **patch**: a patch of another surface across the short way to the goal, the straight line
  through its middle. Going around it costs 0.2-0.3 of its length in extra path; crossing
  it costs ``length x (v_floor / v_patch - 1)``. So the better plan depends on the surface
  pair: across when the patch is not much slower (``patch3_whiteboard``: 0.88 of the
  carpet's speed; ``patch4_lopsided``: its fastest gait as fast as on the default floor),
  around when it is (``patch3_mat``: 0.52; ``patch4_slippery``: 0.70). ``patch3_carpet``
  is the literal "carpet patch": for the three-limb robot the carpet is its fastest floor.
- **strip**: a strip across the whole floor between start and goal: it cannot be avoided,
  the robot crosses onto it and off it again.
- **wrongmap**: the map is wrong: over a band across the way the map says one surface
  (``layer = "map"``) where the floor is another (``layer = "floor"``, the same band): the
  planner plans with the map's, the robot walks on the floor's and has to find out. For the
  four-limb robot ``wrongmap4``'s floor is ``rough``, as far from the default as the real
  carpet is from the mat, and ``wrongmap4_subtle`` keeps the pair it had before (slippery
  under a map that says lopsided), which no detector can switch on within 5 cycles.

Sized for each robot's speed (the three-limb robot's own gaits move 0.9 cm a cycle on the
mat, 1.5 on the whiteboard, 1.7 on the carpet; the four-limb's published gaits 0.64 on the
default surface, 0.45 on the slippery one, but a closed loop averages 0.3-0.4 cm a cycle
with its turns and re-plans: world1 takes the four-limb robot ~330 cycles): the way is
0.6 m for the three-limb robot, 0.5 m for the four-limb, about 100-150 cycles. ``--check`` compares the files with what
this script makes (exit 1 when one differs).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from common.world import MM_PER_PX, WorldMap  # noqa: E402
from common.world_surfaces import region_from_table  # noqa: E402

WIDTH = 1920 * MM_PER_PX / 1000.0  # the reference floor, as world1..4
HEIGHT = 1080 * MM_PER_PX / 1000.0
MID = round(HEIGHT / 2, 3)


def _rect(surface: str, x0: float, y0: float, x1: float, y1: float, layer: str = "both"):
    t = {"surface": surface, "rect": [x0, y0, x1, y1]}
    if layer != "both":
        t["layer"] = layer
    return t


def _patch(x0: float, length: float, across: float, surface: str) -> dict:
    """A patch ``length`` m along the way (from x0) and ``across`` m across it, centred."""
    return _rect(surface, x0, MID - across / 2, x0 + length, MID + across / 2)


def _band(x0: float, x1: float, surface: str, layer: str = "both") -> dict:
    """A band across the whole floor from x0 to x1."""
    return _rect(surface, x0, 0.0, x1, HEIGHT, layer)


# name -> (robot, description, floor surface, regions, start (x, y, theta), goal (x, y))
WORLDS: dict[str, tuple] = {
    "patch3_carpet": (
        "terresoro3",
        "a carpet patch across the short way to the goal on the black mat (for the three-limb "
        "robot the carpet is the fast floor: across)",
        "black_mat",
        [_patch(0.875, 0.25, 0.25, "carpet")],
        (0.70, MID, 0.0),
        (1.30, MID),
    ),
    "patch3_mat": (
        "terresoro3",
        "a black-mat patch across the short way on the carpet (about half the carpet's speed: "
        "around)",
        "carpet",
        [_patch(0.875, 0.25, 0.25, "black_mat")],
        (0.70, MID, 0.0),
        (1.30, MID),
    ),
    "patch3_whiteboard": (
        "terresoro3",
        "a whiteboard patch across the short way on the carpet (a little slower than the "
        "carpet: across)",
        "carpet",
        [_patch(0.875, 0.25, 0.25, "whiteboard")],
        (0.70, MID, 0.0),
        (1.30, MID),
    ),
    "strip3": (
        "terresoro3",
        "a strip of whiteboard across the black mat, to cross",
        "black_mat",
        [_band(0.90, 1.10, "whiteboard")],
        (0.70, MID, 0.0),
        (1.30, MID),
    ),
    "wrongmap3": (
        "terresoro3",
        "the map is wrong: over a band across the way it says whiteboard where the floor is carpet",
        "black_mat",
        [_band(0.875, 1.125, "whiteboard", "map"), _band(0.875, 1.125, "carpet", "floor")],
        (0.70, MID, 0.0),
        (1.30, MID),
    ),
    "patch4_slippery": (
        "terresoro4",
        "a slippery patch across the short way to the goal (0.7 of the default surface's "
        "speed: around)",
        "default",
        [_patch(0.90, 0.20, 0.16, "slippery")],
        (0.75, MID, 0.0),
        (1.25, MID),
    ),
    "patch4_lopsided": (
        "terresoro4",
        "a lopsided patch across the short way to the goal (its fastest gait as fast as on "
        "the default surface: across)",
        "default",
        [_patch(0.90, 0.20, 0.16, "lopsided")],
        (0.75, MID, 0.0),
        (1.25, MID),
    ),
    "strip4": (
        "terresoro4",
        "a strip of the slippery surface across the default one, to cross",
        "default",
        [_band(0.925, 1.075, "slippery")],
        (0.75, MID, 0.0),
        (1.25, MID),
    ),
    "wrongmap4": (
        "terresoro4",
        "the map is wrong: over a band across the way it says lopsided where the floor is rough",
        "default",
        [_band(0.90, 1.10, "lopsided", "map"), _band(0.90, 1.10, "rough", "floor")],
        (0.75, MID, 0.0),
        (1.25, MID),
    ),
    "wrongmap4_subtle": (
        "terresoro4",
        "the map is wrong: over a band across the way it says lopsided where the floor is "
        "slippery (a pair too alike for any detector to switch within 5 cycles: "
        "docs/surface-eval-bound.py)",
        "default",
        [_band(0.90, 1.10, "lopsided", "map"), _band(0.90, 1.10, "slippery", "floor")],
        (0.75, MID, 0.0),
        (1.25, MID),
    ),
}


def world(name: str) -> WorldMap:
    """The world ``name`` of :data:`WORLDS`."""
    robot, desc, floor, regions, start, goal = WORLDS[name]
    return WorldMap(
        name=name,
        width=WIDTH,
        height=HEIGHT,
        start=start,
        goal=goal,
        goal_radius=0.05,
        description=f"{desc} (robot {robot}; worlds/make_surface_worlds.py)",
        surface=floor,
        surfaces=[region_from_table(t, f"{name}, region #{k + 1}") for k, t in enumerate(regions)],
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare, write nothing")
    args = ap.parse_args(argv)
    stale = []
    for name in WORLDS:
        text = world(name).to_toml()
        out = HERE / f"{name}.toml"
        if args.check:
            if not out.is_file() or out.read_text() != text:
                stale.append(out.name)
            continue
        out.write_text(text)
        print(f"wrote {out}")
    if args.check:
        print("stale: " + ", ".join(stale) if stale else "the surface worlds are up to date")
    return 1 if stale else 0


if __name__ == "__main__":
    sys.exit(main())
