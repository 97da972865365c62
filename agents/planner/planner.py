"""The planner: cost map + cost-to-go + lattice search for one world and gait library.

>>> from common.world import load_world
>>> from common.gaits import load_library
>>> p = Planner(load_world("world1"), load_library("published"))
>>> plan = p.plan((0.2, 0.3, 0.0), (0.75, 0.3))                 # doctest: +SKIP

The cost map is built once per world (:meth:`set_world` replaces it) and the cost-to-go is
kept per goal cell, so a re-plan with the same world and goal only runs the search.
No Zenoh here: the agent, the evaluator and the tests all call this in-process.
"""

from __future__ import annotations

import copy
import math
import time

import numpy as np

from agents.planner import uncertainty
from agents.planner.costmap import CostMap, build_costmap
from agents.planner.lattice import LatticeOptions, Primitives, search
from agents.planner.plan import GaitPlan
from agents.planner.wavefront import Wavefront
from common.config import PlannerSection
from common.gaits import GaitLibrary
from common.world import WorldMap

__all__ = ["Planner", "options_from_section"]


def options_from_section(section: PlannerSection, record: bool = False) -> LatticeOptions:
    """Lattice options from the ``[planner]`` configuration section."""
    return LatticeOptions(
        allow_no_rotation=section.allow_no_rotation,
        max_translation_cycles=section.max_translation_cycles,
        samples=section.collision_samples,
        max_expansions=section.max_expansions,
        closed_cell=section.closed_cell,
        theta_bins=section.theta_bins,
        record=record,
        mode=section.mode,
        risk=section.risk,
    )


class Planner:
    """Plans gait sequences on one world with one gait library (see module docstring)."""

    def __init__(
        self,
        world: WorldMap,
        library: GaitLibrary,
        section: PlannerSection | None = None,
        *,
        record: bool = False,
    ):
        self.section = section or PlannerSection()
        self.library = library
        self.primitives = Primitives(library, options_from_section(self.section, record))
        self.pose_cov = uncertainty.pose_covariance(self.section.pose_std)
        self.world: WorldMap | None = None
        self.costmap: CostMap | None = None
        self.wavefront: Wavefront | None = None
        self.costmap_time = 0.0
        self.set_world(world)

    def set_world(self, world: WorldMap) -> None:
        """Use ``world`` from now on (rebuilds the cost map, drops cached cost-to-go)."""
        s = self.section
        t0 = time.perf_counter()
        self.costmap = build_costmap(world, s.resolution, s.decay_length, s.occupied_threshold)
        self.wavefront = Wavefront(self.costmap)
        self.world = world
        self.costmap_time = time.perf_counter() - t0

    def with_library(self, library: GaitLibrary) -> Planner:
        """A planner for ``library`` sharing this one's world, cost map and cost-to-go cache
        (this one is left as it is)."""
        other = copy.copy(self)
        other.library = library
        other.primitives = Primitives(library, self.primitives.options)
        return other

    def cost_to_go(self, goal):
        """C_go field (H, W) to ``goal`` (cached)."""
        return self.wavefront.cost_to_go(goal)

    def plan(
        self,
        start,
        goal,
        radius: float | None = None,
        reason: str = "initial",
        start_cov=None,
    ) -> GaitPlan:
        """Plan from pose ``start`` (x, y, theta) to ``goal`` (x, y) within ``radius``
        (default ``delta_goal``). ``start_cov``: the start's 3x3 covariance (body frame),
        default from ``[planner] pose_std``. ``planning_time`` includes any cost-to-go
        computed."""
        if len(start) != 3 or not all(math.isfinite(float(v)) for v in start):
            raise ValueError(f"start must be 3 finite numbers (x, y, theta), got {start!r}")
        if len(goal) < 2 or not all(math.isfinite(float(v)) for v in goal[:2]):
            raise ValueError(f"goal must be 2 finite numbers (x, y), got {goal!r}")
        radius = self.section.delta_goal if radius is None else float(radius)
        if not radius > 0:
            raise ValueError(f"goal radius (delta_goal) must be > 0 m, got {radius}")
        t0 = time.perf_counter()
        cgo = self.wavefront.cost_to_go(goal[:2])
        p0 = self.pose_cov if start_cov is None else np.asarray(start_cov, dtype=float)
        plan = search(start, goal[:2], radius, self.costmap, cgo, self.primitives, reason, p0)
        plan.planning_time = time.perf_counter() - t0
        return plan
