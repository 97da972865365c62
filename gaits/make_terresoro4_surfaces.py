"""The four-limb robot's gait libraries per **synthetic** surface:
``gaits/terresoro4_surfaces.toml``, one ``[[library]]`` per surface.

    python gaits/make_terresoro4_surfaces.py [--out FILE] [--check]

The paper's robot was measured on one floor only, so its surfaces here are made up
(:data:`agents.sim.floor.SYNTHETIC_SURFACES`): ``default`` (the simulator's default model),
``slippery``, ``lopsided`` and ``rough`` (the variants of ``agents/sim/variants.py``; a new
surface goes last, so the others' seeds and entries stay as they were). For each one the
published gaits (``gaits/published.toml``: the same names, states and roles) are
characterized on that surface's motion model as ``terresoro gaits characterize`` measures
a gait (paper, Sec. "Gait Library"): each run for ``CYCLES`` cycles on the simulated body
(noise 1, seeded, no obstacles), the motion of every cycle in the body frame of its start,
their mean and covariance (ddof 1), the period ``len(states) x 0.45 s``. The default
``published`` library and everything that uses it are untouched; a planner given this file
plans with each surface's gaits. ``--check`` compares instead of writing (exit 1 when the
shipped file is not what this script makes).

The file's ``[identification]`` table (:data:`IDENTIFICATION`) states what is true of its
source for the surface filter: the simulator's surfaces do not drift (a variant's means are
the same at every cycle of a run), so ``drift_std`` is 0, and a library mean is off only by
its characterization's error, ``model_std``: the largest standard error of a mean over
``CYCLES`` cycles here (``sqrt(Sigma_ii / 120)``: 0.25 mm in dx, dy on ``rough``, 2.0 mrad
in the heading on ``slippery``). Without the table the filter would take the drift it
measured on the real three-limb runs, which caps what a cycle can tell these surfaces apart
by (docs/surfaces.md, "Decision: the drift prior belongs to the library").
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from agents.gaits.characterize import measured_gait  # noqa: E402
from agents.sim.body import Body, BodyKnobs  # noqa: E402
from agents.sim.floor import SYNTHETIC_SURFACES, surface_model  # noqa: E402
from common import se2  # noqa: E402
from common.gaits import GaitLibraries, GaitLibrary, load_library  # noqa: E402
from common.robot import load_robot  # noqa: E402

OUT = ROOT / "gaits/terresoro4_surfaces.toml"
CYCLES = 120  # as the paper characterizes a gait
SEED = 2204  # one seed per surface and gait is derived from it
# the drift prior of the synthetic surfaces (module docstring): no drift, the mean's error
IDENTIFICATION = {
    "drift_std": (0.0, 0.0, 0.0),
    "model_std": (0.00025, 0.00025, 0.002),
    "model_cycles": 0.0,
}


def characterized(surface: str, robot, base: GaitLibrary) -> GaitLibrary:
    """``base``'s gaits measured on ``surface``'s model."""
    model = surface_model(robot, surface)
    gaits = {}
    for k, g in enumerate(base):
        knobs = BodyKnobs(seed=SEED + 100 * list(SYNTHETIC_SURFACES).index(surface) + k)
        body = Body(model, None, (0.0, 0.0, 0.0), state=g.states[-1], knobs=knobs)
        poses = [body.pose.copy()]
        for _ in range(CYCLES):
            body.run_states(g.states)
            poses.append(body.pose.copy())
        motions = np.array([se2.between(a, b) for a, b in zip(poses, poses[1:], strict=False)])
        note = (
            f"characterized on the simulator's synthetic surface {surface!r} "
            f"(model {model.name!r}), {CYCLES} cycles, seed {knobs.seed}"
        )
        gaits[g.name] = measured_gait(g, motions, len(g.states) * robot.transition_time, note)
    return GaitLibrary(
        name=f"terresoro4_{surface}",
        gaits=gaits,
        description=(
            f"the published gaits characterized on the synthetic surface {surface!r} "
            f"(agents/sim/floor.py; made by gaits/make_terresoro4_surfaces.py)"
        ),
        surface=surface,
    )


def libraries() -> GaitLibraries:
    """Every synthetic surface's library, in :data:`SYNTHETIC_SURFACES`' order."""
    robot = load_robot()
    base = load_library("published")
    out = GaitLibraries(
        robot=robot.name,
        description=(
            "The four-limb TerreSoRo's published gaits characterized on each synthetic "
            "surface of the simulator (default, slippery, lopsided, rough: not measured on a "
            "real floor). The simulator's surfaces do not drift within a run: "
            "[identification] says so (drift_std 0; model_std the characterization's error). "
            "Regenerate: python gaits/make_terresoro4_surfaces.py"
        ),
        identification=dict(IDENTIFICATION),
    )
    for s in SYNTHETIC_SURFACES:
        out.add(characterized(s, robot, base), f"surface {s}")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(OUT))
    ap.add_argument("--check", action="store_true", help="compare with --out, write nothing")
    args = ap.parse_args(argv)
    libs = libraries()
    if args.check:
        with tempfile.TemporaryDirectory() as d:
            made = libs.save(Path(d) / "made.toml").read_text()
        same = Path(args.out).is_file() and Path(args.out).read_text() == made
        print(f"{args.out}: {'up to date' if same else 'differs from what this script makes'}")
        return 0 if same else 1
    libs.save(args.out)
    for lib in libs:
        speeds = ", ".join(
            f"{g.name} {100 * float(np.hypot(g.mean[0], g.mean[1])):.2f} cm" for g in lib
        )
        print(f"{lib.surface}: {speeds} a cycle")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
