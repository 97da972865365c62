"""How a world's surfaces look in every figure and in the Foxglove scene: one fixed colour
per surface name, and one way to draw each layer, so that ``terresoro plan --png``,
``terresoro log plot``, the demo figure and the 3D view agree.

- **colour**: :data:`SURFACE_COLORS` for the shipped surfaces (the three-limb robot's real
  ones, the four-limb robot's synthetic ones); any other name gets a colour of
  :data:`_PALETTE` picked by a checksum of the name (the same on every run and machine);
- **layer ``both``** (map and floor agree): filled with the colour (see-through), a thin
  outline of the same colour; legend: the surface's name;
- **layer ``map``** (only the map says so: the map is wrong there): hatched ``//`` in the
  colour, not filled; legend "map says X";
- **layer ``floor``** (only the floor is so: the map does not know): filled, with a dashed
  outline; legend "floor is X, map does not know";
- the floor's own surface (outside every region) fills the floor (figures without a cost
  map under them) and has its legend entry "floor: X".

Regions are drawn in file order, so the one listed last lies on top, as it wins
(:mod:`common.world_surfaces`). A world that names no surface draws nothing at all: its
figures are pixel for pixel what they were.
"""

from __future__ import annotations

import zlib

__all__ = [
    "SURFACE_COLORS",
    "surface_color",
    "surface_rgba",
    "surface_label",
    "draw_surfaces",
]

SURFACE_COLORS: dict[str, str] = {
    # the three-limb robot's real surfaces
    "black_mat": "#555555",  # grey: a black mat, drawn light enough to see paths on it
    "whiteboard": "#8fb8d8",  # pale steel blue: a white board, drawn visible on white
    "carpet": "#b07a3c",  # brown
    # the four-limb robot's synthetic surfaces (agents/sim/floor.py)
    "default": "#cdbf8a",  # sand
    "slippery": "#3cc0b4",  # teal
    "lopsided": "#9a7fd1",  # lavender
    "rough": "#6b8e23",  # olive: a grippy floor (the four-limb robot goes 2.2x as far)
}
# Colours for any other surface name (none red: obstacles are red).
_PALETTE = ("#6b8e23", "#4682b4", "#d2a000", "#8b5a8b", "#2e8b57", "#cd853f", "#708090")
FILL_ALPHA = 0.35


def surface_color(name: str) -> str:
    """The colour (``#rrggbb``) of surface ``name``, the same in every figure."""
    if name in SURFACE_COLORS:
        return SURFACE_COLORS[name]
    return _PALETTE[zlib.crc32(name.encode("utf-8")) % len(_PALETTE)]


def surface_rgba(name: str, alpha: float = 1.0) -> tuple[float, float, float, float]:
    """The colour of ``name`` as (r, g, b, a) in 0..1 (Foxglove's colours)."""
    h = surface_color(name).lstrip("#")
    r, g, b = (int(h[k : k + 2], 16) / 255.0 for k in (0, 2, 4))
    return (r, g, b, float(alpha))


def surface_label(surface: str, layer: str) -> str:
    """The legend entry of a region of ``surface`` on ``layer`` (module doc)."""
    if layer == "map":
        return f"map says {surface}"
    if layer == "floor":
        return f"floor is {surface}, map does not know"
    return surface


def _areas(world):
    """(floor surface, [(surface, points (n, 2), layer)], width, height) of a
    :class:`common.world.WorldMap` or a ``World`` message."""
    from common import messages

    if isinstance(world, messages.World):
        areas = [
            (a.surface, [tuple(p) for p in a.points], str(a.layer.value)) for a in world.surfaces
        ]
    else:
        areas = [
            (r.surface, [tuple(p) for p in r.corners()], r.layer.value) for r in world.surfaces
        ]
    return world.surface, areas, world.width, world.height


def draw_surfaces(ax, world, *, fill_floor: bool = True, zorder: float = 0.5) -> list:
    """Draw ``world``'s surfaces on matplotlib axes ``ax`` (module doc) under everything
    at ``zorder`` and above; ``fill_floor=False`` leaves the floor's own surface unfilled (a
    cost map lies under it) but keeps its legend entry. Returns the artists (none for a
    world that names no surface)."""
    from matplotlib.patches import Polygon, Rectangle

    floor, areas, width, height = _areas(world)
    if not floor and not areas:
        return []
    out, seen = [], set()

    def label(text):
        if text in seen:
            return None
        seen.add(text)
        return text

    if floor:
        c = surface_color(floor)
        if fill_floor:
            rect = Rectangle((0.0, 0.0), width, height, facecolor=c, alpha=FILL_ALPHA,
                             edgecolor="none", zorder=zorder, label=label(f"floor: {floor}"))  # fmt: skip
            out.append(ax.add_patch(rect))
        else:  # a legend entry only: a rectangle of no size
            rect = Rectangle((0.0, 0.0), 0.0, 0.0, facecolor=c, alpha=FILL_ALPHA,
                             edgecolor="none", zorder=zorder, label=label(f"floor: {floor}"))  # fmt: skip
            out.append(ax.add_patch(rect))
    for k, (surface, points, layer) in enumerate(areas):
        c = surface_color(surface)
        z = zorder + 0.01 * (k + 1)  # the last region on top
        text = label(surface_label(surface, layer))
        if layer == "map":
            patch = Polygon(points, closed=True, fill=False, hatch="//", edgecolor=c, lw=1.2,
                            zorder=z, label=text)  # fmt: skip
        elif layer == "floor":
            patch = Polygon(points, closed=True, facecolor=surface_rgba(surface, FILL_ALPHA),
                            edgecolor=c, lw=1.6, linestyle="--", zorder=z, label=text)  # fmt: skip
        else:
            patch = Polygon(points, closed=True, facecolor=surface_rgba(surface, FILL_ALPHA),
                            edgecolor=c, lw=0.8, zorder=z, label=text)  # fmt: skip
        out.append(ax.add_patch(patch))
    return out
