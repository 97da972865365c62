"""Derive the simulator's default motion model from the reference trials and a gait library.

    python -m agents.sim.derive_model [--primitives PATH] [--library published]
                                      [--keep-trial-3] [--out FILE]

1. Edge weights (paper, Eq. "ArcWeight"): for each of the 240 primitives ``i -> j``, mu_e is
   the mean over the Euler-tour trials of ``motion_primitives.npz`` and Sigma_e their sample
   covariance (ddof = 1) plus a small ridge so that it is positive definite. The file is in
   cm and image axes (y down); :func:`common.primitives.load_reference_npz` converts it to
   metres and the world frame's y up. Trial 3 is left out: the reference README says its run
   skipped two transitions and every later edge is shifted by two.
2. Consistency with the gait library: the README warns that composing the mean primitives
   of G does not reproduce G's published row (other day, other tether). For every gait of
   the library, the edges its cycle traverses (as the firmware runs it: the edge into the
   first state, then each following edge) get one common right correction ``exp(c)``,
   ``mu_e' = mu_e * exp(c)``, with ``c`` in se(2) solved so that the product of the corrected
   edge means equals the gait's published per-cycle motion exactly. Their covariances are
   replaced by ``Sigma_gait / k`` (k edges), so that a cycle's spread is the library's.
   A primitive used by two gaits cannot satisfy both: that is an error.
3. Every other primitive (the transitions between gaits, for instance) keeps the trials'
   mean and covariance.

Any number of states: :func:`derive` takes a table of N_s = 2^N states (the three-limb
robot's 56 primitives as well as the four-limb robot's 240) and a library of that robot
(or an empty one: step 1 only). A robot's per-surface table learned from its tours
(``models/<robot>_<surface>.json``, the primitives format) is a motion model as it is:
:func:`agents.sim.model.load_model` makes it by step 1 (:func:`agents.sim.model.
model_from_primitives`). (Before the axes were converted, the rotation corrections were all
   +0.03..0.05 rad per primitive and were applied to every primitive as a bias; in y up
   they are -0.01..+0.01 rad and no bias is applied.)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from agents.sim.model import MODELS_DIR, MotionModel, primitive_edge
from common import se2
from common.gaits import GaitLibrary, load_library
from common.primitives import Primitives, PrimitivesError, load_primitives
from common.robot import RobotError, load_robot

__all__ = ["derive", "cycle_edges", "compose_edges", "correction_table", "DEFAULT_PRIMITIVES"]

DEFAULT_PRIMITIVES = (
    Path(__file__).resolve().parents[3] / "shared/data/reference/motion_primitives.npz"
)
DAMAGED_TRIALS = (2,)  # 0-based: the reference README's "trial 3" skipped two transitions
RIDGE = np.diag([1e-8, 1e-8, 1e-6])  # (0.1 mm)^2, (0.1 mm)^2, (1 mrad)^2


def cycle_edges(states) -> list[tuple[int, int]]:
    """The primitives one cycle of a gait traverses, in the order the firmware runs them."""
    s = [int(v) for v in states]
    return [(s[k - 1], s[k]) for k in range(len(s))]


def compose_edges(means) -> np.ndarray:
    """Product mu_1 * mu_2 * ... of body-frame motions (SE(2) composition)."""
    g = se2.identity()
    for m in means:
        g = se2.compose(g, m)
    return g


def _correction(means: list[np.ndarray], target: np.ndarray) -> np.ndarray:
    def residual(c):
        g = compose_edges([se2.compose(m, se2.exp(c)) for m in means])
        r = se2.log(se2.between(target, g))
        return r * np.array([100.0, 100.0, 1.0])  # cm and rad weigh alike

    k = len(means)
    guess = se2.log(se2.between(compose_edges(means), target)) / k
    sol = least_squares(residual, guess, xtol=1e-14, ftol=1e-14, gtol=1e-14)
    return sol.x


def derive(
    primitives: Primitives,
    library: GaitLibrary,
    name: str = "default",
    body_radius: float = 0.02,
    transition_time: float = 0.45,
) -> MotionModel:
    """The motion model of the module doc from a primitives table of N_s states (SI units,
    y up); ``transition_time`` is the robot's (the body moves 0.40/0.45 of it)."""
    if not isinstance(primitives, Primitives):
        raise ValueError(f"primitives must be a Primitives table, got {type(primitives).__name__}")
    s = primitives.n_states
    if np.any(primitives.n < 2):
        e = primitive_edge(int(np.flatnonzero(primitives.n < 2)[0]) + 1, s)
        raise ValueError(f"primitive {e[0]} -> {e[1]} has fewer than 2 samples: no covariance")
    used = ", ".join(t["source"] for t in primitives.trials if t.get("used", True)) or "trials"
    mean = np.zeros((s, s, 3))
    cov = np.zeros((s, s, 3, 3))
    for label in range(1, primitives.n_edges + 1):
        i, j = primitive_edge(label, s)
        mean[i - 1, j - 1] = primitives.mean[label - 1]
        cov[i - 1, j - 1] = primitives.cov[label - 1] + RIDGE
    corrections: dict[str, dict] = {}
    owner: dict[tuple[int, int], str] = {}
    for gait in library:
        edges = cycle_edges(gait.states)
        if max(gait.states) > s:
            raise ValueError(f"gait {gait.name} has a state above {s}: not this robot's library")
        for e in edges:
            if e in owner:
                raise ValueError(
                    f"primitive {e[0]} -> {e[1]} is used by gaits {owner[e]} and {gait.name}; "
                    "one correction cannot serve both"
                )
            owner[e] = gait.name
        measured = [mean[i - 1, j - 1].copy() for i, j in edges]
        before = compose_edges(measured)
        c = _correction(measured, gait.mean)
        for (i, j), m in zip(edges, measured, strict=True):
            mean[i - 1, j - 1] = se2.compose(m, se2.exp(c))
            cov[i - 1, j - 1] = gait.cov / len(edges) + RIDGE * 1e-4
        after = compose_edges([mean[i - 1, j - 1] for i, j in edges])
        corrections[gait.name] = {
            "states": list(gait.states),
            "edges": [f"{i}->{j}" for i, j in edges],
            "composed_measured": [float(v) for v in before],
            "target": [float(v) for v in gait.mean],
            "composed_corrected": [float(v) for v in after],
            "correction_twist": [float(v) for v in c],
        }
    return MotionModel(
        mean=mean,
        cov=cov,
        name=name,
        description=(
            f"derived by agents/sim/derive_model.py from {used} of "
            f"{Path(str(primitives.provenance.get('source', 'motion_primitives.npz'))).name} "
            f"(y up), gait edges corrected to library {library.name!r}"
        ),
        gait_corrections=corrections,
        body_radius=body_radius,
        motion_time=round(0.40 * transition_time / 0.45, 6),
        robot=primitives.robot,
        surface=primitives.surface,
        transition_time=transition_time,
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--primitives",
        default=str(DEFAULT_PRIMITIVES),
        help="motion_primitives.npz, or a learned primitives .json of any robot and surface",
    )
    ap.add_argument(
        "--library", default="published", help="gait library name or file ('none': step 1 only)"
    )
    ap.add_argument(
        "--keep-trial-3", action="store_true", help="use the damaged trial 3 too (left out)"
    )
    ap.add_argument(
        "--body-radius", type=float, default=0.02, help="m, disc that touches obstacles (0.02)"
    )
    ap.add_argument("--out", help="model file (default: the shipped default.json)")
    args = ap.parse_args(argv)
    try:
        prims = load_primitives(args.primitives, () if args.keep_trial_3 else DAMAGED_TRIALS)
        robot = load_robot(prims.robot)
    except (PrimitivesError, RobotError) as e:
        print(f"derive_model: {e}", file=sys.stderr)
        return 2
    if args.out is None and (robot.name != "terresoro4" or prims.surface):
        # The shipped <robot>_<surface>.json is the learned table itself: never overwrite it.
        print(f"derive_model: --out is needed for a table of {robot.name}", file=sys.stderr)
        return 2
    out = Path(args.out or MODELS_DIR / "default.json")
    library = GaitLibrary("none") if args.library == "none" else load_library(args.library)
    try:
        model = derive(
            prims,
            library,
            name="default" if robot.name == "terresoro4" and not prims.surface else out.stem,
            body_radius=args.body_radius,
            transition_time=robot.transition_time,
        )
    except ValueError as e:
        print(f"derive_model: {e}", file=sys.stderr)
        return 2
    out.parent.mkdir(parents=True, exist_ok=True)
    model.save(out)
    print(correction_table(model))
    print(f"wrote {out}")
    return 0


def correction_table(model: MotionModel) -> str:
    """Composed mean primitives against the library, per gait (cm, cm, deg per cycle), and the
    correction that closes the gap (per primitive)."""
    lines = [
        "| gait | composed mean primitives (dx cm, dy cm, dθ deg) | library | correction per "
        "primitive (cm, cm, deg) |",
        "| --- | --- | --- | --- |",
    ]
    scale = np.array([100.0, 100.0, 180.0 / np.pi])

    def fmt(v):
        a = np.asarray(v) * scale
        return f"({a[0]:.2f}, {a[1]:.2f}, {a[2]:.1f})"

    for g, c in model.gait_corrections.items():
        lines.append(
            f"| {g} | {fmt(c['composed_measured'])} | {fmt(c['target'])} | "
            f"{fmt(c['correction_twist'])} |"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
