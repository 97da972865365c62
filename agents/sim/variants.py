"""Robot variants: simulated robots the published gait library was not made for.

Paper, Sec. "Introduction": every soft robot differs by manufacture, surface and tether,
which is why it needs its own gait library. A variant is a :class:`MotionModel` made from
the shipped default model by three seeded changes, baked into the edge means and
covariances (so that every tool that loads a model, ``terresoro sim``, ``eval``, ``demo``,
``gaits characterize``, simulates it with nothing else changed):

- **other primitives**: every edge's mean moves by a draw of
  N(0, diag(sigma_p^2, sigma_p^2, sigma_theta^2)) (manufacture: each tendon routed a bit
  differently);
- **asymmetry**: limb gains ``1 + a_k`` (one per limb: four drawn, the first N used by an
  N-limb model); an edge that changes limbs C moves
  ``1 + mean(a_k, k in C)`` times as far (a weaker or stronger limb);
- **surface**: every translation scaled by ``grip``, every rotation biased by ``turn`` rad
  per primitive, every spread scaled by ``noise`` (a slipperier or rougher floor).

Names: ``variant:SEED`` draws the parameters from SEED (:func:`variant_params`); the named
variants of :data:`NAMED` fix them. ``variant:SEED`` and the names work wherever a model
name does (``--robot-model``, ``--model``, ``[sim] model``); with another robot than the
paper's (``--robot-kind``) they vary that robot's default model on its default surface.
"""

from __future__ import annotations

import itertools
import re
from dataclasses import asdict, dataclass

import numpy as np

from agents.sim.model import ModelError, MotionModel
from common.primitives import Primitives, edge_label
from common.robot import state_bits

__all__ = [
    "VariantParams",
    "NAMED",
    "variant_params",
    "make_variant",
    "is_variant",
    "load_variant",
    "model_primitives",
]


@dataclass(frozen=True)
class VariantParams:
    """The knobs of a variant (module doc); ``seed`` draws the per-edge changes."""

    seed: int
    sigma_p: float = 0.002  # m, per-edge change of the mean translation
    sigma_theta: float = 0.01  # rad, per-edge change of the mean rotation
    limb_gains: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # a_k
    grip: float = 1.0  # translation scale
    turn: float = 0.0  # rad of rotation bias per primitive
    noise: float = 1.0  # standard-deviation scale

    def validate(self) -> None:
        if self.sigma_p < 0 or self.sigma_theta < 0 or self.noise < 0:
            raise ModelError(f"variant {self.seed}: sigma_p, sigma_theta and noise must be >= 0")
        if not all(-1.0 < a < 1.0 for a in self.limb_gains) or len(self.limb_gains) != 4:
            raise ModelError(f"variant {self.seed}: limb_gains must be 4 numbers in (-1, 1)")
        if not 0.0 < self.grip <= 3.0:
            raise ModelError(f"variant {self.seed}: grip {self.grip} must be in (0, 3]")


# The named variants. "lopsided" is the one the discover targets are measured on: its limb
# 2 is weaker, limb 4 stronger and the floor grips less, so the published gaits still reach
# the goals but slowly (their predictions are off, so they re-plan often), while the
# robot's own best cycles are much faster (docs/simulator.md, "Robot variants").
NAMED: dict[str, VariantParams] = {
    "lopsided": VariantParams(
        seed=107, sigma_p=0.0005, sigma_theta=0.002, limb_gains=(0.0, -0.15, 0.0, 0.15), grip=0.8
    ),
    "slippery": VariantParams(seed=102, sigma_p=0.0, sigma_theta=0.0, grip=0.7, noise=1.3),
    # "rough": a synthetic floor as distinct from the default as the real carpet is from the
    # real mat (issue 22, the four-limb wrong-map world): a pile that grips much more (grip
    # 2.2: every step 2.2 times as far) and twists the body a little on every step (turn
    # 0.008 rad a primitive: a translation gait's 3 primitives turn it 24 mrad more a
    # cycle). The other synthetic surfaces are 0.05-0.94 nats a cycle apart
    # (docs/surface-eval-bound.py), under the ~1.8 a switch within 5 cycles needs; this one
    # is 2.5-13 nats a cycle from the default at noise 1, 2.1-6.5 at noise 2 (the real
    # mat/carpet pair: 1.9-79). Mostly grip: a pose's 1 mm error hides a smaller change of
    # step, and a stronger twist (0.025 rad, tried first) turned a robot whose hub straddles
    # the edge in circles there (some states on each floor), each cycle a mixture that fits
    # no model; more grip pushes it on into the band. No new spread (noise 1): the evidence
    # is the means'.
    "rough": VariantParams(seed=110, sigma_p=0.0, sigma_theta=0.0, grip=2.2, turn=0.008),
}

_SPEC = re.compile(r"^variant:(-?\d+)$")


def is_variant(name: str) -> bool:
    """Whether ``name`` names a variant (``variant:SEED`` or a name of :data:`NAMED`)."""
    return isinstance(name, str) and (name in NAMED or name.startswith("variant:"))


def variant_params(name: str) -> VariantParams:
    """The parameters of ``variant:SEED`` (drawn from SEED) or of a named variant."""
    if name in NAMED:
        return NAMED[name]
    m = _SPEC.match(name)
    if not m:
        known = ", ".join(["variant:SEED", *NAMED])
        raise ModelError(
            f"robot model {name!r}: not a variant; variants are {known} (SEED an integer)"
        )
    seed = int(m.group(1))
    rng = np.random.default_rng([seed, 0x7A1])
    return VariantParams(
        seed=seed,
        sigma_p=float(rng.uniform(0.001, 0.003)),
        sigma_theta=float(rng.uniform(0.005, 0.015)),
        limb_gains=tuple(float(v) for v in rng.uniform(-0.4, 0.4, 4)),
        grip=float(rng.uniform(0.7, 1.1)),
        turn=float(rng.uniform(-0.008, 0.008)),
        noise=float(rng.uniform(0.9, 1.4)),
    )


def make_variant(base: MotionModel, params: VariantParams, name: str = "") -> MotionModel:
    """``base`` with the variant's changes (module doc) applied to every edge (an N-limb
    model takes the first N limb gains)."""
    params.validate()
    rng = np.random.default_rng([params.seed, 0xED6E])
    mean = base.mean.copy()
    cov = base.cov.copy()
    limbs = base.limbs
    gains = np.asarray(params.limb_gains)[:limbs]
    for i, j in itertools.permutations(range(1, base.n_states + 1), 2):
        bi, bj = state_bits(i, limbs), state_bits(j, limbs)
        changed = [k for k, (a, b) in enumerate(zip(bi, bj, strict=True)) if a != b]
        g = (1.0 + float(np.mean(gains[changed]))) * params.grip
        d = rng.standard_normal(3) * [params.sigma_p, params.sigma_p, params.sigma_theta]
        m = mean[i - 1, j - 1] + d
        mean[i - 1, j - 1] = [m[0] * g, m[1] * g, m[2] + params.turn]
        scale = np.diag([g * params.noise, g * params.noise, params.noise])
        cov[i - 1, j - 1] = scale @ cov[i - 1, j - 1] @ scale
    label = name or f"variant:{params.seed}"
    return MotionModel(
        mean=mean,
        cov=cov,
        name=label,
        body_radius=base.body_radius,
        motion_time=base.motion_time,
        description=f"robot variant {label} of model {base.name!r}: {asdict(params)}",
        robot=base.robot,
        surface=base.surface,
        transition_time=base.transition_time,
    )


def load_variant(name: str, robot=None) -> MotionModel:
    """The variant ``name`` of the shipped default model, or of ``robot``'s default model on
    its default surface (:func:`agents.sim.model.robot_model`) for another robot."""
    from agents.sim.model import DEFAULT_ROBOT, load_model, robot_model

    if robot is None or robot.name == DEFAULT_ROBOT:
        base = load_model("default")
    else:
        base = robot_model("default", robot)
    return make_variant(base, variant_params(name), name)


def model_primitives(model: MotionModel, n: int = 1000) -> Primitives:
    """The model's true edge means and covariances as a primitives table (``n`` nominal
    samples per edge), e.g. to synthesize the library a perfect learner would find."""
    s, m = model.n_states, model.n_primitives
    mean = np.zeros((m, 3))
    cov = np.zeros((m, 3, 3))
    for i, j in itertools.permutations(range(1, s + 1), 2):
        e = edge_label(i, j, s) - 1
        mean[e], cov[e] = model.mean[i - 1, j - 1], model.cov[i - 1, j - 1]
    prov = {"source": f"sim model {model.name} (true means)", "description": model.description}
    return Primitives(
        mean, cov, np.full(m, n), provenance=prov, robot=model.robot, surface=model.surface
    )


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.sim.variants NAME [-o FILE]``: a variant's parameters, and its
    true edge means as a primitives file (what a perfect learner would find)."""
    import argparse
    import sys

    ap = argparse.ArgumentParser(description=main.__doc__.split("\n")[0].strip("`"))
    ap.add_argument("name", help="variant:SEED or one of " + ", ".join(NAMED))
    ap.add_argument("-o", "--out", help="write the true means as a primitives .json file")
    args = ap.parse_args(argv)
    try:
        model = load_variant(args.name)
    except ModelError as e:
        print(f"variants: {e}", file=sys.stderr)
        return 2
    print(model.description)
    if args.out:
        model_primitives(model).save(args.out)
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
