"""The supervisor's surface identification: which surface the robot walks on, after every
completed gait cycle, and when to switch library.

Issue 22, "Surface identification online". With a gait library per surface (a planner
whose ``libraries`` hold two or more surfaces) and ``[supervisor] identify_surface`` on, the
supervisor hands every completed cycle to a :class:`SurfaceTracker`:

- the cycle's measured motion ``between(g_start, g_end)`` (dx, dy, dtheta in the body frame
  of the cycle's start, the coordinates of a library gait's ``mu``, as
  :mod:`agents.planner.gait_stats` takes it) updates the change-point filter of
  :mod:`agents.planner.surface_filter` (models: every surface's gaits,
  ``SurfaceModels.from_libraries(planner.libraries)``), with the map's surface at the
  measured pose (``world.surface_at(x, y)``, layer ``map``) as the change prior where the
  world has surface regions;
- each update becomes a :class:`common.messages.Surface` message (``terresoro/<robot>/surface``);
- ``switched`` (another surface's posterior passed ``surface_threshold``) makes the supervisor
  switch library and re-plan from the measured pose (``PlanReason.SURFACE_CHANGED``, event
  ``surface_changed``), telling the planner the identified surface (``here=``).

The filter starts, at the first measured cycle, sure of the map's surface at the cycle's
start (the planner's default surface where the world names none): the robot is where the
map says until its motion says otherwise. A cycle right after a gait switch is not used
(it carries the switch's own transition, which no gait model holds), as for the gait
statistics. A cycle that ends where the map's surface is not the one at the last update's
end (the robot walked over one of the map's boundaries, in this cycle or in one not handed
over) is flagged ``crossed``: the filter takes it as a likely change to the map's surface
and not as evidence (``FilterOptions.boundary_hazard``, ``boundary_mixed``). Each cycle
names the map region at its end (:meth:`SurfaceTracker.map_region`: the index of the
world's surface region, the last one containing the point as ``surface_at`` takes it, -1 the
floor outside every region), whose trust the filter keeps apart
(``FilterOptions.region_trust``): a region rather than the label, because a map is right or
wrong where it was drawn (a band labelled whiteboard that is carpet says nothing of a
whiteboard patch elsewhere). With one library the supervisor makes no tracker: nothing to
identify.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from agents.planner.surface_filter import (
    FilterOptions,
    SurfaceEstimate,
    SurfaceFilter,
    SurfaceModels,
)
from common import messages, se2
from common.config import SupervisorSection

__all__ = ["SurfaceTracker", "tracker_for"]


def _options(cfg: SupervisorSection) -> FilterOptions:
    """The filter's options from ``[supervisor]`` (refused naming the key: ``cfg.check``)."""
    cfg.check()
    return FilterOptions(
        hazard=cfg.surface_hazard,
        threshold=cfg.surface_threshold,
        map_weight=cfg.surface_map_weight,
        region_trust=cfg.surface_region_trust,
    )


def tracker_for(planner, cfg: SupervisorSection) -> SurfaceTracker | None:
    """A tracker for ``planner`` when it plans with two or more surfaces' libraries and
    ``identify_surface`` is on; None otherwise (one library: today's supervisor)."""
    libraries = getattr(planner, "libraries", None)
    if not cfg.identify_surface or libraries is None or len(libraries) < 2:
        return None
    return SurfaceTracker(libraries, cfg, default=planner.library.surface)


class SurfaceTracker:
    """The posterior over ``libraries``' surfaces, fed one completed cycle at a time.

    ``default`` is the surface where the world names none (the planner's default library's).
    """

    def __init__(self, libraries, cfg: SupervisorSection, default: str = ""):
        self.surfaces = list(libraries.surfaces)
        self.default = default if default in self.surfaces else self.surfaces[0]
        self.filter = SurfaceFilter(SurfaceModels.from_libraries(libraries), _options(cfg))
        self.started = False
        self.last: SurfaceEstimate | None = None
        self.last_map = ""  # the map's surface at the last update's end ("": none yet)
        # the map's (surface, region) at the poses since the last update
        self.between: set[tuple[str, int | None]] = set()

    @property
    def confident(self) -> str:
        """The surface the supervisor plans with (changes only past the threshold)."""
        return self.filter.confident if self.started else ""

    def map_surface(self, world, x: float, y: float) -> str:
        """The map's surface at ``(x, y)`` (the default where the world names none); ``""``
        when the world has no surfaces at all (no prior from the map)."""
        if world is None or not world.has_surfaces:
            return ""
        return world.surface_at(float(x), float(y)) or self.default

    @staticmethod
    def map_region(world, x: float, y: float) -> int | None:
        """The map region at ``(x, y)``: the index in ``world.surfaces`` of the last region
        on the map layer containing it (the one whose surface ``surface_at`` gives), -1 the
        floor outside every region, None when the world has no surfaces."""
        regions = getattr(world, "surfaces", None)  # a map without regions: the label's
        if world is None or regions is None or not world.has_surfaces:
            return None
        for k in range(len(regions) - 1, -1, -1):
            r = regions[k]
            if r.on("map") and bool(r.contains(float(x), float(y))):
                return k
        return -1

    def start(self, surface: str) -> None:
        """Be sure of ``surface`` (an unknown one: the default)."""
        self.filter.reset(surface if surface in self.surfaces else self.default)
        self.started = True
        self.last_map = ""

    def note_pose(self, world, pose) -> None:
        """A measured pose between two updates (the supervisor hands over every one): the
        map's surface and region there, so that a cycle which began and ended on one surface
        of the map but stood on another's region in between (a robot turning on a patch's
        edge) is known to have walked part on each floor (the filter's ``mixed``: with
        ``FilterOptions.mixed_cycles``, no evidence where region trust has confirmed both
        sides)."""
        s = self.map_surface(world, pose[0], pose[1])
        if s:
            self.between.add((s, self.map_region(world, pose[0], pose[1])))

    def update(self, start_pose, end_pose, states, world) -> tuple[SurfaceEstimate, str]:
        """One completed cycle of gait ``states`` from measured pose ``start_pose`` to
        ``end_pose``: the estimate and the map's surface at ``end_pose`` (its prior)."""
        a = np.asarray(start_pose, dtype=float)
        b = np.asarray(end_pose, dtype=float)
        if not self.started:
            self.start(self.map_surface(world, a[0], a[1]) or self.default)
        prior = self.map_surface(world, b[0], b[1])
        # Over one of the map's boundaries a change is expected (FilterOptions.boundary_hazard):
        # since the last update, not this cycle's start, for the cycle that crossed may be one
        # the supervisor did not hand over (the first after a gait switch).
        before = self.last_map or self.map_surface(world, a[0], a[1])
        crossed = bool(prior) and bool(before) and prior != before
        # on another surface of the map at a pose in between: the cycle is a mixture too
        # (a region key as the filter takes it: the label where the world lists no regions)
        mixed = {s if r is None else r for s, r in self.between if prior and s != prior}
        mixed = tuple(sorted(mixed, key=str))
        self.last_map, self.between = prior, set()
        est = self.filter.update(
            tuple(int(s) for s in states),
            se2.between(a, b),
            prior or None,
            crossed=crossed,
            mixed=mixed,
            region=self.map_region(world, b[0], b[1]) if prior else None,
        )
        self.last = est
        return est, prior

    def message(
        self, est: SurfaceEstimate, gait: str, map_surface: str, source: str, now: float
    ) -> messages.Surface:
        """The ``surface`` message of one update."""
        return messages.Surface(
            probabilities={s: min(1.0, max(0.0, float(p))) for s, p in est.probabilities.items()},
            most_likely=est.most_likely,
            cycles_since_change=int(est.cycles_since_change),
            cycle=int(est.cycle),
            gait=gait,
            confident=est.confident,
            switched=bool(est.switched),
            map_surface=map_surface,
            source=source,
            stamp=now,
        )

    def observe(self, start_pose, end_pose, states, gait: str, world, source: str, now: float):
        """:meth:`update`, as the supervisor publishes it: ``(messages, switched)``, the
        ``Surface`` message and, when the confident surface changed, the ``surface_changed``
        event (from, to, probability, cycles since the change)."""
        before = self.confident
        est, map_surface = self.update(start_pose, end_pose, states, world)
        out: list[messages.Message] = [self.message(est, gait, map_surface, source, now)]
        if est.switched:
            data = self.change_data(before, est)
            text = (
                f"surface {before!r} -> {est.confident!r} (p = {data['probability']:.3f}, "
                f"{data['cycles_since_change']} cycles since the change); re-planning"
            )
            out.append(
                messages.Event(
                    kind="surface_changed",
                    message=text,
                    source=source,
                    level=messages.EventLevel.INFO,
                    data=data,
                    stamp=now,
                )
            )
        return out, bool(est.switched)

    @staticmethod
    def change_data(before: str, est: SurfaceEstimate) -> dict[str, Any]:
        """The ``surface_changed`` event's details: from, to, probability, cycles since the
        change (the run length of the new segment) and the update count."""
        return {
            "from": before,
            "to": est.confident,
            "probability": round(float(est.probabilities[est.confident]), 6),
            "cycles_since_change": int(est.cycles_since_change),
            "cycle": int(est.cycle),
        }
