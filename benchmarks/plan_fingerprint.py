"""A fingerprint of every plan the planner makes on the shipped worlds, to show that a
speed change leaves each plan exactly as it was (issue 25: "every plan stays exactly what
it is").

    python benchmarks/plan_fingerprint.py [--out FILE] [--check FILE]

Plans, in paper and risk mode, a first plan and a re-plan from its predicted pose a third
of the way along (and, on the surface worlds, the re-plan with ``here`` the floor's
surface), on:

- worlds 1-4 and narrow1-3 with one surface (the published library), two equal surfaces
  and the slow carpet (``benchmarks/plan_surfaces.py``'s patch);
- the three-limb surface worlds ``patch3_*``, ``strip3``, ``wrongmap3`` with
  ``gaits/terresoro3.toml`` (cross-surface lending active).

Each plan is hashed on its status, reason, search kind, expansions, steps, surfaces, step
starts, cost, and the bytes of its predicted poses and covariances. ``--out`` writes one
line per plan; ``--check`` compares against such a file and exits 1 naming every plan
that differs.
"""

from __future__ import annotations

import argparse
import hashlib
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from plan_surfaces import two_surfaces, with_patch  # noqa: E402

from agents.planner.planner import Planner  # noqa: E402
from common.config import PlannerSection  # noqa: E402
from common.gaits import load_libraries, load_library  # noqa: E402
from common.world import load_world  # noqa: E402


def digest(plan) -> str:
    h = hashlib.sha256()
    for part in (
        plan.status,
        plan.no_plan_reason,
        plan.search,
        plan.expansions,
        plan.steps,
        plan.surfaces,
        getattr(plan, "step_starts", None),
        repr(getattr(plan, "cost", None)),
        getattr(plan, "fallback", None),
    ):
        h.update(repr(part).encode())
    h.update(np.ascontiguousarray(plan.predicted, dtype=float).tobytes())
    if plan.ok and len(plan.steps):
        h.update(np.ascontiguousarray(plan.covariance, dtype=float).tobytes())
    return h.hexdigest()[:16]


def cases():
    pub = load_library("published")
    kinds = {"one": pub, "equal": two_surfaces(pub, 1.0), "slow": two_surfaces(pub, 0.6)}
    for name in ("world1", "world2", "world3", "world4", "narrow1", "narrow2", "narrow3"):
        base = load_world(name)
        for kind, lib in kinds.items():
            yield f"{name}/{kind}", (base if kind == "one" else with_patch(base)), lib, None
    libs3 = load_libraries("terresoro3")
    for name in ("patch3_carpet", "patch3_mat", "patch3_whiteboard", "strip3", "wrongmap3"):
        w = load_world(name)
        yield f"{name}/terresoro3", w, libs3, w.surface or None


def fingerprints():
    for mode in ("paper", "risk"):
        for label, world, lib, here in cases():
            p = Planner(world, lib, PlannerSection(mode=mode))
            first = p.plan(world.start, world.goal, world.goal_radius)
            yield f"{mode}/{label}/first", digest(first)
            if not first.ok:
                continue
            mid = tuple(first.predicted[len(first.predicted) // 3])
            yield f"{mode}/{label}/replan", digest(p.plan(mid, world.goal, world.goal_radius))
            if here is not None:
                again = p.plan(mid, world.goal, world.goal_radius, here=here)
                yield f"{mode}/{label}/here", digest(again)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path)
    ap.add_argument("--check", type=Path)
    args = ap.parse_args()
    lines = [f"{k} {v}" for k, v in fingerprints()]
    if args.out:
        args.out.write_text("\n".join(lines) + "\n")
    print(f"{len(lines)} plans fingerprinted")
    if args.check:
        want = dict(line.split() for line in args.check.read_text().splitlines() if line)
        got = dict(line.split() for line in lines)
        bad = [k for k in sorted(set(want) | set(got)) if want.get(k) != got.get(k)]
        for k in bad:
            print(f"DIFFERS {k}: {want.get(k)} -> {got.get(k)}")
        print("all plans identical" if not bad else f"{len(bad)} plans differ")
        return 1 if bad else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
