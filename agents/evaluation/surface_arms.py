"""The evaluation's surface arms (issue 22, "Measured"): what the planner knows of the floor.

``terresoro eval --surfaces aware,one,truth`` runs each world with a surface map three ways,
the same seeds, the body always walking on the world's **floor** layer
(:mod:`agents.sim.floor`):

- ``aware``: a gait library per surface (:func:`common.robot_gaits.planner_libraries`), the
  planner on the world's **map** layer, identification on (``[supervisor]
  identify_surface``): what the supervisor does by default on a world with surfaces;
- ``one``: one library, the default surface's (the world's floor surface ``world.surface``
  where the file has a library for it, else the robot's default), identification off:
  today's planner;
- ``truth`` (the ceiling): the libraries per surface, the planner on the floor layer (the
  truth, not the map: :func:`truth_world`) and every plan's ``here`` the true surface under
  the hub (:class:`TruthPlanner`), re-planning when the hub crosses onto another surface
  (as ``aware`` does when it identifies one); identification off.
"""

from __future__ import annotations

import copy
import dataclasses

from common.config import Config
from common.gaits import GaitLibraries, GaitLibrary
from common.messages import PlanReason, SupervisorMode
from common.robot_gaits import planner_libraries, planner_library
from common.world import WorldMap
from common.world_surfaces import Layer

__all__ = ["ARMS", "parse_arms", "arm_config", "arm_libraries", "truth_world", "TruthPlanner"]

ARMS = ("aware", "one", "truth")


def parse_arms(text: str) -> list[str]:
    """``--surfaces``: a comma list of :data:`ARMS`, or ``all``; raises ValueError naming
    the bad value."""
    vals = [v.strip() for v in str(text).split(",") if v.strip()]
    if vals == ["all"]:
        return list(ARMS)
    bad = [v for v in vals if v not in ARMS]
    if not vals or bad:
        raise ValueError(
            f"--surfaces: {bad or text!r} not among {list(ARMS)} (or 'all'): aware = a library "
            "per surface with identification, one = the default surface's library, truth = "
            "told the true surface"
        )
    return vals


def arm_config(cfg: Config, arm: str) -> Config:
    """``cfg`` with identification on for ``aware``, off for ``one`` and ``truth``."""
    out = copy.deepcopy(cfg)
    out.supervisor.identify_surface = arm == "aware"
    return out


def arm_libraries(arm: str, world: WorldMap, cfg: Config) -> GaitLibrary | GaitLibraries:
    """What the planner of ``arm`` plans with on ``world``: every surface's library
    (``aware``, ``truth``) or the default surface's one (``one``). Raises ValueError when the
    world names no surface or the gait file holds one library (nothing to compare)."""
    robot = cfg.robot.description()
    gaits = cfg.planner.gaits
    if arm not in ARMS:
        raise ValueError(f"unknown surface arm {arm!r}: one of {list(ARMS)}")
    if not world.has_surfaces:
        raise ValueError(
            f"--surfaces: world {world.name!r} names no surface (a world with surface regions, "
            "e.g. patch3_carpet, strip4)"
        )
    libs = planner_libraries(gaits, robot)
    if len(libs) < 2:
        raise ValueError(
            f"--surfaces: gait library {gaits!r} of robot {robot.name!r} holds one library, "
            "not one per surface: pass a file with a library per surface (--gaits; the "
            "four-limb robot's is terresoro4_surfaces)"
        )
    if arm != "one":
        return libs
    if world.surface in libs.surfaces:
        return libs[world.surface]
    return planner_library(gaits, robot, "")


def truth_world(world: WorldMap) -> WorldMap:
    """``world`` with its map made the floor: every region of the floor layer on both
    layers, the map-only ones dropped (what a planner told the truth plans on)."""
    regions = [dataclasses.replace(r, layer=Layer.BOTH) for r in world.surfaces if r.on("floor")]
    return dataclasses.replace(world, surfaces=regions)


class TruthPlanner:
    """A :class:`~agents.planner.planner.Planner` whose every plan is told ``here``, the
    true surface under the hub (``here_fn()``): the ceiling arm's planner. Everything else
    is the wrapped planner's (shared across runs: its cost map and cost-to-go caches).

    :meth:`boundary_replan`: the ceiling also re-plans when the hub has crossed onto another
    surface than its last plan was told, at the end of that cycle, as ``aware`` re-plans at a
    confident switch (its ``surface_changed`` re-plan), and drops that re-plan when the hub is
    back on the told surface before it is made, as ``aware`` drops a switch's and its switch
    back's. Without it the ceiling re-planned on
    the position error only and lost to ``aware`` for want of those re-plans (paired, 30
    seeds: ``wrongmap4`` noise 1 aware faster in 21 of 30 runs, sign test p = 0.04; with a
    re-plan every 6 cycles instead 14 of 27, p = 1; docs/surfaces.md, "Evaluation")."""

    def __init__(self, planner, here_fn):
        self._planner = planner
        self._here_fn = here_fn
        self.told: str | None = None  # the surface the last plan was told

    def __getattr__(self, name):
        return getattr(self._planner, name)

    def plan(self, *args, here=None, **kwargs):
        """The wrapped planner's plan, ``here`` the true surface (whatever was asked)."""
        self.told = self._here_fn()
        return self._planner.plan(*args, here=self.told, **kwargs)

    def boundary_replan(self, supervisor, now: float) -> list:
        """After a completed cycle: when the surface under the hub is not the one the last
        plan was told and ``supervisor`` is executing, its re-plan for ``surface_changed``
        (now, or when the running chunk ends, as for a switch); the messages it made."""
        if self.told is None:
            return []
        if self._here_fn() == self.told:
            # back on the surface the plan was told before the re-plan for leaving it was
            # made: dropped, as ``aware`` drops the re-plan of a switch and its switch back
            # within one chunk (supervisor_surfaces._switched_back): the ceiling keeps every
            # rule of ``aware`` that does not need identification
            supervisor.withdraw_replan(PlanReason.SURFACE_CHANGED)
            return []
        if supervisor.mode != SupervisorMode.EXECUTING or supervisor.goal is None:
            return []
        # the supervisor's own path for a switch (agents.planner.supervisor_surfaces)
        return supervisor.request_replan(PlanReason.SURFACE_CHANGED, now)
