"""The map's surface under every cost-map cell, as the planner sees it (issue 22).

A world may name what its floor is made of (:mod:`common.world_surfaces`); the planner plans
on the **map** layer. :func:`surface_map` rasterizes it once per world at the cost map's cell
centres: ``names[index[row, col]]`` is a cell's surface. Two things are read from it:

- **which library predicts a lattice step**: the one of the surface of the cell where the
  step starts (:class:`agents.planner.lattice.SurfacePrimitives`);
- **how slow a cell is** for the cost-to-go (:meth:`SurfaceMap.slowness`): a surface's speed
  ``v_s`` is the fastest of its translation gaits, ``|(dx, dy)| / Q`` per cycle
  (:func:`surface_speed`), and a cell of surface ``s`` costs ``v_max / v_s`` times its length,
  ``v_max`` the fastest surface of the map. C_go is then the time to the goal at ``v_max``
  in metres, never more than the time the lattice can do it in: the wavefront stays a
  consistent heuristic, and with one surface every factor is 1 (today's C_go exactly).

**The identified surface** (``here``, the surface filter's answer) overrides the map where
the robot stands: the map's connected area (8-connected cells) of one surface that contains
the start's cell becomes ``here`` (:meth:`SurfaceMap.with_here`). The map is wrong there as
far as that area reaches; beyond it the map is trusted again. A world that names no surface
is one area: ``here`` is then the surface of the whole floor.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from agents.planner.costmap import CostMap
from common.gaits import GaitLibrary
from common.world import WorldMap

__all__ = ["SurfaceMap", "surface_map", "surface_speed", "uniform_map"]

_EIGHT = np.ones((3, 3), dtype=bool)  # 8-connected areas, as the wavefront's graph


def surface_speed(library: GaitLibrary) -> float:
    """``v_s`` (m/s): the fastest translation gait's distance per cycle over its period."""
    return max(float(np.hypot(t.mean[0], t.mean[1])) / t.period for t in library.translations)


@dataclass
class SurfaceMap:
    """The surface of every cell of one cost map: ``names[index[row, col]]``; ``index``
    None when every cell is ``names[0]``. ``key`` names the variant (None: the world's map;
    else the ``here`` override it came from) for the planner's caches."""

    names: list[str]
    index: np.ndarray | None
    key: tuple | None = None
    _areas: dict = field(default_factory=dict, repr=False)
    _variants: dict = field(default_factory=dict, repr=False)
    _present: list[int] | None = field(default=None, repr=False)

    @property
    def present(self) -> list[int]:
        """Indices into ``names`` of the surfaces that some cell has."""
        if self._present is None:
            if self.index is None:
                self._present = [0]
            else:
                self._present = [int(v) for v in np.unique(self.index)]
        return self._present

    @property
    def single(self) -> str | None:
        """The map's only surface, or None when it has several."""
        p = self.present
        return self.names[p[0]] if len(p) == 1 else None

    def surfaces(self) -> list[str]:
        """The surfaces some cell has, in ``names`` order."""
        return [self.names[k] for k in self.present]

    def cell_surface(self, row: int, col: int) -> int:
        """The index (into ``names``) of a cell's surface (the floor's off the grid)."""
        if self.index is None:
            return 0
        h, w = self.index.shape
        if 0 <= row < h and 0 <= col < w:
            return int(self.index[row, col])
        return 0

    def area(self, row: int, col: int) -> np.ndarray | None:
        """The connected area (H, W bool) of one surface that holds cell (row, col); None
        when every cell is one surface (the area is the whole map) or off the grid."""
        if self.index is None:
            return None
        h, w = self.index.shape
        if not (0 <= row < h and 0 <= col < w):
            return None
        k = int(self.index[row, col])
        labels = self._areas.get(k)
        if labels is None:
            labels, _ = ndimage.label(self.index == k, structure=_EIGHT)
            self._areas[k] = labels
        return labels == labels[row, col]

    def with_here(self, row: int, col: int, here: str) -> SurfaceMap:
        """This map with ``here`` over the connected area of one surface under cell
        (row, col) (module docstring); this map itself when it already says ``here`` there."""
        k = self.cell_surface(row, col)
        if self.names[k] == here:
            return self
        if self.index is None:  # one surface everywhere: the whole map is the area
            return SurfaceMap([here], None, ("here", here))
        area = self.area(row, col)
        if area is None:  # off the grid: nothing to override
            return self
        key = ("here", here, k, int(self._areas[k][row, col]))
        hit = self._variants.get(key)
        if hit is None:  # kept: a re-plan from the same area reuses it (and its C_go)
            names = list(self.names)
            if here not in names:
                names.append(here)
            index = self.index.copy()
            index[area] = names.index(here)
            hit = self._variants[key] = SurfaceMap(names, index, key)
        return hit

    def slowness(self, speeds: dict[str, float]) -> np.ndarray | None:
        """Per cell ``v_max / v_s`` (H, W), ``v_max`` the fastest surface on the map; None
        when every cell's factor is 1 (one surface, or surfaces equally fast). Kept per
        ``speeds`` (the same array for a re-plan, so its cost-to-go and tables are reused)."""
        memo = self._variants.setdefault("slowness", {})
        key = tuple(sorted(speeds.items()))
        if key not in memo:
            memo[key] = self._slowness(speeds)
        return memo[key]

    def _slowness(self, speeds: dict[str, float]) -> np.ndarray | None:
        present = self.present
        v = {k: float(speeds[self.names[k]]) for k in present}
        v_max = max(v.values())
        factor = np.ones(len(self.names))
        for k, vk in v.items():
            factor[k] = v_max / vk if vk > 0 else np.inf
        if self.index is None or all(factor[k] == 1.0 for k in present):
            return None
        return factor[self.index]


def uniform_map(surface: str) -> SurfaceMap:
    """A map of one surface everywhere."""
    return SurfaceMap([surface], None)


def surface_map(world: WorldMap, costmap: CostMap, floor: str) -> SurfaceMap:
    """The map layer's surface at every cell centre of ``costmap``; ``floor`` stands for the
    world's floor surface where it names none."""
    if not any(r.on("map") for r in world.surfaces):
        return uniform_map(world.surface or floor)
    h, w = costmap.shape
    xs, ys = costmap.centre_of(np.arange(h)[:, None], np.arange(w)[None, :])
    names, index = world.surface_index(xs, ys, "map")
    names = list(names)
    if not names[0]:
        names[0] = floor
    return SurfaceMap(names, index)
