"""Surfaces of a world's floor: regions (rectangles or polygons) each naming a surface, over
the floor's default surface.

A world file says it so::

    surface = "black_mat"          # the floor where no region says otherwise

    [[surface_region]]
    surface = "carpet"
    rect = [0.8, 0.2, 1.2, 0.9]     # xmin, ymin, xmax, ymax (m); or
    # points = [[x, y], ...]        # a polygon's vertices (m), in order
    layer = "both"                  # optional: "both" (default), "map" or "floor"

Rules, fixed so that every reader agrees:

- **Overlaps**: the region listed last wins (regions paint over the ones before them, as
  layers of tape on a floor); outside every region the floor's ``surface`` holds.
- **Layers**: the map (what the planner and the supervisor are told) and the floor (what
  the robot walks on) may differ. ``layer = "both"`` (the default) is on both; ``"map"`` is
  only on the map (the map says carpet where the floor is what lies under); ``"floor"`` is
  only on the floor (a patch the map does not know). The simulator walks on the floor
  layer; the planner plans on the map layer.
- A surface name is a non-empty word of letters, digits, ``_`` and ``-`` (as a gait
  library's ``surface``). ``""`` as the floor's surface means the robot's default surface
  (its only one for the paper's robot).

Which names are valid depends on the robot's gait libraries: :func:`check_surfaces` refuses
a world naming a surface the libraries do not have, naming the ones they do.
"""

from __future__ import annotations

import enum
import re
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Layer",
    "SurfaceRegion",
    "SurfaceError",
    "surface_name",
    "region_from_table",
    "region_to_table",
    "surface_at",
    "surface_raster",
    "check_surfaces",
]

_NAME = re.compile(r"^[A-Za-z0-9_-]+$")


class SurfaceError(ValueError):
    """A surface region or name that is not valid; the text says where and why."""


class Layer(enum.StrEnum):
    """Where a region lies: on the map and the floor, on the map only, on the floor only."""

    BOTH = "both"
    MAP = "map"
    FLOOR = "floor"


def surface_name(value, where: str, empty_ok: bool = False) -> str:
    """``value`` checked as a surface name (see the module docstring)."""
    if not isinstance(value, str):
        raise SurfaceError(f"{where}: a surface must be a string, got {value!r}")
    if value == "" and empty_ok:
        return value
    if not _NAME.fullmatch(value):
        raise SurfaceError(
            f"{where}: surface {value!r} is not a name (letters, digits, '_' and '-')"
        )
    return value


@dataclass(frozen=True)
class SurfaceRegion:
    """A region of the floor of one ``surface``: ``shape`` is a
    :class:`common.world.Obstacle` (a rotated rectangle) or :class:`common.world.Polygon`,
    ``layer`` a :class:`Layer`."""

    surface: str
    shape: object
    layer: Layer = Layer.BOTH

    def contains(self, x, y) -> np.ndarray:
        """Whether points (arrays) lie in the region."""
        return self.shape.contains(x, y)

    def corners(self) -> np.ndarray:
        """The region's outline (n, 2), in order."""
        return self.shape.corners()

    def on(self, layer: str) -> bool:
        """Whether the region is part of ``layer`` (``"map"`` or ``"floor"``)."""
        return self.layer == Layer.BOTH or self.layer == layer


def region_from_table(t, where: str) -> SurfaceRegion:
    """A ``[[surface_region]]`` table of a world file as a region (raises SurfaceError)."""
    from common.world import Obstacle, WorldError, _num, _polygon

    if not isinstance(t, dict):
        raise SurfaceError(f"{where}: must be a table")
    extra = set(t) - {"surface", "rect", "points", "layer"}
    if extra:
        raise SurfaceError(
            f"{where}: unknown keys {sorted(extra)} (use surface, rect or points, layer)"
        )
    if "surface" not in t:
        raise SurfaceError(f"{where}: missing 'surface' (the surface's name)")
    name = surface_name(t["surface"], where)
    layer = t.get("layer", "both")
    if layer not in tuple(Layer):
        raise SurfaceError(
            f"{where}: 'layer' must be one of {[v.value for v in Layer]}, got {layer!r}"
        )
    if ("rect" in t) == ("points" in t):
        raise SurfaceError(
            f"{where}: give exactly one of 'rect' [xmin, ymin, xmax, ymax] or 'points'"
        )
    try:
        if "rect" in t:
            r = t["rect"]
            if not isinstance(r, list) or len(r) != 4:
                raise SurfaceError(
                    f"{where}: 'rect' must be [xmin, ymin, xmax, ymax] (m), got {r!r}"
                )
            x0, y0, x1, y1 = (_num({"v": v}, "v", f"{where}: 'rect'") for v in r)
            if not (x1 > x0 and y1 > y0):
                raise SurfaceError(f"{where}: 'rect' needs xmax > xmin and ymax > ymin, got {r!r}")
            shape = Obstacle((x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 2, (y1 - y0) / 2, 0.0)
        else:
            shape = _polygon(t["points"], where)
    except WorldError as e:
        raise SurfaceError(str(e)) from None
    return SurfaceRegion(name, shape, Layer(layer))


def region_to_table(r: SurfaceRegion) -> dict:
    """The ``[[surface_region]]`` table of ``r`` (loads back to the same region)."""
    from common.world import Obstacle

    t: dict = {"surface": r.surface}
    s = r.shape
    if isinstance(s, Obstacle) and s.angle == 0.0:
        t["rect"] = [s.cx - s.half_w, s.cy - s.half_h, s.cx + s.half_w, s.cy + s.half_h]
    else:
        t["points"] = [[float(x), float(y)] for x, y in r.corners()]
    if r.layer != Layer.BOTH:
        t["layer"] = r.layer.value
    return t


def _labels(floor: str, regions: Iterable[SurfaceRegion], layer: str) -> list[str]:
    names = [floor]
    for r in regions:
        if r.on(layer) and r.surface not in names:
            names.append(r.surface)
    return names


def surface_raster(floor: str, regions, layer: str, x, y) -> tuple[list[str], np.ndarray]:
    """The surface at points ``x``, ``y`` (arrays) on ``layer``: ``(names, index)`` where
    ``names[index[k]]`` is point k's surface (``names[0]`` is the floor's). Vectorized, so
    that a planner labels every cell of its grid in one call."""
    regions = list(regions)
    names = _labels(floor, regions, layer)
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    index = np.zeros(x.shape, dtype=np.int16)
    for r in regions:  # in file order: the last region containing a point wins
        if r.on(layer):
            index[r.contains(x, y)] = names.index(r.surface)
    return names, index


def surface_at(floor: str, regions, layer: str, x: float, y: float) -> str:
    """The surface at one point ``(x, y)`` on ``layer`` (the last region containing it)."""
    for r in reversed(list(regions)):
        if r.on(layer) and bool(r.contains(x, y)):
            return r.surface
    return floor


def check_surfaces(names: Iterable[str], known: Iterable[str], where: str, robot: str = "") -> None:
    """Raise SurfaceError when a name in ``names`` (a world's surfaces, ``""`` skipped) is
    not in ``known`` (the surfaces of the robot's gait libraries), naming both."""
    known = list(known)
    bad = sorted({n for n in names if n and n not in known})
    if bad:
        who = f"robot {robot!r}'s" if robot else "the"
        raise SurfaceError(
            f"{where}: unknown surface{'s' if len(bad) > 1 else ''} {', '.join(map(repr, bad))}: "
            f"{who} gait libraries have {', '.join(map(repr, known)) or 'no named surface'}"
        )
