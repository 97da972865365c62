"""Plan time on worlds 1-4 at 5 mm cells, beside one distance transform of the same grid.

    python benchmarks/plan.py [--repeat 15] [--resolution 0.005]

For each shipped world (start and goal from the world file):
- full plan: ``Planner.set_world`` (rasterize + cost map, cost-to-go cache emptied) and one
  plan (cost-to-go wavefront + lattice search); the lattice's candidate table depends on the
  gait library only and is built once;
- re-plan: a plan with the cost-to-go cached (same world and goal), from the plan's own
  predicted pose a third of the way along (what the supervisor does after drifting);
- floor: one ``scipy.ndimage.distance_transform_edt`` of the world's occupancy grid.
Medians over ``--repeat`` runs (the fastest run too: the machine may be shared), and their
ratio to the floor. Targets (on the medians): full <= 50 ms, re-plan <= 10 ms; then
(issue 25) full <= 25 ms, re-plan <= 5 ms, about 10x the floor.

Then risk mode beside paper mode on the same worlds and the narrow-passage worlds (planned
with their own 25 mm clearance, as ``terresoro eval`` does), the two modes timed in turn so
that both see the same load: full plan and re-plan medians and their ratio, risk / paper.
Target: within 1.5x (issue 25; 2x before).

``--cpu`` times with the process's CPU time instead of the wall clock: on a machine shared
with other jobs the wall clock also counts the time this process waited for a core.

The cost-to-go's Dijkstra is the compiled one (:mod:`agents.planner.grid_dijkstra`) where
it is available, which the first line says; ``--scipy`` times SciPy's instead (the same
plans). ``--profile`` then prints where one full plan's and one re-plan's time goes, per
world: cost map, cost-to-go, search (medians), and the functions cProfile finds costliest
over ``--repeat`` plans of ``--profile-world``.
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

import cProfile  # noqa: E402
import io  # noqa: E402
import os  # noqa: E402
import pstats  # noqa: E402

from scipy import ndimage  # noqa: E402

from agents.planner.planner import Planner  # noqa: E402
from common.config import Config, PlannerSection  # noqa: E402
from common.gaits import load_library  # noqa: E402
from common.world import load_world  # noqa: E402

FULL_TARGET = 0.050
REPLAN_TARGET = 0.010
FULL_GOAL, REPLAN_GOAL = 0.025, 0.005  # issue 25: within ~10x of the EDT floor
RISK_TARGET = 1.5  # risk mode / paper mode
CLOCK = [time.perf_counter]  # --cpu: time.process_time


BEST: list[float] = []  # the fastest run of each measurement, printed beside the medians


def median_time(fn, repeat: int) -> float:
    times = []
    clock = CLOCK[0]
    for _ in range(repeat):
        t0 = clock()
        fn()
        times.append(clock() - t0)
    BEST.append(min(times))
    return statistics.median(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--resolution", type=float, default=0.005)
    ap.add_argument("--cpu", action="store_true", help="CPU time of this process, not wall")
    ap.add_argument(
        "--paper-only",
        action="store_true",
        help="skip risk mode (to time a checkout from before it: copy this file there)",
    )
    ap.add_argument("--scipy", action="store_true", help="SciPy's Dijkstra, not the compiled")
    ap.add_argument("--profile", action="store_true", help="where the time goes (see above)")
    ap.add_argument("--profile-world", default="world1")
    args = ap.parse_args()
    if args.cpu:
        CLOCK[0] = time.process_time
    if args.scipy:
        os.environ["TERRESORO_NO_CC"] = "1"
    print(dijkstra_line())
    lib = load_library("published")
    section = PlannerSection(resolution=args.resolution)
    clock = "CPU time" if args.cpu else "wall clock"
    print(f"cells {args.resolution * 1000:g} mm, median of {args.repeat} runs ({clock})")
    print(
        f"{'world':<8} {'grid':>9} {'search':>10} {'floor ms':>9} {'full ms':>8} {'x floor':>8}"
        f" {'replan ms':>9} {'x floor':>8}   (fastest run: full, replan ms)"
    )
    worst_full = worst_replan = 0.0
    for name in ("world1", "world2", "world3", "world4"):
        w = load_world(name)
        grid = w.rasterize(args.resolution).occupied
        floor = median_time(lambda g=grid: ndimage.distance_transform_edt(~g), args.repeat)

        fresh = Planner(w, lib, section)

        def full(w=w, p=fresh):
            p.set_world(w)  # new cost map, empty cost-to-go cache (primitives are per library)
            return p.plan(w.start, w.goal, w.goal_radius)

        t_full = median_time(full, args.repeat)
        p = Planner(w, lib, section)
        plan = p.plan(w.start, w.goal, w.goal_radius)
        if not plan.ok:
            print(f"{name}: no plan: {plan.no_plan_reason}")
            return 1
        mid = tuple(plan.predicted[len(plan.predicted) // 3])
        t_replan = median_time(
            lambda p=p, w=w, mid=mid: p.plan(mid, w.goal, w.goal_radius, "error_threshold"),
            args.repeat,
        )
        worst_full = max(worst_full, t_full)
        worst_replan = max(worst_replan, t_replan)
        h, wd = grid.shape
        print(
            f"{name:<8} {wd:>4}x{h:<4} {plan.search:>10} {floor * 1e3:>9.2f} {t_full * 1e3:>8.1f}"
            f" {t_full / floor:>8.1f} {t_replan * 1e3:>9.2f} {t_replan / floor:>8.1f}"
            f"   ({BEST[-2] * 1e3:.1f}, {BEST[-1] * 1e3:.2f})"
        )
    print(
        f"worst full plan {worst_full * 1e3:.1f} ms (target {FULL_TARGET * 1e3:.0f}: "
        f"{'met' if worst_full <= FULL_TARGET else 'MISSED'}), worst re-plan "
        f"{worst_replan * 1e3:.2f} ms (target {REPLAN_TARGET * 1e3:.0f}: "
        f"{'met' if worst_replan <= REPLAN_TARGET else 'MISSED'}); issue 25's full <= "
        f"{FULL_GOAL * 1e3:.0f} ms: {'met' if worst_full <= FULL_GOAL else 'missed'}, re-plan <= "
        f"{REPLAN_GOAL * 1e3:.0f} ms: {'met' if worst_replan <= REPLAN_GOAL else 'missed'}"
    )
    if args.profile:
        profile(lib, section, args)
    return 0 if args.paper_only else risk_beside_paper(lib, args)


def dijkstra_line() -> str:
    try:
        from agents.planner import grid_dijkstra
    except ImportError:  # a checkout from before it
        return "cost-to-go: SciPy's csgraph Dijkstra"
    if grid_dijkstra.available():
        return "cost-to-go: the compiled Dijkstra (agents/planner/grid_dijkstra.c)"
    return f"cost-to-go: SciPy's csgraph Dijkstra ({grid_dijkstra.why_not()})"


def stages(p: Planner, w, repeat: int) -> tuple[float, float, float]:
    """Medians of one full plan's stages: the cost map (``set_world``), the cost-to-go of
    the goal, the search with it cached."""
    clock = CLOCK[0]
    out: list[list[float]] = [[], [], []]
    for _ in range(repeat):
        t0 = clock()
        p.set_world(w)
        t1 = clock()
        p.cost_to_go(w.goal[:2])
        t2 = clock()
        p.plan(w.start, w.goal, w.goal_radius)
        t3 = clock()
        for i, v in enumerate((t1 - t0, t2 - t1, t3 - t2)):
            out[i].append(v)
    return tuple(statistics.median(v) for v in out)


def profile(lib, section, args) -> None:
    """Where the time goes: stages per world, then cProfile's costliest functions."""
    print("\nwhere a full plan's time goes, medians (ms): cost map | cost-to-go | search")
    for name in ("world1", "world2", "world3", "world4"):
        w = load_world(name)
        p = Planner(w, lib, section)
        cm, cgo, search = stages(p, w, args.repeat)
        plan = p.plan(w.start, w.goal, w.goal_radius)
        per = search / max(1, plan.expansions) * 1e6
        print(
            f"{name:<8} {cm * 1e3:8.2f} | {cgo * 1e3:8.2f} | {search * 1e3:8.2f}"
            f"  ({plan.search}, {plan.expansions} expansions, {per:.0f} us each)"
        )
    w = load_world(args.profile_world)
    p = Planner(w, lib, section)
    plan = p.plan(w.start, w.goal, w.goal_radius)
    mid = tuple(plan.predicted[len(plan.predicted) // 3])
    for what, fn in (
        ("full plans", lambda: (p.set_world(w), p.plan(w.start, w.goal, w.goal_radius))),
        ("re-plans", lambda: p.plan(mid, w.goal, w.goal_radius, "error_threshold")),
    ):
        prof = cProfile.Profile()
        prof.enable()
        for _ in range(args.repeat):
            fn()
        prof.disable()
        out = io.StringIO()
        pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(12)
        body = out.getvalue()
        print(f"\ncProfile, {args.repeat} {what} of {args.profile_world} (by own time):")
        print(body[body.index("   ncalls") :].rstrip())


def risk_beside_paper(lib, args) -> int:
    """Full plan and re-plan, risk mode against paper mode (see the module doc)."""
    from agents.evaluation.evaluate import world_clearance
    from agents.planner.lattice import MODES

    print(f"\nrisk mode beside paper mode, median of {args.repeat} runs each, modes in turn")
    print(
        f"{'world':<8} {'paper full':>10} {'risk full':>10} {'x':>5} {'paper re':>9} "
        f"{'risk re':>8} {'x':>5}  risk plan"
    )
    worst = 0.0
    names = ("world1", "world2", "world3", "world4", "narrow1", "narrow2", "narrow3")
    for name in names:
        w = load_world(name)
        base = world_clearance(Config(), w).planner
        base.resolution = args.resolution
        planners = {m: Planner(w, lib, dataclasses.replace(base, mode=m)) for m in MODES}
        plans = {m: p.plan(w.start, w.goal, w.goal_radius) for m, p in planners.items()}
        if not all(p.ok for p in plans.values()):
            print(f"{name}: no plan in some mode")
            return 1
        mids = {m: tuple(p.predicted[len(p.predicted) // 3]) for m, p in plans.items()}
        full: dict[str, list[float]] = {m: [] for m in MODES}
        replan: dict[str, list[float]] = {m: [] for m in MODES}
        fresh = {m: Planner(w, lib, dataclasses.replace(base, mode=m)) for m in MODES}
        clock = CLOCK[0]
        for _ in range(args.repeat):
            for m in MODES:
                t0 = clock()
                fresh[m].set_world(w)
                fresh[m].plan(w.start, w.goal, w.goal_radius)
                full[m].append(clock() - t0)
                t0 = clock()
                planners[m].plan(mids[m], w.goal, w.goal_radius, "error_threshold")
                replan[m].append(clock() - t0)
        f = {m: statistics.median(v) for m, v in full.items()}
        r = {m: statistics.median(v) for m, v in replan.items()}
        rf, rr = f["risk"] / f["paper"], r["risk"] / r["paper"]
        worst = max(worst, rf, rr)
        pr = plans["risk"]
        print(
            f"{name:<8} {f['paper'] * 1e3:>10.1f} {f['risk'] * 1e3:>10.1f} {rf:>5.2f} "
            f"{r['paper'] * 1e3:>9.2f} {r['risk'] * 1e3:>8.2f} {rr:>5.2f}  "
            f"{pr.cycles} cycles ({plans['paper'].cycles} paper), {pr.search}"
        )
    print(
        f"worst ratio risk / paper {worst:.2f} (target {RISK_TARGET:g}x: "
        f"{'met' if worst <= RISK_TARGET else 'MISSED'})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
