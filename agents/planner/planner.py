"""The planner: cost map + cost-to-go + lattice search for one world and gait library.

>>> from common.world import load_world
>>> from common.gaits import load_library
>>> p = Planner(load_world("world1"), load_library("published"))
>>> plan = p.plan((0.2, 0.3, 0.0), (0.75, 0.3))                 # doctest: +SKIP

The cost map is built once per world (:meth:`set_world` replaces it) and the cost-to-go is
kept per goal cell, so a re-plan with the same world and goal only runs the search.

In risk mode the cost-to-go runs over fewer cells: those where even one cycle of the
least spread translation gait, from the measured pose's covariance, keeps its ellipse
clear of the occupied cells (the search would refuse every other one). Without that the
wavefront leads into gaps the chance constraint then refuses, and the best-first fallback
floods everything in front of them. When the start or the goal is not among those cells
the paper's cost-to-go is used.

When the chance constraint leaves no plan at all (a robot much noisier than its start's
clearance allows: every candidate's ellipse grows faster than it moves away from the
obstacle), risk mode plans as the paper does rather than stop; such a plan says so
(``mode = "paper"``, ``fallback`` set).
No Zenoh here: the agent, the evaluator and the tests all call this in-process.
"""

from __future__ import annotations

import copy
import dataclasses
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
        self._risk_wavefront: tuple[float, Wavefront] | None = None
        self._paper_primitives: Primitives | None = None  # risk mode's fallback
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
        self._risk_wavefront = None
        self.costmap_time = time.perf_counter() - t0

    def with_library(self, library: GaitLibrary) -> Planner:
        """A planner for ``library`` sharing this one's world, cost map and cost-to-go cache
        (this one is left as it is)."""
        other = copy.copy(self)
        other.library = library
        other.primitives = Primitives(library, self.primitives.options)
        other._paper_primitives = None
        return other

    def risk_margin(self, p0) -> float:
        """Distance (m) beyond the occupied boundary that one cycle's ellipse needs: the
        least, over translation gaits, of ``k sigma_max`` after one cycle from ``p0``."""
        k = self.primitives.scale
        return min(
            k * float(uncertainty.largest_position_std(
                uncertainty.propagate(p0, t.displacement(1.0), uncertainty.cycle_noise(t))
            ))
            for t in self.library.translations
        )  # fmt: skip

    def _risk_cost_to_go(self, goal, start, p0):
        margin = self.risk_margin(p0)
        if margin <= 0:
            return None
        cached = self._risk_wavefront
        if cached is None or abs(cached[0] - margin) > 1e-6:
            cm = self.costmap
            tight = dataclasses.replace(cm, occupied=cm.occupied | (cm.margin() < margin))
            cached = (margin, Wavefront(tight))
            self._risk_wavefront = cached
        wf = cached[1]
        if not wf.goal_free(goal):
            return None
        cgo = wf.cost_to_go(goal)
        r, c = self.costmap.cell_of(start[0], start[1])
        if not (self.costmap.inside(r, c) and math.isfinite(cgo[int(r), int(c)])):
            return None
        return cgo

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
        p0 = self.pose_cov if start_cov is None else np.asarray(start_cov, dtype=float)
        cgo = None
        if self.primitives.options.mode == "risk":
            cgo = self._risk_cost_to_go(goal[:2], start, p0)
        if cgo is None:
            cgo = self.wavefront.cost_to_go(goal[:2])
        plan = search(start, goal[:2], radius, self.costmap, cgo, self.primitives, reason, p0)
        if self.primitives.options.mode == "risk" and plan.no_plan_reason.startswith(
            "lattice_exhausted"
        ):
            why = plan.no_plan_reason
            if self._paper_primitives is None:
                opts = dataclasses.replace(self.primitives.options, mode="paper")
                self._paper_primitives = Primitives(self.library, opts)
            cgo = self.wavefront.cost_to_go(goal[:2])
            plan = search(
                start, goal[:2], radius, self.costmap, cgo, self._paper_primitives, reason, p0
            )
            plan.fallback = f"the chance constraint left no plan ({why}); planned as the paper"
        plan.planning_time = time.perf_counter() - t0
        return plan
