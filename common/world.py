"""Obstacle worlds: floor size, obstacles, start, goal and acceptance radius.

Frames and units: world metres, x right, y up, theta counter-clockwise from +x. The shipped
worlds keep the reference data's frame: origin at the bottom-left corner of the 1920x1080
reference image, 1.06314 mm per pixel, so the floor is 2.0412 m x 1.1482 m.

Obstacles are rotated rectangles (centre, half-extents, angle), polygons (vertices) and/or
an occupancy grid (in a world file: a binary obstacle image with metres per cell and
origin).
Grids are stored bottom row first: cell (row i, col j) covers
``x in [origin_x + j*res, origin_x + (j+1)*res)`` and ``y in [origin_y + i*res, ...)``.

A world may also say what the floor is made of: a default ``surface`` and
``[[surface_region]]`` rectangles or polygons each naming a surface, on the map, on the floor or
both (:mod:`common.world_surfaces` has the format and the rules).

World files are TOML (``worlds/world1.toml``); :func:`load_world` takes a path or a shipped
world's name. Nothing here knows about the bus beyond converting to and from
:class:`common.messages.World`.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from common import messages, shipped, toml_file
from common.world_surfaces import (
    Layer,
    SurfaceError,
    SurfaceRegion,
    region_from_table,
    region_to_table,
    surface_at,
    surface_name,
    surface_raster,
)

__all__ = [
    "WorldError",
    "Obstacle",
    "Polygon",
    "Grid",
    "WorldMap",
    "SurfaceRegion",
    "load_world",
    "WORLDS_DIR",
    "MM_PER_PX",
]

WORLDS_DIR = Path(__file__).resolve().parent.parent / "worlds"
MM_PER_PX = 1.06314  # scale of the reference images


class WorldError(ValueError):
    """A world file or message that is not valid; the text names the file and field."""


@dataclass(frozen=True)
class Obstacle:
    """A rotated rectangle: centre (m), half-extents (m), angle (rad, CCW)."""

    cx: float
    cy: float
    half_w: float
    half_h: float
    angle: float = 0.0

    def contains(self, x, y, margin: float = 0.0):
        """Whether points (arrays) lie inside the rectangle grown by ``margin`` metres."""
        dx = np.asarray(x, dtype=float) - self.cx
        dy = np.asarray(y, dtype=float) - self.cy
        c, s = math.cos(self.angle), math.sin(self.angle)
        u = c * dx + s * dy
        v = -s * dx + c * dy
        return (np.abs(u) <= self.half_w + margin) & (np.abs(v) <= self.half_h + margin)

    def distance(self, x, y):
        """Euclidean distance (m) from points to the rectangle (0 inside)."""
        dx = np.asarray(x, dtype=float) - self.cx
        dy = np.asarray(y, dtype=float) - self.cy
        c, s = math.cos(self.angle), math.sin(self.angle)
        u = np.abs(c * dx + s * dy) - self.half_w
        v = np.abs(-s * dx + c * dy) - self.half_h
        return np.hypot(np.maximum(u, 0.0), np.maximum(v, 0.0))

    def corners(self) -> np.ndarray:
        """The four corners (4, 2), counter-clockwise."""
        c, s = math.cos(self.angle), math.sin(self.angle)
        local = np.array(
            [
                [-self.half_w, -self.half_h],
                [self.half_w, -self.half_h],
                [self.half_w, self.half_h],
                [-self.half_w, self.half_h],
            ]
        )
        rot = np.array([[c, -s], [s, c]])
        return local @ rot.T + [self.cx, self.cy]


@dataclass(frozen=True)
class Polygon:
    """A polygon obstacle: vertices (m) in order, either winding, not self-intersecting.
    Same interface as :class:`Obstacle` (``contains``, ``distance``, ``corners``)."""

    points: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        if len(self.points) < 3:
            raise WorldError(f"a polygon needs at least 3 vertices, got {len(self.points)}")
        pts = np.asarray(self.points, dtype=float)
        if pts.shape != (len(self.points), 2) or not np.all(np.isfinite(pts)):
            raise WorldError("polygon vertices must be finite [x, y] pairs")
        x, y = pts[:, 0], pts[:, 1]
        area = 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
        if abs(area) < 1e-12:
            raise WorldError("polygon has zero area (its vertices are collinear)")

    def contains(self, x, y, margin: float = 0.0):
        """Whether points (arrays) lie inside the polygon or within ``margin`` metres of it."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        inside = self._inside(x, y)
        if margin > 0:
            inside |= self._edge_distance(x, y) <= margin
        return inside

    def distance(self, x, y):
        """Euclidean distance (m) from points to the polygon (0 inside)."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        return np.where(self._inside(x, y), 0.0, self._edge_distance(x, y))

    def _inside(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        inside = np.zeros(x.shape, dtype=bool)
        pts = self.points
        for k in range(len(pts)):  # even-odd rule: count edge crossings of a ray along +x
            (x0, y0), (x1, y1) = pts[k - 1], pts[k]
            if y0 == y1:
                continue
            crosses = (y0 > y) != (y1 > y)
            at = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
            inside ^= crosses & (x < at)
        return inside

    def _edge_distance(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Distance to the nearest edge (inside or out)."""
        d = np.full(x.shape, np.inf)
        pts = self.points
        for k in range(len(pts)):
            (x0, y0), (x1, y1) = pts[k - 1], pts[k]
            ex, ey = x1 - x0, y1 - y0
            t = np.clip(((x - x0) * ex + (y - y0) * ey) / (ex * ex + ey * ey), 0.0, 1.0)
            d = np.minimum(d, np.hypot(x - (x0 + t * ex), y - (y0 + t * ey)))
        return d

    def corners(self) -> np.ndarray:
        """The vertices (n, 2)."""
        return np.array(self.points, dtype=float)


@dataclass
class Grid:
    """An occupancy grid (bool array, bottom row first) with its resolution and origin."""

    occupied: np.ndarray
    resolution: float
    origin_x: float = 0.0
    origin_y: float = 0.0

    def cell_of(self, x, y):
        """(row, col) integer indices of points; may be out of range."""
        col = np.floor((np.asarray(x, dtype=float) - self.origin_x) / self.resolution)
        row = np.floor((np.asarray(y, dtype=float) - self.origin_y) / self.resolution)
        return row.astype(int), col.astype(int)

    def contains(self, x, y):
        """Whether points fall in occupied cells (outside the grid counts as free)."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        row, col = self.cell_of(x, y)
        h, w = self.occupied.shape
        inside = (row >= 0) & (row < h) & (col >= 0) & (col < w)
        out = np.zeros(np.shape(row), dtype=bool)
        out[inside] = self.occupied[row[inside], col[inside]]
        return out


@dataclass
class WorldMap:
    """A scenario: floor of ``width`` x ``height`` metres with obstacles, start and goal."""

    name: str
    width: float
    height: float
    obstacles: list[Obstacle | Polygon] = field(default_factory=list)
    grid: Grid | None = None
    start: tuple[float, float, float] | None = None
    goal: tuple[float, float] | None = None
    goal_radius: float = 0.05
    dilation: float = 0.0  # m; the authors grew obstacles by 50 mm for planning
    description: str = ""
    path: str = ""
    surface: str = ""  # the floor's surface outside every region ("": the robot's default)
    surfaces: list[SurfaceRegion] = field(default_factory=list)  # later regions win

    # -- surfaces (common.world_surfaces) ---------------------------------------------------
    @property
    def has_surfaces(self) -> bool:
        """Whether the world names any surface (a floor surface or a region)."""
        return bool(self.surface or self.surfaces)

    def surface_names(self, layer: str = "map") -> list[str]:
        """The surfaces of ``layer`` (``"map"`` or ``"floor"``), the floor's first."""
        return surface_raster(self.surface, self.surfaces, layer, [], [])[0]

    def all_surface_names(self) -> list[str]:
        """Every surface the world names, on either layer, the floor's first."""
        names = self.surface_names("map")
        return names + [n for n in self.surface_names("floor") if n not in names]

    def surface_at(self, x: float, y: float, layer: str = "map") -> str:
        """The surface at ``(x, y)``: on the map (what the planner is told) or on the floor
        (what the robot walks on, ``layer="floor"``)."""
        return surface_at(self.surface, self.surfaces, layer, x, y)

    def surface_index(self, x, y, layer: str = "map") -> tuple[list[str], np.ndarray]:
        """Surfaces at points (arrays): ``(names, index)``, point k on ``names[index[k]]``."""
        return surface_raster(self.surface, self.surfaces, layer, x, y)

    def in_obstacle(self, x, y, margin: float = 0.0):
        """Whether points lie in an obstacle (grown by ``margin``) or off the floor."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        hit = (x < 0) | (y < 0) | (x > self.width) | (y > self.height)
        for ob in self.obstacles:
            hit = hit | ob.contains(x, y, margin)
        if self.grid is not None:
            hit = hit | self.grid.contains(x, y)
        return hit

    def clearance(self, x, y):
        """Distance (m) from points to the nearest rectangle or polygon (grids not counted)."""
        x = np.asarray(x, dtype=float)
        d = np.full(np.shape(x), np.inf)
        for ob in self.obstacles:
            d = np.minimum(d, ob.distance(x, y))
        return d

    def rasterize(self, resolution: float, margin: float = 0.0) -> Grid:
        """Occupancy grid of the floor at ``resolution`` m per cell (cell centres tested).

        Only obstacles are marked, not the floor's edge (unlike :meth:`in_obstacle`).
        """
        if resolution <= 0:
            raise WorldError(f"world {self.name!r}: resolution must be > 0, got {resolution}")
        nx = max(1, int(math.ceil(self.width / resolution)))
        ny = max(1, int(math.ceil(self.height / resolution)))
        xs = (np.arange(nx) + 0.5) * resolution
        ys = (np.arange(ny) + 0.5) * resolution
        X, Y = np.meshgrid(xs, ys)
        occ = np.zeros((ny, nx), dtype=bool)
        for ob in self.obstacles:
            occ |= ob.contains(X, Y, margin)
        if self.grid is not None:
            occ |= self.grid.contains(X, Y)
        return Grid(occ, resolution, 0.0, 0.0)

    # -- messages ---------------------------------------------------------------------------
    def to_message(self) -> messages.World:
        grid = None
        if self.grid is not None:
            g = self.grid
            h, w = g.occupied.shape
            grid = messages.Grid(
                resolution=g.resolution,
                origin_x=g.origin_x,
                origin_y=g.origin_y,
                width=w,
                height=h,
                data=np.ascontiguousarray(g.occupied, dtype=np.uint8).tobytes(),
            )
        return messages.World(
            name=self.name,
            width=self.width,
            height=self.height,
            obstacles=[
                messages.Rect(o.cx, o.cy, o.half_w, o.half_h, o.angle)
                for o in self.obstacles
                if isinstance(o, Obstacle)
            ],
            polygons=[
                messages.Polygon([list(p) for p in o.points])
                for o in self.obstacles
                if isinstance(o, Polygon)
            ],
            grid=grid,
            start=list(self.start) if self.start is not None else None,
            goal=list(self.goal) if self.goal is not None else None,
            goal_radius=self.goal_radius,
            surface=self.surface,
            surfaces=[
                messages.SurfaceArea(
                    surface=r.surface,
                    points=[[float(x), float(y)] for x, y in r.corners()],
                    layer=messages.SurfaceLayer(r.layer.value),
                )
                for r in self.surfaces
            ],
        )

    @classmethod
    def from_message(cls, msg: messages.World) -> WorldMap:
        grid = None
        if msg.grid is not None:
            g = msg.grid
            occ = np.frombuffer(g.data, dtype=np.uint8).reshape(g.height, g.width) != 0
            grid = Grid(occ, g.resolution, g.origin_x, g.origin_y)
        return cls(
            name=msg.name,
            width=msg.width,
            height=msg.height,
            obstacles=[Obstacle(r.cx, r.cy, r.half_w, r.half_h, r.angle) for r in msg.obstacles]
            + [
                _polygon(p.points, f"world message, polygon #{i + 1}")
                for i, p in enumerate(msg.polygons)
            ],
            grid=grid,
            start=tuple(msg.start) if msg.start is not None else None,
            goal=tuple(msg.goal) if msg.goal is not None else None,
            goal_radius=msg.goal_radius,
            surface=msg.surface,
            surfaces=[
                SurfaceRegion(
                    a.surface,
                    _polygon(a.points, f"world message, surface area #{i + 1}"),
                    Layer(a.layer.value),
                )
                for i, a in enumerate(msg.surfaces)
            ],
        )

    # -- files ------------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write the world as a TOML file; an occupancy grid goes beside it as a PNG
        (``<stem>_grid.png``, obstacles white on black, as in the reference images) that the
        file's ``[grid]`` refers to."""
        path = Path(path)
        image = None
        if self.grid is not None:
            import cv2

            image = path.with_name(path.stem + "_grid.png")
            # Image row 0 is the top of the floor: the grid's last row.
            pixels = np.where(self.grid.occupied[::-1], 255, 0).astype(np.uint8)
            if not cv2.imwrite(str(image), pixels):
                raise WorldError(f"cannot write the grid image {image}")
        return toml_file.write_text(path, self.to_toml(grid_image=image.name if image else None))

    def to_toml(self, grid_image: str | None = None) -> str:
        """The world file's text; with a grid, ``grid_image`` names its image file (see
        :meth:`save`, which writes both)."""
        if self.grid is not None and grid_image is None:
            raise WorldError(
                f"world {self.name!r} has an occupancy grid, which a TOML file holds as an "
                f"image: use save(), which writes both"
            )
        data: dict = {"name": self.name}
        if self.description:
            data["description"] = self.description
        data["width"] = self.width
        data["height"] = self.height
        if self.start is not None:
            data["start"] = [float(v) for v in self.start]
        if self.goal is not None:
            data["goal"] = [float(v) for v in self.goal]
        data["goal_radius"] = self.goal_radius
        data["dilation"] = self.dilation
        boxes = [o for o in self.obstacles if not isinstance(o, Polygon)]
        polygons = [o for o in self.obstacles if isinstance(o, Polygon)]
        # The loader reads every [[obstacle]] before the [[polygon]]s: write them so.
        if boxes:
            data["obstacle"] = [
                {"cx": o.cx, "cy": o.cy, "half_w": o.half_w, "half_h": o.half_h, "angle": o.angle}
                for o in boxes
            ]
        if polygons:
            data["polygon"] = [{"points": [[x, y] for x, y in o.points]} for o in polygons]
        if self.surface:
            data["surface"] = self.surface
        if self.surfaces:
            data["surface_region"] = [region_to_table(r) for r in self.surfaces]
        if self.grid is not None:
            g = self.grid
            data["grid"] = {
                "image": grid_image,
                "resolution": g.resolution,
                "origin": [g.origin_x, g.origin_y],
                "occupied": "bright",
            }
        return toml_file.dumps(
            data, "terresoro world: metres and radians, origin at the floor's bottom-left corner."
        )


def _num(t: dict, key: str, where: str, default=None) -> float:
    v = t.get(key, default)
    if v is None:
        raise WorldError(f"{where}: missing '{key}'")
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise WorldError(f"{where}: '{key}' must be a finite number, got {v!r}")
    return float(v)


def _vec(t: dict, key: str, n: int, where: str):
    v = t.get(key)
    if v is None:
        return None
    if not isinstance(v, list) or len(v) != n:
        raise WorldError(f"{where}: '{key}' must be a list of {n} numbers, got {v!r}")
    return tuple(_num({"v": x}, "v", f"{where}: '{key}'") for x in v)


def _polygon(points, where: str) -> Polygon:
    if not isinstance(points, list) or len(points) < 3:
        raise WorldError(f"{where}: 'points' must be a list of at least 3 [x, y] vertices")
    verts = []
    for k, v in enumerate(points):
        if not isinstance(v, list) or len(v) != 2:
            raise WorldError(f"{where}: vertex #{k + 1} must be [x, y], got {v!r}")
        verts.append(tuple(_num({"v": c}, "v", f"{where}: vertex #{k + 1}") for c in v))
    try:
        return Polygon(tuple(verts))
    except WorldError as e:
        raise WorldError(f"{where}: {e}") from None


def _grid_image(t, base: Path, where: str) -> Grid:
    """The ``[grid]`` table: a binary obstacle image with metres per pixel and origin."""
    import cv2

    w = f"{where}, [grid]"
    if not isinstance(t, dict):
        raise WorldError(f"{w}: must be a table")
    extra = set(t) - {"image", "resolution", "origin", "occupied"}
    if extra:
        raise WorldError(f"{w}: unknown keys {sorted(extra)}")
    name = t.get("image")
    if not isinstance(name, str) or not name:
        raise WorldError(f"{w}: 'image' must name an image file (relative to the world file)")
    res = _num(t, "resolution", w)
    if res <= 0:
        raise WorldError(f"{w}: 'resolution' must be > 0 (metres per pixel)")
    origin = _vec(t, "origin", 2, w) or (0.0, 0.0)
    occupied = t.get("occupied", "bright")
    if occupied not in ("dark", "bright"):
        raise WorldError(f'{w}: \'occupied\' must be "dark" or "bright", got {occupied!r}')
    path = (base / name) if not Path(name).is_absolute() else Path(name)
    if not path.is_file():
        raise WorldError(f"{w}: image {path} not found")
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise WorldError(f"{w}: {path} is not an image OpenCV can read")
    occ = img > 127 if occupied == "bright" else img <= 127
    # Image row 0 is the top of the floor; grids are stored bottom row first.
    return Grid(np.ascontiguousarray(occ[::-1]), res, origin[0], origin[1])


def load_world(name_or_path: str | Path = "world1") -> WorldMap:
    """Load a world from a TOML file, or a shipped world by name (``world1`` .. ``world4``).

    Raises WorldError naming the file and what is wrong.
    """
    p = shipped.resolve(name_or_path, WORLDS_DIR, ".toml", "world", WorldError)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as e:
        raise WorldError(f"world file {p} is not valid TOML: {e}") from None
    except OSError as e:
        raise WorldError(f"cannot read world file {p}: {e.strerror or e}") from None
    where = f"world file {p}"
    known = {"name", "description", "width", "height", "start", "goal", "goal_radius"}
    known |= {"dilation", "obstacle", "polygon", "grid", "surface", "surface_region"}
    unknown = set(data) - known
    if unknown:
        raise WorldError(f"{where}: unknown keys {sorted(unknown)}")
    width = _num(data, "width", where)
    height = _num(data, "height", where)
    if width <= 0 or height <= 0:
        raise WorldError(f"{where}: width and height must be > 0")
    obstacles = []
    for i, t in enumerate(data.get("obstacle", [])):
        w = f"{where}, obstacle #{i + 1}"
        if not isinstance(t, dict):
            raise WorldError(f"{w}: must be a table")
        extra = set(t) - {"cx", "cy", "half_w", "half_h", "angle"}
        if extra:
            raise WorldError(f"{w}: unknown keys {sorted(extra)}")
        ob = Obstacle(
            _num(t, "cx", w),
            _num(t, "cy", w),
            _num(t, "half_w", w),
            _num(t, "half_h", w),
            _num(t, "angle", w, 0.0),
        )
        if ob.half_w <= 0 or ob.half_h <= 0:
            raise WorldError(f"{w}: half_w and half_h must be > 0")
        obstacles.append(ob)
    polygons = data.get("polygon", [])
    if not isinstance(polygons, list):
        raise WorldError(f"{where}: 'polygon' must be an array of tables ([[polygon]])")
    for i, t in enumerate(polygons):
        w = f"{where}, polygon #{i + 1}"
        if not isinstance(t, dict):
            raise WorldError(f"{w}: must be a table")
        extra = set(t) - {"points"}
        if extra:
            raise WorldError(f"{w}: unknown keys {sorted(extra)}")
        obstacles.append(_polygon(t.get("points"), w))
    grid = _grid_image(data["grid"], p.parent, where) if "grid" in data else None
    goal_radius = _num(data, "goal_radius", where, 0.05)
    if goal_radius <= 0:
        raise WorldError(f"{where}: goal_radius must be > 0")
    surface, regions = _surfaces(data, where)
    return WorldMap(
        name=str(data.get("name", p.stem)),
        width=width,
        height=height,
        obstacles=obstacles,
        grid=grid,
        start=_vec(data, "start", 3, where),
        goal=_vec(data, "goal", 2, where),
        goal_radius=goal_radius,
        dilation=_num(data, "dilation", where, 0.0),
        description=str(data.get("description", "")),
        path=str(p),
        surface=surface,
        surfaces=regions,
    )


def _surfaces(data: dict, where: str) -> tuple[str, list[SurfaceRegion]]:
    """The floor's ``surface`` and the ``[[surface_region]]`` tables of a world file."""
    tables = data.get("surface_region", [])
    if not isinstance(tables, list):
        raise WorldError(
            f"{where}: 'surface_region' must be an array of tables ([[surface_region]])"
        )
    try:
        floor = surface_name(data.get("surface", ""), f"{where}: 'surface'", empty_ok=True)
        regions = [
            region_from_table(t, f"{where}, surface_region #{i + 1}") for i, t in enumerate(tables)
        ]
    except SurfaceError as e:
        raise WorldError(str(e)) from None
    if regions and not floor:
        raise WorldError(
            f"{where}: a world with [[surface_region]]s must name the floor's 'surface' "
            f"(what lies outside every region)"
        )
    return floor, regions
