"""Figures on matplotlib: the scene in the world frame (obstacles, start, goal circle), paths
and poses drawn on it, and saving a figure as PNG, PDF or SVG by its file's extension.

Used by ``terresoro plan --png``, ``terresoro plot`` and the demo's ``run.png``; draw your own
figures with the same pieces::

    from common.figures import new_figure, draw_world, draw_path, draw_goal, save_figure

    fig = new_figure(8, 5)
    ax = fig.add_subplot()
    draw_world(ax, world)                       # a WorldMap or a World message
    draw_goal(ax, world.goal, world.goal_radius)
    draw_path(ax, xy, color=COLORS["planned"], label="plan")
    ax.legend()
    save_figure(fig, "plan.pdf")                # .png, .pdf or .svg

No display is ever opened: figures are ``matplotlib.figure.Figure`` objects on the Agg canvas,
made without ``pyplot`` (which would pick a GUI backend and keep every figure alive in its
registry). matplotlib is imported inside the functions, so that importing this module (and
the agents that import it) costs nothing until something is drawn.

World coordinates are metres, x right, y up (the axes are set with equal aspect).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover - names for annotations only
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "COLORS",
    "FORMATS",
    "new_figure",
    "draw_world",
    "draw_goal",
    "draw_pose",
    "draw_path",
    "draw_points",
    "figure_format",
    "save_figure",
    "to_rgb",
    "data_to_pixel",
]

# The paper's colours (Fig. 5 and the planner figure): obstacles red, measured path cyan in
# the scene and blue against the plan, planned path maroon, abandoned plans pink, target green.
COLORS = {
    "obstacle": "#dc2828",
    "floor": "#000000",
    "goal": "#28aa3c",
    "start": "#ff8c00",
    "end": "#8c3296",
    "measured": "#00bed2",  # the measured path on the scene panel
    "executed": "#1e5ac8",  # the measured path against the planned one, gait switches
    "planned": "#801e14",
    "abandoned": "#ff69b4",
    "replan": "#dc2828",
    "heading": "#801e14",
    "note": "#969696",
}

# Output format by file extension (the only ones offered: what a paper or a web page takes).
FORMATS = {".png": "png", ".pdf": "pdf", ".svg": "svg"}


def new_figure(width: float = 8.0, height: float = 5.0, dpi: float = 150) -> Figure:
    """An empty figure of ``width`` x ``height`` inches at ``dpi`` on the Agg canvas, with
    constrained layout. Saved by :func:`save_figure` as a PNG of exactly
    ``round(width * dpi)`` x ``round(height * dpi)`` pixels."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if not (width > 0 and height > 0 and dpi > 0):
        raise ValueError(f"figure size must be positive, got {width} x {height} in at {dpi} dpi")
    fig = Figure(figsize=(width, height), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _world_map(world):
    """A :class:`common.world.WorldMap` from itself or from a ``World`` message."""
    from common import messages
    from common.world import WorldMap

    if isinstance(world, messages.World):
        return WorldMap.from_message(world)
    if isinstance(world, WorldMap):
        return world
    raise TypeError(f"draw_world needs a WorldMap or a World message, got {type(world).__name__}")


def draw_world(
    ax: Axes,
    world,
    *,
    color: str = COLORS["obstacle"],
    label: str | None = "obstacle",
    floor: bool = True,
    limits: bool = True,
    alpha: float = 1.0,
) -> list:
    """Draw a world's obstacles on ``ax``: rotated rectangles and polygons filled with
    ``color``, the occupancy grid's occupied cells in the same colour, and (``floor``) the
    floor's outline. ``world``: a :class:`common.world.WorldMap` or a ``World`` message.

    With ``limits`` the axes are set to the floor, equal aspect, labelled in metres. The
    first obstacle carries ``label`` for the legend. Returns the artists drawn.
    """
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Polygon, Rectangle

    w = _world_map(world)
    artists = []
    for ob in w.obstacles:
        patch = Polygon(
            ob.corners(),
            closed=True,
            facecolor=color,
            edgecolor="none",
            alpha=alpha,
            label=label if not artists else None,
            zorder=2,
        )
        artists.append(ax.add_patch(patch))
    if w.grid is not None:
        g = w.grid
        h, wd = g.occupied.shape
        cells = np.ma.masked_where(~g.occupied, np.ones(g.occupied.shape))
        extent = (
            g.origin_x,
            g.origin_x + wd * g.resolution,
            g.origin_y,
            g.origin_y + h * g.resolution,
        )
        artists.append(
            ax.imshow(
                cells,
                cmap=ListedColormap([color]),
                origin="lower",  # bottom row first, like the grid
                extent=extent,
                interpolation="nearest",
                alpha=alpha,
                zorder=2,
                label=label if not artists else None,
            )
        )
    if floor:
        artists.append(
            ax.add_patch(
                Rectangle(
                    (0.0, 0.0), w.width, w.height, fill=False, edgecolor=COLORS["floor"], lw=0.8
                )
            )
        )
    if limits:
        ax.set_xlim(0.0, w.width)
        ax.set_ylim(0.0, w.height)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    return artists


def draw_goal(
    ax: Axes,
    goal,
    radius: float,
    *,
    color: str = COLORS["goal"],
    label: str | None = "goal, acceptance circle",
) -> list:
    """The goal x_goal as an 'X' and its acceptance circle of radius delta_goal (m)."""
    from matplotlib.patches import Circle

    x, y = float(goal[0]), float(goal[1])
    (mark,) = ax.plot(
        [x], [y], linestyle="none", marker="x", ms=10, mew=2.5, color=color, label=label, zorder=5
    )
    ring = ax.add_patch(Circle((x, y), radius, fill=False, edgecolor=color, lw=1.8, zorder=5))
    return [mark, ring]


def draw_pose(
    ax: Axes,
    pose,
    *,
    color: str = COLORS["start"],
    label: str | None = None,
    length: float = 0.05,
) -> list:
    """A pose (x, y, theta) as a dot with an arrow ``length`` metres long along its heading."""
    x, y, t = (float(v) for v in pose[:3])
    (dot,) = ax.plot(
        [x], [y], linestyle="none", marker="o", ms=6, color=color, label=label, zorder=6
    )
    arrow = ax.annotate(
        "",
        xy=(x + length * np.cos(t), y + length * np.sin(t)),
        xytext=(x, y),
        arrowprops={"arrowstyle": "-|>", "color": color, "lw": 1.8, "shrinkA": 0, "shrinkB": 0},
        zorder=6,
    )
    return [dot, arrow]


def draw_path(
    ax: Axes,
    points,
    *,
    color: str = COLORS["planned"],
    label: str | None = None,
    width: float = 2.0,
    style: str = "-",
    zorder: float = 3,
    **line_kw,
):
    """A path through world points ``(N, >= 2)`` (extra columns, e.g. theta, are ignored).
    ``style`` is a matplotlib line style (``"-"``, ``":"``, ``"--"``); ``line_kw`` go to
    ``ax.plot`` (``alpha``, ``gid``...). Returns the line, or None for an empty path."""
    return _plot_xy(
        ax, points, linestyle=style, color=color, lw=width, label=label, zorder=zorder, **line_kw
    )


def draw_points(
    ax: Axes,
    points,
    *,
    color: str,
    label: str | None = None,
    size: float = 6.0,
    marker: str = "o",
    zorder: float = 4,
    **line_kw,
):
    """Markers at world points ``(N, >= 2)`` (gait switches, re-plans); ``line_kw`` go to
    ``ax.plot``. Returns the markers' line, or None when there are no points."""
    return _plot_xy(
        ax,
        points,
        linestyle="none",
        marker=marker,
        ms=size,
        color=color,
        label=label,
        zorder=zorder,
        **line_kw,
    )


def _plot_xy(ax: Axes, points, **kw):
    pts = np.asarray(points, dtype=float)
    if pts.size == 0:
        return None
    pts = pts.reshape(len(pts), -1)
    (line,) = ax.plot(pts[:, 0], pts[:, 1], **kw)
    return line


def figure_format(path: str | Path) -> str:
    """The format (``png``, ``pdf``, ``svg``) that ``path``'s extension names; ValueError
    naming the path otherwise (check an output name before long work)."""
    suffix = Path(path).suffix
    fmt = FORMATS.get(suffix.lower())
    if fmt is None:
        raise ValueError(
            f"{path}: unknown figure format {suffix or '(no extension)'!r}: "
            "name the file .png, .pdf or .svg"
        )
    return fmt


def _settle_layout(fig: Figure) -> None:
    """Compute the constrained layout and fix it, so that every later draw (a save in each
    format, :func:`to_rgb`, :func:`data_to_pixel`) puts the axes at the same place.

    With equal-aspect axes the constrained layout moves them a little at every draw; it is
    within a pixel after two (each costs about a draw), and without fixing it two saves of
    one figure would differ."""
    from matplotlib.layout_engine import ConstrainedLayoutEngine, TightLayoutEngine

    if not isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine | TightLayoutEngine):
        return  # no engine, or already fixed
    for _ in range(2):
        fig.draw_without_rendering()
    fig.set_layout_engine("none")


def save_figure(fig: Figure, path: str | Path) -> Path:
    """Write ``fig`` to ``path`` in the format its extension names (``.png``, ``.pdf`` or
    ``.svg``) at the figure's own size and dpi; create missing parent folders. The layout
    is fixed at the first save or :func:`to_rgb` (artists added later keep it).

    Raises ValueError for any other extension and OSError naming the path when it cannot be
    written. Returns the path."""
    path = Path(path)
    fmt = figure_format(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        _settle_layout(fig)
        fig.savefig(path, format=fmt, dpi="figure")
    except OSError as e:
        raise OSError(f"cannot write figure to {path}: {e.strerror or e}") from e
    return path


def to_rgb(fig: Figure) -> np.ndarray:
    """Render ``fig`` with Agg and return its pixels, ``(height, width, 3)`` uint8 RGB: the
    same pixels as the PNG :func:`save_figure` writes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    _settle_layout(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def data_to_pixel(ax: Axes, x, y) -> np.ndarray:
    """Where data points of ``ax`` fall in the image of :func:`to_rgb`: ``(N, 2)`` float
    (column, row), row 0 at the top. Valid once the figure has been drawn (layout done)."""
    xy = np.column_stack([np.atleast_1d(x), np.atleast_1d(y)]).astype(float)
    disp = ax.transData.transform(xy)
    height = ax.figure.bbox.height
    return np.column_stack([disp[:, 0], height - disp[:, 1]])
