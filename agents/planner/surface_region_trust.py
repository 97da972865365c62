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
label prior and the boundary hazard ``H`` at a crossing into region ``r`` move from the
filter's of today (``w0 = map_weight * trust``, ``H0 = max(h, boundary_hazard * trust)``)
toward ``region_weight`` and ``region_hazard`` as it is confirmed and toward none (``0`` and
``h``) as it is disproved:

    w_r = w0 + (region_weight - w0) c_r - w0 d_r
    H_r = H0 + (region_hazard - H0) c_r - (H0 - h) d_r

A region never seen with confidence (``A_r = D_r = 0``) gets today's ``w0`` and ``H0``:
the first crossing of every boundary, and every wrong map's first entry, are the filter
before bit for bit. A confirmed one (a few cycles: ``A_r = 5`` with ``n0 = 2`` gives ``c =
0.71``, ``w = 0.94``, ``H = 0.96`` from ``0.8``, ``0.9``) puts the posterior of the map's
surface past the threshold at the crossing itself (``H q_m`` with ``q_m = (1 - w)/S + w``:
0.92 for three surfaces), which is what the ``--floor-lag 1`` oracle of
``docs/surfaces.md`` does and the waiting for a cycle of motion cannot. The cycles after it
still move the posterior: a confirmed region that turns out wrong (the floor was changed)
gathers ``D_r`` and loses its weight.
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

    def weight(self, key: Hashable | None, w0: float, high: float) -> float:
        """The map's weight in region ``key``: ``w0`` moved toward ``high`` as confirmed,
        toward 0 as disproved."""
        c, d = self.fractions(key)
        return w0 + (high - w0) * c - w0 * d

    def hazard(self, key: Hashable | None, h0: float, high: float, low: float) -> float:
        """The boundary hazard into region ``key``: ``h0`` moved toward ``high`` as
        confirmed, toward ``low`` (the everywhere-hazard) as disproved."""
        c, d = self.fractions(key)
        return max(low, h0 + (high - h0) * c - (h0 - low) * d)
