"""The figure of the shipped worlds with surfaces (docs/simulator.md, "Worlds with surfaces"),
and the estimate of going across each patch against going around it.

    python docs/make_surface_worlds_figure.py [-o docs/surface-worlds.png]

Each world of ``worlds/make_surface_worlds.py`` drawn as every figure draws surfaces
(:mod:`common.surface_style`), with its start and goal. The estimate: the time of the
straight way and of the way around the patch (start, the patch's two near corners on one
side, goal) at each surface's best translation speed (the fastest translation gait of the
robot's library for that surface, metres per second): a rough guide to which plan wins,
not the planner's cost (which also pays for turns and knows every gait's direction).
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from common.figures import draw_goal, draw_pose, draw_world, new_figure, save_figure  # noqa: E402
from common.gaits import load_libraries  # noqa: E402
from common.surface_style import draw_surfaces  # noqa: E402
from common.world import load_world  # noqa: E402

LIBRARIES = {"terresoro3": "terresoro3", "terresoro4": "terresoro4_surfaces"}


def _worlds() -> dict:
    p = ROOT / "worlds/make_surface_worlds.py"
    spec = importlib.util.spec_from_file_location("make_surface_worlds", p)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.WORLDS


def best_speed(robot: str) -> dict[str, float]:
    """Each surface's fastest translation gait, m/s."""
    out = {}
    for lib in load_libraries(LIBRARIES[robot]):
        out[lib.surface] = max(
            math.hypot(g.mean[0], g.mean[1]) / g.period for g in lib.translations
        )
    return out


def _time(points, world, speed) -> float:
    """Seconds along the polyline ``points``, each piece at the speed of the map's surface
    under it (sampled every 5 mm)."""
    t = 0.0
    for a, b in zip(points, points[1:], strict=False):
        n = max(2, int(math.dist(a, b) / 0.005))
        xs, ys = np.linspace(a[0], b[0], n), np.linspace(a[1], b[1], n)
        names, idx = world.surface_index((xs[1:] + xs[:-1]) / 2, (ys[1:] + ys[:-1]) / 2, "map")
        v = np.array([speed[names[i]] for i in idx])
        t += float(np.sum(math.dist(a, b) / (n - 1) / v))
    return t


def across_or_around(name: str, robot: str) -> tuple[float, float]:
    """(seconds across, seconds around) of a patch world (module doc)."""
    w = load_world(name)
    speed = best_speed(robot)
    c = w.surfaces[0].corners()
    x0, x1, y1 = c[:, 0].min(), c[:, 0].max(), c[:, 1].max()
    start, goal = tuple(w.start[:2]), tuple(w.goal)
    around = [start, (x0, y1 + 1e-3), (x1, y1 + 1e-3), goal]
    return _time([start, goal], w, speed), _time(around, w, speed)


def draw(out: Path) -> Path:
    worlds = _worlds()
    names = list(worlds)
    cols = 3
    rows = math.ceil(len(names) / cols)
    fig = new_figure(15.0, 3.4 * rows, dpi=110)
    for k, name in enumerate(names):
        ax = fig.add_subplot(rows, cols, k + 1)
        w = load_world(name)
        draw_surfaces(ax, w)
        draw_world(ax, w)
        draw_pose(ax, w.start, color="#ff8c00", label="start")
        draw_goal(ax, w.goal, w.goal_radius, label="goal")
        ax.set_title(f"{name} ({worlds[name][0]})", fontsize="medium")
        ax.legend(loc="upper left", fontsize="x-small", framealpha=0.8)
    save_figure(fig, out)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--out", default=str(ROOT / "docs/surface-worlds.png"))
    args = ap.parse_args(argv)
    print(f"wrote {draw(Path(args.out))}")
    for name, spec in _worlds().items():
        if name.startswith("patch"):
            a, b = across_or_around(name, spec[0])
            print(
                f"{name:18s} across {a:6.0f} s, around {b:6.0f} s: "
                f"{'across' if a < b else 'around'} ({min(a, b) / max(a, b):.2f})"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
