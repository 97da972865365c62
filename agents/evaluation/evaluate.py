"""``terresoro eval``: Monte Carlo evaluation of the closed loop, in-process.

:func:`evaluate` runs seeded closed (or open) loops on one world
(:mod:`agents.evaluation.closed_loop`, one run); :mod:`~agents.evaluation.summary` makes the
row of the table of them. The sweep (:mod:`~agents.evaluation.sweep`) runs every
combination of planner, re-planning policy and gait noise on every world with the same
seeds; :mod:`~agents.evaluation.table` prints the rows with 95% confidence intervals
(:mod:`agents.evaluation.intervals`), :mod:`~agents.evaluation.compare` the verdict,
:mod:`~agents.evaluation.json_rows` writes and reads them as JSON lines and
:mod:`~agents.evaluation.plot` draws them against the noise; :mod:`~agents.evaluation.main`
is the command. On a world with surfaces, ``--surfaces`` compares what the planner knows of
the floor (:mod:`~agents.evaluation.surface_arms`: ``aware``, ``one``, ``truth``), with the
cell's surface figures (:mod:`~agents.evaluation.surface_summary`), their table and the
issue's targets (:mod:`~agents.evaluation.surface_report`) and figure
(:mod:`~agents.evaluation.surface_plot`).
"""

from __future__ import annotations

import copy
import math

from agents.evaluation.closed_loop import RunResult, run_once
from agents.evaluation.json_rows import json_safe as _json_safe
from agents.evaluation.json_rows import load_rows
from agents.evaluation.summary import summarize
from agents.evaluation.surface_arms import arm_config, arm_libraries, truth_world
from agents.planner.planner import Planner
from agents.sim.model import MotionModel, robot_model
from common.config import Config
from common.gaits import GaitLibraries, GaitLibrary
from common.robot_gaits import planner_library
from common.world import WorldMap, load_world

# RunResult, run_once, summarize, load_rows and _json_safe stay importable from here, where
# the tests and benchmarks have always found them.
__all__ = [
    "evaluate",
    "world_clearance",
    "RunResult",
    "run_once",
    "summarize",
    "load_rows",
    "_json_safe",
]


def evaluate(
    world_name: str,
    cfg: Config,
    runs: int,
    *,
    seed: int = 0,
    closed_loop: bool = True,
    vision: bool = False,
    library: GaitLibrary | None = None,
    model: MotionModel | None = None,
    progress=None,
    arm: str = "",
) -> list[RunResult]:
    """``runs`` seeded runs (seeds ``seed .. seed+runs-1``) on one world. ``arm``: a surface
    arm of :mod:`agents.evaluation.surface_arms` (``aware``, ``one``, ``truth``; it chooses
    the library, the planner's world and identification; ``library`` is then ignored)."""
    world = load_world(world_name)
    if world.start is None or world.goal is None:
        raise ValueError(f"world {world_name!r} needs a start and a goal to be evaluated")
    cfg, library, planner = arm_planner(world, cfg, arm, library)
    model = model or sim_model(cfg)
    out = []
    for k in range(runs):
        out.append(
            run_once(
                world, library, model, cfg, seed + k,
                closed_loop=closed_loop, vision=vision, planner=planner,
                truth_here=arm == "truth",
            )
        )  # fmt: skip
        out[-1].arm = arm
        if progress is not None:
            progress(out[-1])
    return out


def arm_planner(world: WorldMap, cfg: Config, arm: str = "", library=None):
    """``(cfg, library, planner)`` for runs on ``world``: ``cfg`` with the world's clearance
    (:func:`world_clearance`) and, for a surface ``arm``, its settings, library and the
    planner's world (:mod:`agents.evaluation.surface_arms`; ``library`` is then ignored),
    else ``library`` or :func:`eval_library`; every library checked against the robot."""
    cfg = world_clearance(cfg, world)
    plan_world = world
    if arm:
        library = arm_libraries(arm, world, cfg)
        cfg = arm_config(cfg, arm)
        plan_world = truth_world(world) if arm == "truth" else world
    library = library or eval_library(cfg)
    for lib in library if isinstance(library, GaitLibraries) else (library,):
        check_library(lib, cfg.robot.description())
    return cfg, library, Planner(plan_world, library, cfg.planner)


def sim_model(cfg: Config) -> MotionModel:
    """The simulated robot's motion model: ``[sim] model`` for the robot of ``[robot] kind``
    on ``[sim] surface`` (:func:`agents.sim.model.robot_model`; a model whose state count is
    not the robot's is refused)."""
    return robot_model(cfg.sim.model, cfg.robot.description(), cfg.sim.surface)


def eval_library(cfg: Config) -> GaitLibrary:
    """The library the runs plan with: ``[planner] gaits`` of ``[robot] kind`` on
    ``[sim] surface`` (:func:`common.robot_gaits.planner_library`: the robot's shipped
    library by default; another robot's is refused)."""
    return planner_library(cfg.planner.gaits, cfg.robot.description(), cfg.sim.surface)


def check_library(library: GaitLibrary, robot) -> None:
    """Raise ValueError when a gait of ``library`` visits a state the robot does not have
    (the four-limb library on the three-limb robot)."""
    for g in library:
        bad = [s for s in g.states if not 1 <= s <= robot.n_states]
        if bad:
            raise ValueError(
                f"gait library {library.name!r}: gait {g.name} visits state {bad[0]}, but robot "
                f"{robot.name!r} has states 1..{robot.n_states}; pass a library of this robot "
                f"(--gaits, [planner] gaits)"
            )


def world_clearance(cfg: Config, world: WorldMap) -> Config:
    """``cfg`` planning with the world's own ``dilation`` as the cost map's clearance (the
    narrow-passage worlds: 25 mm); unchanged when the world sets none or the same (worlds
    1-4: 50 mm, the default)."""
    thr = cfg.planner.occupied_threshold
    clearance = cfg.planner.decay_length * math.log(1.0 / thr)
    if world.dilation <= 0 or abs(world.dilation - clearance) < 1e-9:
        return cfg
    out = copy.deepcopy(cfg)
    out.planner.decay_length = world.dilation / math.log(1.0 / thr)
    return out
