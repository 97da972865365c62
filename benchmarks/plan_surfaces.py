"""Plan time on a floor of two surfaces beside the same world with one, in the same run.

    python benchmarks/plan_surfaces.py [--repeat 15] [--mode paper|risk]

For each shipped world 1-4 (start and goal from the world file) three planners, timed in
turn so that all see the same load:

- ``one``: the world as shipped, the published library (today's planner);
- ``equal``: the same world with a carpet patch over its middle third ([[surface_region]]
  x 35-65 %, y 25-75 % of the floor) and one library per surface, the carpet's a copy of
  the published one: the same plan, so the difference is what the per-surface machinery
  costs (the surface raster, a lattice table per surface, the lookup per expansion);
- ``slow``: the same patch with the carpet's translations at 0.6 of the published speed
  (synthetic): the cost-to-go is weighted by slowness and the plan differs.

The ``slow`` plan is another plan (another path, often more expansions), so its ratio is
also the price of the longer search; ``equal`` isolates the machinery. Below each world the
re-plans' time per expansion, and the ratio of their expansions, split the two.

Full plan = ``Planner.set_world`` (cost map, surface raster, caches emptied) + one plan;
re-plan = a plan with the cost-to-go cached from the plan's own predicted pose a third of
the way along. Medians over ``--repeat`` runs and the ratio to ``one``. Target (issue 25):
with surfaces within 1.5x of one surface.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from agents.planner.planner import Planner  # noqa: E402
from common.config import PlannerSection  # noqa: E402
from common.gaits import GaitLibraries, GaitLibrary, load_library  # noqa: E402
from common.world import load_world  # noqa: E402
from common.world_surfaces import region_from_table  # noqa: E402

TARGET = 1.5  # with surfaces / one surface
KINDS = ("one", "equal", "slow")


def surface_library(lib: GaitLibrary, surface: str, speed: float) -> GaitLibrary:
    """``lib`` as ``surface``'s library, translations ``speed`` times as far per cycle."""
    gaits = {}
    for g in lib:
        if g.role == "translation" and speed != 1.0:
            m = g.mean.copy()
            m[:2] *= speed
            g = dataclasses.replace(g, mean=m)
        gaits[g.name] = g
    return GaitLibrary(surface, gaits, robot=lib.robot, surface=surface)


def two_surfaces(lib: GaitLibrary, carpet_speed: float) -> GaitLibraries:
    out = GaitLibraries(robot=lib.robot)
    out.add(surface_library(lib, "mat", 1.0))
    out.add(surface_library(lib, "carpet", carpet_speed))
    return out


def with_patch(w):
    rect = [0.35 * w.width, 0.25 * w.height, 0.65 * w.width, 0.75 * w.height]
    region = region_from_table({"surface": "carpet", "rect": rect}, "benchmark patch")
    return dataclasses.replace(w, surface="mat", surfaces=[region])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--mode", choices=("paper", "risk"), default="paper")
    ap.add_argument("--cpu", action="store_true", help="CPU time of this process, not wall")
    args = ap.parse_args()
    clock = time.process_time if args.cpu else time.perf_counter
    lib = load_library("published")
    section = PlannerSection(mode=args.mode)
    libraries = {"one": lib, "equal": two_surfaces(lib, 1.0), "slow": two_surfaces(lib, 0.6)}
    what = "CPU time" if args.cpu else "wall clock"
    print(f"{args.mode} mode, 5 mm cells, median of {args.repeat} runs ({what}), the three in turn")
    print(
        f"{'world':<8} {'one full':>9} {'equal':>7} {'x':>5} {'slow':>7} {'x':>5}   "
        f"{'one re':>7} {'equal':>7} {'x':>5} {'slow':>7} {'x':>5}   slow plan"
    )
    worst = 0.0
    for name in ("world1", "world2", "world3", "world4"):
        base = load_world(name)
        worlds = {"one": base, "equal": with_patch(base), "slow": with_patch(base)}
        fresh = {k: Planner(worlds[k], libraries[k], section) for k in KINDS}
        warm = {k: Planner(worlds[k], libraries[k], section) for k in KINDS}
        plans = {k: warm[k].plan(base.start, base.goal, base.goal_radius) for k in KINDS}
        if not all(p.ok for p in plans.values()):
            print(f"{name}: no plan for {[k for k, p in plans.items() if not p.ok]}")
            return 1
        mids = {k: tuple(p.predicted[len(p.predicted) // 3]) for k, p in plans.items()}
        again = {k: warm[k].plan(mids[k], base.goal, base.goal_radius) for k in KINDS}
        full: dict[str, list[float]] = {k: [] for k in KINDS}
        replan: dict[str, list[float]] = {k: [] for k in KINDS}
        for _ in range(args.repeat):
            for k in KINDS:
                t0 = clock()
                fresh[k].set_world(worlds[k])
                fresh[k].plan(base.start, base.goal, base.goal_radius)
                full[k].append(clock() - t0)
                t0 = clock()
                warm[k].plan(mids[k], base.goal, base.goal_radius, "error_threshold")
                replan[k].append(clock() - t0)
        f = {k: statistics.median(v) for k, v in full.items()}
        r = {k: statistics.median(v) for k, v in replan.items()}
        ratios = [f["equal"] / f["one"], f["slow"] / f["one"]]
        ratios += [r["equal"] / r["one"], r["slow"] / r["one"]]
        worst = max(worst, *ratios)
        slow = plans["slow"]
        on_carpet = sum(
            n for (_, n), s in zip(slow.steps, slow.surfaces, strict=True) if s == "carpet"
        )
        print(
            f"{name:<8} {f['one'] * 1e3:>9.1f} {f['equal'] * 1e3:>7.1f} {ratios[0]:>5.2f} "
            f"{f['slow'] * 1e3:>7.1f} {ratios[1]:>5.2f}   {r['one'] * 1e3:>7.2f} "
            f"{r['equal'] * 1e3:>7.2f} {ratios[2]:>5.2f} {r['slow'] * 1e3:>7.2f} {ratios[3]:>5.2f}"
            f"   {slow.cycles} cycles ({plans['one'].cycles} one), {on_carpet} from the carpet,"
            f" {slow.search}, {slow.expansions} expansions ({plans['one'].expansions} one);"
            f" re-plan {again['slow'].search}, {again['slow'].expansions} expansions"
            f" ({again['one'].search}, {again['one'].expansions} one)"
        )
        # A longer search is more work: the time per expansion tells the machinery's part.
        per = {k: r[k] / max(1, again[k].expansions) * 1e6 for k in KINDS}
        print(
            f"{'':<8} re-plan per expansion: one {per['one']:.0f} us, equal {per['equal']:.0f}"
            f" us ({per['equal'] / per['one']:.2f}x), slow {per['slow']:.0f} us"
            f" ({per['slow'] / per['one']:.2f}x); expansions slow / one"
            f" {again['slow'].expansions / max(1, again['one'].expansions):.2f}x"
        )
    print(
        f"worst ratio with surfaces / one surface {worst:.2f} (target {TARGET:g}x: "
        f"{'met' if worst <= TARGET else 'MISSED'})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
