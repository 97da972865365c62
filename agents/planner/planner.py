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

**Across surfaces** (issue 22). Given :class:`common.gaits.GaitLibraries` (one library per
surface) and a world whose map names surfaces, each lattice step is predicted with the
library of the map's surface where it starts, and the cost-to-go is weighted by each
surface's slowness (:mod:`agents.planner.surface_map`). ``surface``: the floor's surface
where the world names none (``""``: the libraries' first). A world naming a surface that has
no library is refused (:class:`common.world_surfaces.SurfaceError`, naming both). A
:class:`GaitLibrary`, a world that names no surface, or a file of one unnamed library (it
serves any surface) plan exactly as with one library. ``plan(..., here=S)``: the robot was
identified on ``S``; it overrides the map over the map's connected area of one surface under
the start.
On a map of several surfaces each surface's lattice table also holds the other surfaces'
translation gaits its library has models of (:mod:`agents.planner.cross_surface`: no forced
turn at every boundary); a map of one surface plans with that surface's own gaits.

No Zenoh here: the agent, the evaluator and the tests all call this in-process.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from collections import OrderedDict

import numpy as np

from agents.planner import uncertainty
from agents.planner.costmap import CostMap, build_costmap
from agents.planner.cross_surface import cross_surface_library
from agents.planner.lattice import LatticeOptions, Primitives, SurfacePrimitives, search
from agents.planner.plan import GaitPlan
from agents.planner.surface_map import SurfaceMap, surface_map, surface_speed, uniform_map
from agents.planner.wavefront import Wavefront
from common.config import PlannerSection
from common.gaits import GaitLibraries, GaitLibrary
from common.world import WorldMap
from common.world_surfaces import SurfaceError, check_surfaces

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
    """Plans gait sequences on one world with one gait library, or one per surface (see
    the module docstring)."""

    def __init__(
        self,
        world: WorldMap,
        library: GaitLibrary | GaitLibraries,
        section: PlannerSection | None = None,
        *,
        record: bool = False,
        surface: str = "",
    ):
        self.section = section or PlannerSection()
        self._options = options_from_section(self.section, record)
        self._tables: dict[tuple[str, str], Primitives] = {}  # (mode, surface) -> table
        self._surface_arg = surface
        self._set_libraries(library)
        self.pose_cov = uncertainty.pose_covariance(self.section.pose_std)
        self.world: WorldMap | None = None
        self.costmap: CostMap | None = None
        self.wavefront: Wavefront | None = None
        self.costmap_time = 0.0
        self.set_world(world)

    # -- libraries and surfaces ---------------------------------------------------------------
    def _set_libraries(self, library) -> None:
        if isinstance(library, GaitLibraries):
            if not len(library):
                raise SurfaceError("the planner was given no gait library")
            only = next(iter(library))
            # A file of one unnamed library serves any surface (common.robot_gaits).
            self.libraries = None if len(library) == 1 and not only.surface else library
            if self.libraries is None:
                library = only
        else:
            self.libraries = None
        if self.libraries is None:
            self.library = library
            self.surface = ""
            self.primitives = self._table("", self._options.mode)
        else:
            self.surface = self._default_surface(None)
            self.library = self.libraries[self.surface]
            self.primitives = self._table(self.surface, self._options.mode)

    def _default_surface(self, world: WorldMap | None) -> str:
        """The floor's surface: the world's, else ``surface=``, else the libraries' first."""
        floor = (world.surface if world is not None else "") or self._surface_arg
        floor = floor or self.libraries.surfaces[0]
        check_surfaces([floor], self.libraries.surfaces, "planner surface", self.libraries.robot)
        return floor

    def library_for(self, surface: str) -> GaitLibrary:
        """The library a step on ``surface`` is planned (and sent) with: with one library
        that library, whatever ``surface`` is."""
        if self.libraries is None:
            return self.library
        check_surfaces([surface], self.libraries.surfaces, "planner surface", self.libraries.robot)
        return self.libraries[surface or self.surface]

    def _table(self, surface: str, mode: str, cross: bool = False) -> Primitives:
        """The lattice table of ``surface``'s library in ``mode`` (built once); ``cross``:
        with the other surfaces' gaits it has models of (:mod:`.cross_surface`)."""
        key = (mode, surface, "cross") if cross else (mode, surface)
        hit = self._tables.get(key)
        if hit is None:
            lib = self.library if self.libraries is None else self.libraries[surface]
            if cross:
                lib = cross_surface_library(self.libraries, surface)
            opts = dataclasses.replace(self._options, mode=mode)
            hit = self._tables[key] = Primitives(lib, opts, surface)
        return hit

    def set_world(self, world: WorldMap) -> None:
        """Use ``world`` from now on (rebuilds the cost map, drops cached cost-to-go).
        Raises SurfaceError, keeping the world it had, when ``world`` names a surface the
        libraries do not have."""
        s = self.section
        t0 = time.perf_counter()
        floor = self.surface
        if self.libraries is not None:
            check_surfaces(
                world.all_surface_names(),
                self.libraries.surfaces,
                f"world {world.name!r}",
                self.libraries.robot,
            )
            floor = self._default_surface(world)
        # The old map's plan tables go first (they hold the old cost map): freed only at
        # the end, the rebuild's grid-sized temporaries were served differently by the
        # allocator and rasterizing took twice as long (not so with MALLOC_MMAP_THRESHOLD_
        # fixed)
        self._map_memo = {}
        costmap = build_costmap(world, s.resolution, s.decay_length, s.occupied_threshold)
        self.costmap = costmap
        self.wavefront = Wavefront(costmap)
        self.world = world
        if self.libraries is not None:
            self.surface = floor
            self.library = self.libraries[floor]
            self.primitives = self._table(floor, self._options.mode)
            self.surface_map = surface_map(world, costmap, floor)
        else:
            self.surface_map = uniform_map("")
        self._fields: OrderedDict[tuple, Wavefront] = OrderedDict()  # surface map variants
        self._risk_fields: OrderedDict[tuple, Wavefront] = OrderedDict()
        self._map_memo: dict[tuple, tuple] = {}  # (id(map), mode) -> _for_map's answer
        self.costmap_time = time.perf_counter() - t0

    def with_library(self, library: GaitLibrary | GaitLibraries) -> Planner:
        """A planner for ``library`` sharing this one's world, cost map and cost-to-go cache
        (this one is left as it is)."""
        other = copy.copy(self)
        other._tables = {}
        other._margin_memo = None
        other._map_memo = {}
        other._set_libraries(library)
        if other.libraries is not None:
            check_surfaces(
                self.world.all_surface_names(),
                other.libraries.surfaces,
                f"world {self.world.name!r}",
                other.libraries.robot,
            )
            other.surface = other._default_surface(self.world)
            other.library = other.libraries[other.surface]
            other.primitives = other._table(other.surface, other._options.mode)
            other.surface_map = surface_map(self.world, self.costmap, other.surface)
        else:
            other.surface_map = uniform_map("")
        return other

    def _plan_map(self, start, here: str | None) -> SurfaceMap:
        """The map's surfaces for a plan from ``start``, with ``here`` over its area."""
        m = self.surface_map
        if here is None or self.libraries is None:
            return m
        check_surfaces([here], self.libraries.surfaces, "identified surface (here)")
        r, c = self.costmap.cell_of(start[0], start[1])
        return m.with_here(int(r), int(c), here)

    def _lattice(self, smap: SurfaceMap, mode: str):
        """The lattice table(s) for ``smap``: one table, or one per surface."""
        one = smap.single
        if one is not None:
            return self._table(one if self.libraries is not None else "", mode)
        # several surfaces: each may use the others' gaits it has models of (no forced turn
        # at every boundary); one surface, above, keeps its own gaits (today's plans). The
        # slowness (C_go) stays each surface's own library's (cross_surface module doc).
        tables = {n: self._table(n, mode, cross=True) for n in smap.names}
        return SurfacePrimitives(tables, smap, self.costmap)

    def _for_map(self, smap: SurfaceMap, mode: str):
        """(lattice table(s), slowness, a function giving the cost-to-go wavefront) of a plan
        on ``smap`` in ``mode``, kept per map: a re-plan on the same map asks again, and
        across surfaces the three cost ~15 us a plan (the tables and speeds change only
        with the libraries, the map with the world; both empty this). The wavefront is
        made when first asked (risk mode asks only when its own cost-to-go fails)."""
        key = (id(smap), mode)
        hit = self._map_memo.get(key)
        if hit is None or hit[0] is not smap:
            if len(self._map_memo) >= 8:
                self._map_memo.clear()
            hit = [smap, self._lattice(smap, mode), self._slowness(smap)[0], None]
            self._map_memo[key] = hit

        def wavefront() -> Wavefront:
            if hit[3] is None:
                hit[3] = self._wavefront_for(smap)
            return hit[3]

        return hit[1], hit[2], wavefront

    def _slowness(self, smap: SurfaceMap):
        if self.libraries is None or smap.single is not None:
            return None, ()
        speeds = {n: self._speed(self.libraries[n]) for n in smap.surfaces()}
        return smap.slowness(speeds), tuple(sorted(speeds.items()))

    def _speed(self, library: GaitLibrary) -> float:
        """:func:`surface_speed` of ``library``, kept per library object (every plan asks
        twice, and it walks the library's translations)."""
        memo = self.__dict__.setdefault("_speeds", {})
        hit = memo.get(id(library))
        if hit is None or hit[0] is not library:
            if len(memo) >= 64:
                memo.clear()
            hit = memo[id(library)] = (library, surface_speed(library))
        return hit[1]

    @staticmethod
    def _field(cache: OrderedDict, key: tuple, make) -> Wavefront:
        """``cache[key]``, made by ``make()`` when missing (the last four kept)."""
        hit = cache.get(key)
        if hit is None:
            hit = cache[key] = make()
            while len(cache) > 4:
                cache.popitem(last=False)
        else:
            cache.move_to_end(key)
        return hit

    def _wavefront_for(self, smap: SurfaceMap) -> Wavefront:
        """The cost-to-go of ``smap``'s surfaces (the paper's with one surface)."""
        slow, speeds = self._slowness(smap)
        if slow is None:
            return self.wavefront
        key = (smap.key, speeds)
        return self._field(self._fields, key, lambda: Wavefront(self.costmap, slowness=slow))

    def risk_margin(self, p0, libraries=None) -> float:
        """Distance (m) beyond the occupied boundary that one cycle's ellipse needs: the
        least, over translation gaits (of every library in ``libraries``, default the
        planner's one), of ``k sigma_max`` after one cycle from ``p0`` (kept for the last
        ``p0`` and libraries: a re-plan from a measured pose has the same)."""
        libs = (self.library,) if libraries is None else tuple(libraries)
        p0 = np.asarray(p0, dtype=float)
        key = p0.tobytes()
        hit = self.__dict__.get("_margin_memo")
        if hit is not None and hit[0] == key and len(hit[1]) == len(libs):
            if all(a is b for a, b in zip(hit[1], libs, strict=True)):
                return hit[2]
        k = self.primitives.scale
        margin = min(
            k * float(uncertainty.largest_position_std(
                uncertainty.propagate(p0, t.displacement(1.0), uncertainty.cycle_noise(t))
            ))
            for lib in libs
            for t in lib.translations
        )  # fmt: skip
        self._margin_memo = (key, libs, margin)
        return margin

    def _risk_cost_to_go(self, goal, start, p0, smap: SurfaceMap):
        libs = None
        if self.libraries is not None:
            libs = [self.libraries[n] for n in smap.surfaces()]
        margin = self.risk_margin(p0, libs)
        if margin <= 0:
            return None
        slow, speeds = self._slowness(smap)
        key = (round(margin, 6), smap.key if slow is not None else None, speeds)

        def make():
            cm = self.costmap
            tight = dataclasses.replace(cm, occupied=cm.occupied | (cm.margin() < margin))
            return Wavefront(tight, slowness=slow)

        hit = None
        for (m, *rest), wf in self._risk_fields.items():  # a margin within 1e-6 is the same
            if abs(m - margin) <= 1e-6 and tuple(rest) == key[1:]:
                hit = wf
        wf = hit or self._field(self._risk_fields, key, make)
        if not wf.goal_free(goal):
            return None
        cgo = wf.cost_to_go(goal)
        r, c = self.costmap.cell_of(start[0], start[1])
        if not (self.costmap.inside(r, c) and math.isfinite(cgo[int(r), int(c)])):
            return None
        return cgo

    def cost_to_go(self, goal, here: str | None = None, start=None):
        """C_go field (H, W) to ``goal`` (cached), of the world's map (or with ``here`` over
        the area under ``start``)."""
        smap = self.surface_map if start is None else self._plan_map(start, here)
        return self._wavefront_for(smap).cost_to_go(goal)

    def plan(
        self,
        start,
        goal,
        radius: float | None = None,
        reason: str = "initial",
        start_cov=None,
        *,
        here: str | None = None,
    ) -> GaitPlan:
        """Plan from pose ``start`` (x, y, theta) to ``goal`` (x, y) within ``radius``
        (default ``delta_goal``). ``start_cov``: the start's 3x3 covariance (body frame),
        default from ``[planner] pose_std``. ``here``: the surface the robot was identified
        on (None: trust the map), over the map's connected area of one surface under the
        start (a planner of one library has nothing to switch to and ignores it; one of
        several refuses a surface it has no library for). ``planning_time`` includes any
        cost-to-go computed."""
        if len(start) != 3 or not all(math.isfinite(float(v)) for v in start):
            raise ValueError(f"start must be 3 finite numbers (x, y, theta), got {start!r}")
        if len(goal) < 2 or not all(math.isfinite(float(v)) for v in goal[:2]):
            raise ValueError(f"goal must be 2 finite numbers (x, y), got {goal!r}")
        radius = self.section.delta_goal if radius is None else float(radius)
        if not radius > 0:
            raise ValueError(f"goal radius (delta_goal) must be > 0 m, got {radius}")
        t0 = time.perf_counter()
        p0 = self.pose_cov if start_cov is None else np.asarray(start_cov, dtype=float)
        smap = self._plan_map(start, here)
        mode = self._options.mode
        # slow: the same array as the cost-to-go's (kept by smap)
        prim, slow, wavefront = self._for_map(smap, mode)
        cgo = None
        if mode == "risk":
            cgo = self._risk_cost_to_go(goal[:2], start, p0, smap)
        if cgo is None:
            cgo = wavefront().cost_to_go(goal[:2])
        plan = search(start, goal[:2], radius, self.costmap, cgo, prim, reason, p0, slow)
        if mode == "risk" and plan.no_plan_reason.startswith("lattice_exhausted"):
            why = plan.no_plan_reason
            cgo = wavefront().cost_to_go(goal[:2])
            paper = self._for_map(smap, "paper")[0]
            plan = search(start, goal[:2], radius, self.costmap, cgo, paper, reason, p0, slow)
            plan.fallback = f"the chance constraint left no plan ({why}); planned as the paper"
        plan.planning_time = time.perf_counter() - t0
        return plan
