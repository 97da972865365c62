"""The map's trust per region: a map region whose surface the filter has confirmed is believed
at its boundary at once; one that proved wrong is believed less (issue 22, ``patch3_carpet``).

:class:`agents.planner.surface_filter.MapTrust` is one number for the whole map: it falls
where the cycles fit the map's surface worse than another, anywhere. A map is right or
wrong region by region (a carpet patch drawn where it is, a band labelled whiteboard that is
carpet), and a robot whose planned path follows a patch's edge crosses the same boundary
again and again. :class:`RegionTrust` counts, per region (the region of ``world.surfaces``
under the cycle's end, or the map's surface label where no region is given), the cycles
with motion evidence that the filter identified **with confidence** (the confident
surface's posterior at least ``threshold``):

- ``A_r``: identified as the map says (the region's surface confirmed);
- ``D_r``: identified as another surface (the region proved wrong).

With ``n0`` cycles of prior that say nothing, ``c_r = A_r / (A_r + D_r + n0)`` (confirmed)
and ``d_r = D_r / (A_r + D_r + n0)`` (disproved). The map's weight ``w`` of a new segment's
label prior in region ``r`` moves from the filter's of today (``w0 = map_weight * trust``)
toward ``region_weight`` as it is confirmed (for the segments born at a crossing into it
only: that the map was right where the robot came in says nothing of a wrong patch further
inside a region as large as the floor) and toward 0 as it is disproved (at every cycle); the boundary
hazard ``H`` of a crossing from region ``l`` into ``r`` moves from today's (``H0 = max(h,
boundary_hazard * trust)``) toward ``region_hazard`` as far as both sides are confirmed:

    w_r = w0 + (region_weight - w0) c_r [crossed] - w0 d_r
    H_lr = H0 + (region_hazard - H0) min(c_l, c_r)

A segment keeps the ``c_r, d_r`` of its birth (the filter's ``_retrust`` re-weighs it for
the whole map's trust only): what a region proved is a prior of the segments born there
after, not a reason to re-weigh the one the robot is in. Both were measured on
``wrongmap4``, whose robot often stands on the band's edge and steps out and in: re-weighing
the floor's segment as its region was confirmed, and a sure change back at each step out of
the band, made the switch later (``docs/surfaces.md``).

A region never seen with confidence (``A_r = D_r = 0``) gets today's ``w0`` and ``H0``:
the first crossing of every boundary, and every wrong map's first entry, are the filter
before bit for bit. A confirmed one (a few cycles: ``A_r = 5`` with ``n0 = 2`` gives ``c =
0.71``, ``w = 0.94``, ``H = 0.96`` from ``0.8``, ``0.9``) puts the posterior of the map's
surface past the threshold at the crossing itself (``H q_m`` with ``q_m = (1 - w)/S + w``:
0.92 for three surfaces), which is what the ``--floor-lag 1`` oracle of
``docs/surfaces.md`` does and the waiting for a cycle of motion cannot. The cycles after it
still move the posterior: a confirmed region that turns out wrong (the floor was changed)
gathers ``D_r`` and loses its weight. The crossing cycle itself is still no evidence
(``boundary_mixed``), and only cycles with evidence are counted.
"""

from __future__ import annotations

from collections.abc import Hashable

__all__ = ["RegionTrust"]


class RegionTrust:
    """Per region (any hashable key), the confident cycles that confirmed the map's surface
    (``agree``) and that disproved it (``disagree``); ``prior`` cycles of no evidence."""

    def __init__(self, prior: float):
        self.prior = float(prior)
        self.reset()

    def reset(self) -> None:
        """Forget every region."""
        self.agree: dict[Hashable, float] = {}
        self.disagree: dict[Hashable, float] = {}

    def fractions(self, key: Hashable | None) -> tuple[float, float]:
        """``(c_r, d_r)``: how far the region is confirmed and disproved (0, 0 unseen)."""
        if key is None:
            return 0.0, 0.0
        a, d = self.agree.get(key, 0.0), self.disagree.get(key, 0.0)
        n = a + d + self.prior
        return a / n, d / n

    def update(self, key: Hashable | None, map_surface, confident: str, p: float, threshold: float):
        """One cycle with motion evidence that ended in region ``key`` whose map surface is
        ``map_surface`` (a name; else nothing is counted), the filter's confident surface
        after it and that surface's posterior ``p``: counted when ``p >= threshold``."""
        if key is None or not isinstance(map_surface, str) or p < threshold:
            return
        side = self.agree if confident == map_surface else self.disagree
        side[key] = side.get(key, 0.0) + 1.0

    @staticmethod
    def move(base: float, high: float, low: float, c: float, d: float) -> float:
        """``base`` moved toward ``high`` by the confirmed fraction ``c`` and toward ``low``
        by the disproved ``d``: the map's weight (``low`` 0) or the boundary hazard (``low``
        the everywhere-hazard) of a region."""
        return base + (high - base) * c - (base - low) * d

    def weight(self, key: Hashable | None, w0: float, high: float) -> float:
        """The map's weight in region ``key``: ``w0`` moved toward ``high`` as confirmed,
        toward 0 as disproved."""
        return self.move(w0, high, 0.0, *self.fractions(key))

    def hazard(self, left, entered, h0: float, high: float) -> float:
        """The boundary hazard from region ``left`` into region ``entered``: ``h0`` moved
        toward ``high`` as far as both are confirmed (the floor surely changes at a
        boundary only where the map is right on both sides; a region that proved wrong
        keeps ``h0``: its boundary is still where the floor changes, to another surface)."""
        c = min(self.fractions(left)[0], self.fractions(entered)[0])
        return self.move(h0, high, 0.0, c, 0.0)
