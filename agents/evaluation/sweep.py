"""The sweep of ``terresoro eval``: one :class:`Variant` per combination of planner mode,
re-planning policy, gait noise and online gait learning (``--planner paper,risk --replan
threshold,surprise --noise 0.5,1,2,3``), closed loop and open loop where asked; every
(world, variant) cell runs the same seeds and gives one row of the table."""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass

from agents.evaluation.evaluate import evaluate
from agents.evaluation.summary import summarize
from agents.evaluation.surface_arms import parse_arms
from agents.evaluation.surface_summary import surface_figures
from common.config import Config

__all__ = ["Variant", "variants_from_args", "run_cell", "cell_row"]


@dataclass(frozen=True)
class Variant:
    """One setting of the sweep: planner mode, re-planning policy, gait noise, learning."""

    planner: str
    replan: str
    noise: float
    learn: bool = False
    closed_loop: bool = True
    arm: str = ""  # a surface arm (agents.evaluation.surface_arms): aware, one, truth

    def config(self, cfg: Config) -> Config:
        c = copy.deepcopy(cfg)
        c.planner.mode = self.planner
        c.supervisor.replan = self.replan
        c.supervisor.learn_gaits = self.learn
        c.sim.noise_scale = self.noise
        return c

    @property
    def label(self) -> str:
        label = f"{self.planner}+{self.replan}" + ("+learn" if self.learn else "")
        return f"{label}/{self.arm}" if self.arm else label


def _split(text, kind, choices=None):
    vals = [v.strip() for v in str(text).split(",") if v.strip()]
    if not vals:
        raise ValueError(f"--{kind} needs at least one value")
    if choices is not None:
        bad = [v for v in vals if v not in choices]
        if bad:
            raise ValueError(f"--{kind}: {bad} not among {list(choices)}")
    return vals


def variants_from_args(args, cfg: Config) -> list[Variant]:
    """Every combination of --planner, --replan, --noise and --learn (defaults from cfg),
    closed loop, plus open loop where asked; each for every arm of --surfaces."""
    arms = getattr(args, "surfaces", None)
    base = _variants(args, cfg)
    if not arms:
        return base
    return [dataclasses.replace(v, arm=a) for v in base for a in parse_arms(arms)]


def _variants(args, cfg: Config) -> list[Variant]:
    from agents.planner.lattice import MODES
    from agents.planner.replan_policy import REPLAN_POLICIES

    planners = _split(args.planner or cfg.planner.mode, "planner", MODES)
    replans = _split(args.replan or cfg.supervisor.replan, "replan", REPLAN_POLICIES)
    try:
        noises = [float(v) for v in _split(args.noise or str(cfg.sim.noise_scale), "noise")]
    except ValueError as e:
        raise ValueError(f"--noise must be numbers >= 0 separated by commas: {e}") from None
    if any(not (math.isfinite(n) and n >= 0) for n in noises):
        raise ValueError(f"--noise must be numbers >= 0, got {args.noise!r}")
    default_learn = "on" if cfg.supervisor.learn_gaits else "off"
    learns = [v == "on" for v in _split(args.learn or default_learn, "learn", ("off", "on"))]
    sweep = any(
        v is not None
        for v in (
            args.planner, args.replan, args.noise, args.learn, args.variants,
            getattr(args, "surfaces", None),
        )
    )  # fmt: skip
    if args.open_loop and args.closed_loop:
        loops = [True, False]
    elif args.open_loop:
        loops = [False]
    elif args.closed_loop or sweep:
        loops = [True]
    else:
        loops = [True, False]
    out = []
    if args.variants:
        picked = []
        for v in _split(args.variants, "variants"):
            parts = v.split("+")
            if (
                len(parts) not in (2, 3)
                or parts[0] not in MODES
                or parts[1] not in (REPLAN_POLICIES)
                or (len(parts) == 3 and parts[2] != "learn")
            ):
                raise ValueError(
                    f"--variants: {v!r} is not PLANNER+REPLAN[+learn], e.g. risk+surprise+learn"
                )
            picked.append((parts[0], parts[1], len(parts) == 3))
        return [Variant(p, r, n, learn, True) for n in noises for p, r, learn in picked]
    for noise in noises:
        for closed in loops:
            if not closed:  # open loop: the initial plan run to its end, per planner
                out += [Variant(p, "threshold", noise, False, False) for p in planners]
                continue
            for p in planners:
                for r in replans:
                    for learn in learns:
                        out.append(Variant(p, r, noise, learn, True))
    return out


def run_cell(job):
    """One (world, variant) cell of the sweep (module level: runs in worker processes)."""
    world, variant, cfg, runs, seed, vision = job
    res = evaluate(
        world, variant.config(cfg), runs, seed=seed,
        closed_loop=variant.closed_loop, vision=vision, arm=variant.arm,
    )  # fmt: skip
    return cell_row(res, variant, cfg)


def cell_row(results, variant: Variant, cfg: Config) -> dict:
    """The table's row of one cell's runs: :func:`summarize` and the variant's settings;
    with a surface arm, the arm, the robot and the surface figures too."""
    row = summarize(results)
    row.update(
        variant=variant.label, planner=variant.planner, replan=variant.replan,
        noise=variant.noise, learn=variant.learn,
    )  # fmt: skip
    if variant.arm:  # the surface arms' rows (today's rows keep their keys)
        row.update(arm=variant.arm, robot=cfg.robot.description().name, **surface_figures(results))
    return row
