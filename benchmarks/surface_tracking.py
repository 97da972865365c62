"""What identifying the surface costs the supervisor per gait cycle (issue 22).

    python benchmarks/surface_tracking.py [--repeat 5]

Two measurements, both on the tests' two-surface setup (``tests/support/surface_loop.py``:
the paper's library as ``mat`` and a slower ``carpet``, a 1 m floor with a carpet strip):

- one update as the supervisor makes it, :meth:`SurfaceTracker.observe` (the filter's
  update with the map's prior, the ``Surface`` message, and the event when it switches),
  timed inside a closed loop to the goal;
- whole closed loops to the goal with identification on and off (same seeds; the plans
  differ only where a switch re-plans): wall time per cycle and the ratio.

Best of ``--repeat`` runs. Target: identification adds well under 1 ms a cycle (a cycle
of the real robot lasts 1-2 s).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

import numpy as np  # noqa: E402
from support.surface_loop import (  # noqa: E402
    FloorRobot,
    SurfacePlannerStandIn,
    drive,
    surface_world,
    two_surface_libraries,
)

from agents.planner.supervisor import Supervisor  # noqa: E402
from agents.planner.surface_tracking import SurfaceTracker  # noqa: E402
from common.config import SupervisorSection  # noqa: E402

LIBS = two_surface_libraries()


def _loop(world, seed: int, identify: bool):
    planner = SurfacePlannerStandIn(world, LIBS)
    cfg = SupervisorSection(identify_surface=identify)
    sup = Supervisor(None, LIBS, supervisor_section=cfg, planner=planner)
    robot = FloorRobot(world, LIBS, np.random.default_rng(seed))
    t0 = time.perf_counter()
    log = drive(sup, robot)
    return time.perf_counter() - t0, len(robot.walked), sup, log


def observe_us(world, repeat: int) -> tuple[float, int]:
    """Best mean time (us) of the supervisor's calls to ``SurfaceTracker.observe`` over
    one closed loop, and how many there were."""
    best, calls = float("inf"), 0
    for _ in range(repeat):
        spent: list[float] = []
        observe = SurfaceTracker.observe

        def timed(self, *args, spent=spent, observe=observe):
            t0 = time.perf_counter()
            got = observe(self, *args)
            spent.append(time.perf_counter() - t0)
            return got

        SurfaceTracker.observe = timed
        try:
            _loop(world, 0, True)
        finally:
            SurfaceTracker.observe = observe
        best, calls = min(best, sum(spent) / len(spent)), len(spent)
    return best * 1e6, calls


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    world = surface_world(Path(tempfile.mkdtemp()), "both")
    us, n = observe_us(world, args.repeat)
    print(f"SurfaceTracker.observe: {us:8.1f} us per cycle (best of {args.repeat}, {n} cycles)")
    print(f"{'identification':<16} {'cycles':>7} {'wall ms':>9} {'ms/cycle':>9}")
    per = {}
    for identify in (False, True):
        best, cycles = float("inf"), 0
        for _ in range(args.repeat):
            wall, cycles, _, _ = _loop(world, 1, identify)
            best = min(best, wall)
        per[identify] = best / cycles * 1e3
        print(
            f"{'on' if identify else 'off':<16} {cycles:7d} {best * 1e3:9.1f} {per[identify]:9.3f}"
        )
    print(
        f"on / off: {per[True] / per[False]:.2f}x; identification adds "
        f"{(per[True] - per[False]) * 1e3:.0f} us a cycle (target well under 1000 us; "
        "the loops re-plan at switches, so this includes those plans)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
