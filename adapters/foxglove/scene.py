"""Bus messages -> Foxglove's 3D schemas: frame transforms, poses, scene entities, grids.

Frames: ``world`` (the floor, metres, z up out of the floor) and ``<robot>/base`` (the
hub, x along limb 1), linked by a ``foxglove.FrameTransform`` from each pose. Every
function here is pure: it takes our messages (or plain values) and returns
``foxglove.messages`` objects.
"""

from __future__ import annotations

from collections.abc import Sequence

from foxglove.messages import (
    ArrowPrimitive,
    Color,
    CubePrimitive,
    CylinderPrimitive,
    FrameTransform,
    Grid,
    LinePrimitive,
    LinePrimitiveLineType,
    PackedElementField,
    PackedElementFieldNumericType,
    Point3,
    Pose,
    PoseInFrame,
    Quaternion,
    SceneEntity,
    SceneEntityDeletion,
    SceneEntityDeletionType,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    TriangleListPrimitive,
    Vector2,
    Vector3,
)

from adapters.foxglove.geometry import HUB_RADIUS, limb_shapes, triangulate, yaw_quaternion
from common import messages as m
from common.surface_style import surface_label, surface_rgba

__all__ = [
    "WORLD_FRAME",
    "base_frame",
    "timestamp",
    "rgba",
    "pose_of",
    "transform",
    "pose_in_frame",
    "world_entities",
    "surface_entities",
    "goal_entity",
    "grid_message",
    "robot_entity",
    "plan_entities",
    "path_entity",
    "scene_update",
]

WORLD_FRAME = "world"
OBSTACLE_HEIGHT = 0.03  # m: obstacles drawn as 3 cm blocks
Z_PATH = 0.004  # m: paths float just above the floor so that it does not hide them

# Colours (r, g, b, a in 0..1), the simulator's where it has one.
FLOOR = (0.23, 0.24, 0.25, 1.0)
OBSTACLE = (0.94, 0.31, 0.67, 0.9)  # pink
GOAL = (0.16, 0.75, 0.24, 0.35)  # green, see-through: the acceptance circle
GOAL_MARK = (0.16, 0.75, 0.24, 1.0)
START = (0.9, 0.9, 0.9, 1.0)
HUB = (1.0, 0.55, 0.1, 1.0)  # orange
LIMB_RELAXED = (1.0, 0.75, 0.45, 1.0)
LIMB_CURLED = (0.85, 0.25, 0.1, 1.0)
MARKER = (0.2, 0.9, 1.0, 1.0)
PLAN = (0.2, 0.5, 1.0, 1.0)  # blue
ABANDONED = (0.6, 0.6, 0.65, 0.6)
MEASURED = (1.0, 0.85, 0.1, 1.0)  # yellow
TEXT = (1.0, 1.0, 1.0, 1.0)


def base_frame(robot: str) -> str:
    """The hub's frame of ``robot``."""
    return f"{robot}/base"


def timestamp(stamp: float) -> Timestamp:
    """A Foxglove timestamp of a bus ``stamp`` (Unix seconds; never negative)."""
    return Timestamp.from_epoch_secs(max(0.0, float(stamp)))


def rgba(c: tuple[float, float, float, float]) -> Color:
    return Color(r=c[0], g=c[1], b=c[2], a=c[3])


def pose_of(x: float, y: float, theta: float = 0.0, z: float = 0.0) -> Pose:
    """A Foxglove pose at (x, y, z) turned ``theta`` rad about +z."""
    qx, qy, qz, qw = yaw_quaternion(theta)
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=Quaternion(x=qx, y=qy, z=qz, w=qw))


def transform(msg: m.Pose, robot: str) -> FrameTransform:
    """``world`` -> ``<robot>/base`` from a measured pose."""
    qx, qy, qz, qw = yaw_quaternion(msg.theta)
    return FrameTransform(
        timestamp=timestamp(msg.stamp),
        parent_frame_id=WORLD_FRAME,
        child_frame_id=base_frame(robot),
        translation=Vector3(x=msg.x, y=msg.y, z=0.0),
        rotation=Quaternion(x=qx, y=qy, z=qz, w=qw),
    )


def pose_in_frame(msg: m.Pose | m.SimTruth) -> PoseInFrame:
    """A pose (measured or true) in the world frame, for the 3D and Plot panels."""
    return PoseInFrame(
        timestamp=timestamp(msg.stamp), frame_id=WORLD_FRAME, pose=pose_of(msg.x, msg.y, msg.theta)
    )


def _entity(stamp: float, frame: str, eid: str, **prims) -> SceneEntity:
    return SceneEntity(timestamp=timestamp(stamp), frame_id=frame, id=eid, **prims)


def _line(points, color, thickness, kind=LinePrimitiveLineType.LineStrip) -> LinePrimitive:
    return LinePrimitive(
        type=kind,
        pose=pose_of(0.0, 0.0),
        thickness=thickness,
        scale_invariant=True,  # pixels on screen, readable at any zoom
        points=[Point3(x=x, y=y, z=Z_PATH) for x, y in points],
        color=rgba(color),
    )


def _text(x: float, y: float, z: float, text: str, size: float = 14.0) -> TextPrimitive:
    return TextPrimitive(
        pose=pose_of(x, y, 0.0, z),
        billboard=True,
        font_size=size,
        scale_invariant=True,
        color=rgba(TEXT),
        text=text,
    )


def world_entities(world: m.World, stamp: float) -> list[SceneEntity]:
    """The floor, the obstacles (rectangles and polygons) and the start, in ``world``.

    The goal is its own entity (:func:`goal_entity`): it changes without the world. A world
    with surfaces adds the ``surfaces`` entity (:func:`surface_entities`); one without has
    exactly the one ``world`` entity.
    """
    floor = CubePrimitive(
        pose=pose_of(world.width / 2, world.height / 2, 0.0, -0.003),
        size=Vector3(x=world.width, y=world.height, z=0.006),
        color=rgba(FLOOR),
    )
    cubes = [floor]
    for r in world.obstacles:
        cubes.append(
            CubePrimitive(
                pose=pose_of(r.cx, r.cy, r.angle, OBSTACLE_HEIGHT / 2),
                size=Vector3(x=2 * r.half_w, y=2 * r.half_h, z=OBSTACLE_HEIGHT),
                color=rgba(OBSTACLE),
            )
        )
    triangles, lines = [], []
    for poly in world.polygons:
        pts = [(float(p[0]), float(p[1])) for p in poly.points]
        tris = triangulate(pts)
        if tris:
            triangles.append(
                TriangleListPrimitive(
                    pose=pose_of(0.0, 0.0, 0.0, OBSTACLE_HEIGHT),
                    points=[Point3(x=pts[i][0], y=pts[i][1], z=0.0) for t in tris for i in t],
                    color=rgba(OBSTACLE),
                )
            )
        lines.append(_line(pts, OBSTACLE[:3] + (1.0,), 2.0, LinePrimitiveLineType.LineLoop))
    arrows, texts = [], [_text(0.0, world.height, 0.02, world.name or "world", 12.0)]
    if world.start is not None:
        sx, sy, sth = world.start
        arrows.append(
            ArrowPrimitive(
                pose=pose_of(sx, sy, sth, 0.01),
                shaft_length=0.06,
                shaft_diameter=0.008,
                head_length=0.025,
                head_diameter=0.02,
                color=rgba(START),
            )
        )
        texts.append(_text(sx, sy, 0.05, "start", 12.0))
    return [
        _entity(
            stamp, WORLD_FRAME, "world", cubes=cubes, triangles=triangles, lines=lines,
            arrows=arrows, texts=texts,
        ),
        *surface_entities(world, stamp),
    ]  # fmt: skip


Z_SURFACE = 0.0004  # m: the surfaces lie on the floor, each region a little above the last
SURFACE_ALPHA = 0.75


def _dashes(pts, dash: float = 0.02) -> list[tuple[float, float]]:
    """The closed outline ``pts`` as dash segments (pairs of points, for a LineList)."""
    out = []
    for k in range(len(pts)):
        (x0, y0), (x1, y1) = pts[k - 1], pts[k]
        n = max(1, int(((x1 - x0) ** 2 + (y1 - y0) ** 2) ** 0.5 / dash))
        for i in range(0, n, 2):
            a, b = i / n, min(i + 1, n) / n
            out += [
                (x0 + a * (x1 - x0), y0 + a * (y1 - y0)),
                (x0 + b * (x1 - x0), y0 + b * (y1 - y0)),
            ]
    return out


def _hatch(pts, step: float = 0.03) -> list[tuple[float, float]]:
    """Diagonal hatch lines (x - y = c) clipped to the convex hull's bounding box, kept
    where their midpoint falls inside ``pts`` (pairs of points, for a LineList)."""
    from common.world import Polygon

    poly = Polygon(tuple(pts))
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    out = []
    c = min(xs) - max(ys)
    while c < max(xs) - min(ys):
        # the segment of x - y = c inside the bounding box, cut in short pieces
        y_lo, y_hi = max(min(ys), min(xs) - c), min(max(ys), max(xs) - c)
        if y_hi <= y_lo:
            c += step
            continue
        n = max(1, int((y_hi - y_lo) / step))
        for i in range(n):
            ya, yb = y_lo + (y_hi - y_lo) * i / n, y_lo + (y_hi - y_lo) * (i + 1) / n
            if poly.contains((ya + yb) / 2 + c, (ya + yb) / 2):
                out += [(ya + c, ya), (yb + c, yb)]
        c += step
    return out


def surface_entities(world: m.World, stamp: float) -> list[SceneEntity]:
    """The floor coloured per surface (``common/surface_style.py``'s colours): the floor's
    own surface over the whole floor, each region above it in file order (the last on
    top); a map-only region hatched, a floor-only region dashed, each with its label
    ("map says X", "floor is X, map does not know"). Empty for a world naming no surface."""
    if not world.surface and not world.surfaces:
        return []
    tris: list[TriangleListPrimitive] = []
    lines: list[LinePrimitive] = []
    texts: list[TextPrimitive] = []

    def fill(pts, surface: str, z: float) -> None:
        idx = triangulate(pts)
        if idx:
            tris.append(TriangleListPrimitive(
                pose=pose_of(0.0, 0.0, 0.0, z),
                points=[Point3(x=pts[i][0], y=pts[i][1], z=0.0) for t in idx for i in t],
                color=rgba(surface_rgba(surface, SURFACE_ALPHA)),
            ))  # fmt: skip

    if world.surface:
        w, h = world.width, world.height
        fill([(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)], world.surface, Z_SURFACE)
        texts.append(_text(w, 0.0, 0.02, f"floor: {world.surface}", 12.0))
    for k, a in enumerate(world.surfaces):
        pts = [(float(p[0]), float(p[1])) for p in a.points]
        layer = str(a.layer.value)
        z = Z_SURFACE * (k + 2)
        color = surface_rgba(a.surface)
        if layer == "map":
            lines.append(_line(_hatch(pts), color, 1.5, LinePrimitiveLineType.LineList))
            lines.append(_line(pts, color, 2.0, LinePrimitiveLineType.LineLoop))
        else:
            fill(pts, a.surface, z)
            if layer == "floor":
                lines.append(_line(_dashes(pts), color, 2.5, LinePrimitiveLineType.LineList))
        cx = sum(p[0] for p in pts) / len(pts)
        cy = sum(p[1] for p in pts) / len(pts)
        texts.append(_text(cx, cy, 0.03 + 0.02 * k, surface_label(a.surface, layer), 12.0))
    return [_entity(stamp, WORLD_FRAME, "surfaces", triangles=tris, lines=lines, texts=texts)]


def goal_entity(x: float, y: float, radius: float, stamp: float) -> SceneEntity:
    """The goal and its acceptance circle (radius delta_goal) in ``world``."""
    disc = CylinderPrimitive(
        pose=pose_of(x, y, 0.0, 0.002),
        size=Vector3(x=2 * radius, y=2 * radius, z=0.002),
        bottom_scale=1.0,
        top_scale=1.0,
        color=rgba(GOAL),
    )
    mark = SpherePrimitive(
        pose=pose_of(x, y, 0.0, 0.01),
        size=Vector3(x=0.015, y=0.015, z=0.015),
        color=rgba(GOAL_MARK),
    )
    return _entity(
        stamp, WORLD_FRAME, "goal", cylinders=[disc], spheres=[mark],
        texts=[_text(x, y, 0.05, f"goal (r {radius * 100:.1f} cm)", 12.0)],
    )  # fmt: skip


def grid_message(grid: m.Grid, stamp: float) -> Grid:
    """An occupancy grid of the world as a ``foxglove.Grid`` (one uint8 field, ``occupied``:
    0 free, anything else an obstacle), row 0 at the bottom as in the bus message."""
    return Grid(
        timestamp=timestamp(stamp),
        frame_id=WORLD_FRAME,
        pose=pose_of(grid.origin_x, grid.origin_y, 0.0, 0.001),
        column_count=grid.width,
        cell_size=Vector2(x=grid.resolution, y=grid.resolution),
        row_stride=grid.width,
        cell_stride=1,
        fields=[
            PackedElementField(name="occupied", offset=0, type=PackedElementFieldNumericType.Uint8)
        ],
        data=bytes(grid.data),
    )


def robot_entity(
    robot: str,
    state: int | None,
    stamp: float,
    markers: Sequence[tuple[float, float]] = (),
    limbs: int = 4,
) -> SceneEntity:
    """The hub and its N ``limbs``, curled or relaxed as in robot ``state`` (None: unknown),
    in ``<robot>/base`` (frame-locked: it moves with the transform of each pose)."""
    cylinders = [
        CylinderPrimitive(
            pose=pose_of(0.0, 0.0, 0.0, 0.012),
            size=Vector3(x=2 * HUB_RADIUS, y=2 * HUB_RADIUS, z=0.024),
            bottom_scale=1.0,
            top_scale=1.0,
            color=rgba(HUB),
        )
    ]
    cubes, spheres, texts = [], [], []
    for limb in limb_shapes(state, limbs):
        colour = LIMB_CURLED if limb.curled else LIMB_RELAXED
        height = 0.03 if limb.curled else 0.012
        cubes.append(
            CubePrimitive(
                pose=pose_of(limb.centre[0], limb.centre[1], limb.angle, height / 2),
                size=Vector3(x=limb.length, y=limb.width, z=height),
                color=rgba(colour),
            )
        )
        if limb.curled:  # the knot a curled limb ends in
            d = limb.width
            spheres.append(
                SpherePrimitive(
                    pose=pose_of(limb.tip[0], limb.tip[1], 0.0, d / 2),
                    size=Vector3(x=d, y=d, z=d),
                    color=rgba(colour),
                )
            )
        k = 1.15
        texts.append(_text(limb.tip[0] * k, limb.tip[1] * k, 0.04, str(limb.limb), 12.0))
    for mx, my in markers:
        spheres.append(
            SpherePrimitive(
                pose=pose_of(mx, my, 0.0, 0.026), size=Vector3(x=0.012, y=0.012, z=0.006),
                color=rgba(MARKER),
            )
        )  # fmt: skip
    label = "state ?" if state is None else f"state {state} ({state - 1:0{limbs}b})"
    texts.append(_text(0.0, 0.0, 0.08, f"{robot}: {label}", 13.0))
    arrow = ArrowPrimitive(
        pose=pose_of(0.0, 0.0, 0.0, 0.03),
        shaft_length=0.05,
        shaft_diameter=0.006,
        head_length=0.02,
        head_diameter=0.016,
        color=rgba(TEXT),
    )
    entity = SceneEntity(
        timestamp=timestamp(stamp),
        frame_id=base_frame(robot),
        id="robot",
        frame_locked=True,
        cylinders=cylinders,
        cubes=cubes,
        spheres=spheres,
        texts=texts,
        arrows=[arrow],
    )
    return entity


def plan_entities(
    plan: m.Plan | None, abandoned: Sequence[m.Plan], stamp: float
) -> list[SceneEntity]:
    """The current plan's predicted path with its gait switches (blue, labelled with each
    step's gait and cycles) and the abandoned plans' paths (grey), in ``world``."""
    out = []
    if plan is not None and plan.predicted:
        path = [(p[0], p[1]) for p in plan.predicted]
        spheres, texts = [], []
        k = 0
        for step in plan.steps:  # predicted[k] is the pose where this step starts
            if k < len(path):
                x, y = path[k]
                spheres.append(
                    SpherePrimitive(
                        pose=pose_of(x, y, 0.0, Z_PATH), size=Vector3(x=0.012, y=0.012, z=0.012),
                        color=rgba(PLAN),
                    )
                )  # fmt: skip
                texts.append(_text(x, y, 0.03, f"{step.gait}x{step.cycles}", 11.0))
            k += step.cycles
        out.append(
            _entity(
                stamp, WORLD_FRAME, "plan", lines=[_line(path, PLAN, 3.0)], spheres=spheres,
                texts=texts,
            )
        )  # fmt: skip
    lines = [_line([(p[0], p[1]) for p in a.predicted], ABANDONED, 1.5) for a in abandoned]
    lines = [ln for ln, a in zip(lines, abandoned, strict=True) if len(a.predicted) >= 2]
    out.append(_entity(stamp, WORLD_FRAME, "abandoned", lines=lines))
    return out


def path_entity(points: Sequence[tuple[float, float]], stamp: float) -> SceneEntity:
    """The measured path of the hub (yellow), in ``world``."""
    lines = [_line(points, MEASURED, 2.5)] if len(points) >= 2 else []
    return _entity(stamp, WORLD_FRAME, "measured", lines=lines)


def scene_update(
    entities: Sequence[SceneEntity], stamp: float, *, replace_all: bool = False
) -> SceneUpdate:
    """A scene update of ``entities``; with ``replace_all`` the channel's earlier entities
    are deleted first (a new world replaces the old one whole)."""
    deletions = []
    if replace_all:
        deletions.append(
            SceneEntityDeletion(timestamp=timestamp(stamp), type=SceneEntityDeletionType.All)
        )
    return SceneUpdate(deletions=deletions, entities=list(entities))
