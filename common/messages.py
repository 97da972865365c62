"""Message types of the terresoro bus: what each topic carries, with units and fixed choices.

Every payload is a msgpack map with string keys and snake_case fields, no ext types, so any
script can read it with ``msgpack.unpackb(sample.payload.to_bytes())``. Every message has

- ``stamp``: seconds since the Unix epoch at the moment the data was captured (a pose
  carries its frame's capture time, not its publish time);
- ``seq``: a per-publisher counter (the bus publisher fills it), for latency and loss.

Both may be left out by a hand-written message: the decoder fills ``stamp`` with the time of
decoding and ``seq`` with -1 ("not numbered").

The types are :class:`msgspec.Struct` s. A fixed choice (a supervisor mode, a status kind...)
is a :class:`enum.StrEnum` on its field: msgspec refuses any other string while it decodes,
the JSON Schema lists the choices, the code names them (``SupervisorMode.EXECUTING``), and a
member is the very string it stands for (``==``, hashing, formatting, msgpack, JSON). What
types cannot say (ranges, lengths, one field against another) each type checks in
``_validate``, on decode and before encode, raising :class:`MessageError`.

Each message class says how its topic travels (:class:`TopicSpec`: name, one-line
description, droppable, keep newest) in ``SPEC``, and each record the unit and meaning of its
fields in ``UNITS``; :data:`TOPIC_TYPES` is built from the classes. Bytes and back are
:mod:`common.codec`'s (``msg.encode()`` and ``Type.decode(payload)`` call it); the JSON Schema
is :mod:`common.message_schema`'s, the field tables are in ``docs/messages.md``.
"""

from __future__ import annotations

import enum
import sys
from dataclasses import dataclass
from typing import Annotated, Any, ClassVar

import msgspec

__all__ = [
    "MessageError",
    "TopicSpec",
    "SupervisorMode",
    "GaitStatusKind",
    "StopCause",
    "EventLevel",
    "FrameEncoding",
    "PlanReason",
    "PlanStatus",
    "SurfaceLayer",
    "Message",
    "Pose",
    "Rect",
    "Polygon",
    "Grid",
    "SurfaceArea",
    "World",
    "Goal",
    "PlanStep",
    "Plan",
    "GaitCommand",
    "GaitStatus",
    "SupervisorStatus",
    "Estop",
    "Frame",
    "SimTruth",
    "LimbState",
    "Event",
    "Surface",
    "TOPIC_TYPES",
    "MAX_PAYLOAD",
    "MAX_FRAME_PAYLOAD",
]

# Payload size limits: a message larger than this is refused before unpacking.
MAX_PAYLOAD = 4 * 1024 * 1024
# 1920x1080 BGR is 6.2 MB; leave room for 4K-wide industrial cameras.
MAX_FRAME_PAYLOAD = 64 * 1024 * 1024


# ---------------------------------------------------------------------------------------------
# Fixed choices. Each value is what goes on the wire; never rename one.


class SupervisorMode(enum.StrEnum):
    """``SupervisorStatus.mode``: what the closed-loop supervisor is doing."""

    IDLE = "idle"
    PLANNING = "planning"
    EXECUTING = "executing"
    STOPPED = "stopped"
    REACHED = "reached"
    FAILED = "failed"


class GaitStatusKind(enum.StrEnum):
    """``GaitStatus.kind``: which step of a gait command a status reports."""

    ACCEPTED = "accepted"
    STATE = "state"
    CYCLE = "cycle"
    DONE = "done"
    ERROR = "error"
    STOPPED = "stopped"


class StopCause(enum.StrEnum):
    """``GaitStatus.stop_cause``: why the bridge stopped a command. ``NONE`` unknown or not
    stopped; ``ESTOP`` an emergency stop; ``SUPERVISOR_LOST`` the supervisor fell silent (the
    bridge's watchdog) or left (its liveliness), so a supervisor that hears it is back and
    may resume."""

    NONE = ""
    ESTOP = "estop"
    SUPERVISOR_LOST = "supervisor_lost"


class EventLevel(enum.StrEnum):
    """``Event.level``."""

    DEBUG = "debug"
    INFO = "info"
    WARNING = "warning"
    ERROR = "error"


class FrameEncoding(enum.StrEnum):
    """``Frame.encoding``: raw BGR, JPEG or one grey channel."""

    BGR8 = "bgr8"
    JPEG = "jpeg"
    MONO8 = "mono8"


class PlanReason(enum.StrEnum):
    """``Plan.reason``: why the supervisor planned (the paper's re-planning policies)."""

    INITIAL = "initial"
    ERROR_THRESHOLD = "error_threshold"
    INTERVAL = "interval"
    GOAL_CHANGED = "goal_changed"
    WORLD_CHANGED = "world_changed"
    MANUAL = "manual"
    RECOVERY = "recovery"
    SURPRISE = "surprise"
    SURFACE_CHANGED = "surface_changed"


class SurfaceLayer(enum.StrEnum):
    """``SurfaceArea.layer``: on the map and the floor, only on the map (the map is wrong),
    only on the floor (a patch the map does not know); :mod:`common.world_surfaces`."""

    BOTH = "both"
    MAP = "map"
    FLOOR = "floor"


class PlanStatus(enum.StrEnum):
    """``Plan.status``: a plan, or why there is none (``no_plan_reason``)."""

    OK = "ok"
    NO_PLAN = "no_plan"


def _values(choice: type[enum.StrEnum]) -> tuple[str, ...]:
    return tuple(c.value for c in choice)


def _one_of(choice: type[enum.StrEnum]) -> str:
    """The reason for a value outside ``choice``, as this package has always said it."""
    return f"must be one of {_values(choice)}"


# Membership sets for ``_validate`` (a message built in Python holds any string until encoded).
_MODES = frozenset(_values(SupervisorMode))
_KINDS = frozenset(_values(GaitStatusKind))
_STOP_CAUSES = frozenset(_values(StopCause))
_LEVELS = frozenset(_values(EventLevel))
_ENCODINGS = frozenset(_values(FrameEncoding))
_REASONS = frozenset(_values(PlanReason))
_PLAN_STATUSES = frozenset(_values(PlanStatus))
_LAYERS = frozenset(_values(SurfaceLayer))

# A float that must be finite: msgspec rejects NaN and infinities against these bounds while
# it decodes (NaN fails every comparison). JSON has neither, so the schema drops the bounds.
FLOAT_MAX = sys.float_info.max
Finite = Annotated[float, msgspec.Meta(ge=-FLOAT_MAX, le=FLOAT_MAX)]


class MessageError(ValueError):
    """A payload that is not a valid message. The text names key, field and reason.

    It lives with the types because their own checks (``_validate``) raise it; the codec
    raises it too, for what msgspec finds while decoding."""

    def __init__(self, reason: str, *, field: str | None = None, key: str | None = None):
        self.reason = reason
        self.field = field
        self.key = key
        where = []
        if key:
            where.append(f"key {key!r}")
        if field:
            where.append(f"field {field!r}")
        prefix = (", ".join(where) + ": ") if where else ""
        super().__init__(prefix + reason)

    def with_key(self, key: str) -> MessageError:
        return MessageError(self.reason, field=self.field, key=key)


@dataclass(frozen=True)
class TopicSpec:
    """How a message type's topic ``terresoro/<robot>/<name>`` travels.

    ``droppable``: published best effort with congestion control DROP (high rate, the newest
    is what matters), where control topics are reliable and BLOCK.
    ``keep_newest``: a subscriber's queue holds one sample by default.
    ``priority``: Zenoh's priority queue, ``"data"`` or ``"data_low"``; ``None`` (the
    default) is ``data_low`` for a droppable topic, so frames queue behind control.
    """

    name: str
    about: str
    droppable: bool = False
    keep_newest: bool = False
    priority: str | None = None

    def __post_init__(self) -> None:
        if self.priority not in (None, "data", "data_low"):
            raise ValueError(f"topic {self.name}: priority {self.priority!r}: data or data_low")

    @property
    def low_priority(self) -> bool:
        """Whether the topic travels in Zenoh's DATA_LOW queue."""
        return self.priority == "data_low" if self.priority else self.droppable


# Units and meanings that several fields share (same name, same meaning).
STAMP = "s since the Unix epoch, when the data was captured"
SEQ = "per-publisher counter (-1: not numbered)"
WORLD_X = "m, world frame"
WORLD_Y = "m, world frame"
THETA = "rad, CCW from +x, in (-pi, pi]"
POSE3 = "[x m, y m, theta rad]"
XY = "[x m, y m]"
SOURCE = "who produced it (agent or device)"
GAIT = "gait name in the library (e.g. B, G)"
CYCLES = "number of gait cycles"
COMMAND_ID = "identifies the command in its statuses (-1: the seq is used)"
PLAN_ID = "the plan this belongs to"
STATE = "robot state number 1..16 (0: unknown)"
BOARD_MILLIS = "ms on the board's clock (-1: unknown)"
REASON = "why (free text, or the plan reason tag)"


class _Record(msgspec.Struct):
    """Base of messages and their nested records: a msgspec Struct with cross-field checks.

    ``UNITS``: the unit and meaning of each field (a subclass's own, over its base's)."""

    UNITS: ClassVar[dict[str, str]] = {}

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls.UNITS = {**cls.__mro__[1].UNITS, **cls.__dict__.get("UNITS", {})}

    def to_dict(self) -> dict[str, Any]:
        """The message as a plain map (what goes on the wire); bytes stay bytes."""
        return codec.wire_map(self)

    def _validate(self) -> None:
        """Cross-field checks; raise MessageError. Overridden where needed."""


def _require(cond: bool, fieldname: str, reason: str) -> None:
    # For fixed reasons only: a reason that needs formatting is raised by an ``if`` where it
    # is checked, so that its text is built on failure only (an f-string of a tuple of
    # names cost more than msgspec's whole decode).
    if not cond:
        raise MessageError(reason, field=fieldname)


def _pose3(values: list[float], fieldname: str) -> None:
    if len(values) != 3:
        raise MessageError(f"must have 3 values (x, y, theta), got {len(values)}", field=fieldname)


def _validate_items(name: str, items: list[_Record]) -> None:
    """Validate nested records, naming the failing one as ``name[i].field``."""
    for i, r in enumerate(items):
        try:
            r._validate()
        except MessageError as e:
            raise MessageError(e.reason, field=f"{name}[{i}].{e.field}") from None


class Message(_Record):
    """Base of every bus message. Subclasses are Structs with ``stamp`` and ``seq`` and a
    ``SPEC`` (their topic); ``TOPIC`` is the topic's name."""

    SPEC: ClassVar[TopicSpec]
    TOPIC: ClassVar[str] = ""
    MAX_SIZE: ClassVar[int] = MAX_PAYLOAD
    # Fields added after the type's first version: left off the wire while they hold their
    # default, so that a message which does not use them keeps its bytes (golden tests).
    LATE_FIELDS: ClassVar[tuple[str, ...]] = ()
    UNITS: ClassVar[dict[str, str]] = {"stamp": STAMP, "seq": SEQ}

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls.TOPIC = cls.SPEC.name

    def encode(self) -> bytes:
        """msgpack bytes of this message (validated first): :func:`common.codec.encode`."""
        return codec.encode(self)

    @classmethod
    def from_dict(cls, data: dict, *, key: str | None = None, strict: bool = False):
        """Build and validate a message from a plain map (e.g. JSON typed by a user):
        :func:`common.codec.from_dict` (``strict``: refuse unknown fields)."""
        return codec.from_dict(cls, data, key=key, strict=strict)

    @classmethod
    def decode(cls, payload: bytes, *, key: str | None = None):
        """Decode and validate msgpack ``payload``; raise MessageError on anything malformed:
        :func:`common.codec.decode`."""
        return codec.decode(cls, payload, key=key)


# ---------------------------------------------------------------------------------------------
# Nested records.


class Rect(_Record):
    """An obstacle rectangle: centre (m), half-extents (m) and rotation (rad, CCW)."""

    UNITS: ClassVar = {"cx": "m", "cy": "m", "half_w": "m", "half_h": "m", "angle": "rad"}
    cx: Finite
    cy: Finite
    half_w: Finite
    half_h: Finite
    angle: Finite = 0.0

    def _validate(self) -> None:
        _require(self.half_w > 0, "half_w", "must be > 0")
        _require(self.half_h > 0, "half_h", "must be > 0")


class Polygon(_Record):
    """An obstacle polygon: ``points`` are its vertices [[x, y], ...] (m), in order, at
    least three, not self-intersecting."""

    UNITS: ClassVar = {"points": "vertices, [x m, y m] each, in order"}
    points: list[list[Finite]]

    def _validate(self) -> None:
        if len(self.points) < 3:
            raise MessageError(f"needs >= 3 vertices, got {len(self.points)}", field="points")
        for i, p in enumerate(self.points):
            if len(p) != 2:
                raise MessageError(f"must be [x, y], got {len(p)} values", field=f"points[{i}]")


class SurfaceArea(_Record):
    """A region of the floor of one surface: ``points`` its vertices [[x, y], ...] (m), in
    order (a rectangle is its four corners); ``layer`` says whether the map, the floor or
    both have it. Later areas of a world paint over earlier ones."""

    UNITS: ClassVar = {
        "surface": "surface name (a gait library's surface)",
        "points": "vertices, [x m, y m] each, in order",
        "layer": "on the map and the floor, the map only, or the floor only",
    }
    surface: str
    points: list[list[Finite]]
    layer: SurfaceLayer = SurfaceLayer.BOTH

    def _validate(self) -> None:
        _require(bool(self.surface), "surface", "must not be empty")
        if self.layer not in _LAYERS:
            raise MessageError(_one_of(SurfaceLayer), field="layer")
        if len(self.points) < 3:
            raise MessageError(f"needs >= 3 vertices, got {len(self.points)}", field="points")
        for i, p in enumerate(self.points):
            if len(p) != 2:
                raise MessageError(f"must be [x, y], got {len(p)} values", field=f"points[{i}]")


class Grid(_Record):
    """An occupancy grid: ``data`` is ``width*height`` uint8 cells, row-major, row 0 at
    ``origin_y`` (the bottom), 0 = free and anything else = obstacle."""

    UNITS: ClassVar = {
        "resolution": "m per cell",
        "origin_x": "m",
        "origin_y": "m",
        "width": "cells",
        "height": "cells",
        "data": "width*height uint8, bottom row first, 0 = free",
    }
    resolution: Finite
    origin_x: Finite
    origin_y: Finite
    width: int
    height: int
    data: bytes

    def _validate(self) -> None:
        _require(self.resolution > 0, "resolution", "must be > 0 (metres per cell)")
        _require(0 < self.width <= 100_000, "width", "must be in 1..100000 cells")
        _require(0 < self.height <= 100_000, "height", "must be in 1..100000 cells")
        if len(self.data) != self.width * self.height:
            raise MessageError(
                f"has {len(self.data)} bytes, expected width*height = {self.width * self.height}",
                field="data",
            )


class PlanStep(_Record):
    """One step of a plan: run ``gait`` for ``cycles`` full cycles."""

    UNITS: ClassVar = {"gait": GAIT, "cycles": CYCLES}
    gait: str
    cycles: int

    def _validate(self) -> None:
        if self.cycles < 1:
            raise MessageError(f"must be >= 1, got {self.cycles}", field="cycles")
        _require(bool(self.gait), "gait", "must not be empty")


# ---------------------------------------------------------------------------------------------
# Messages, in the order of the topic table (docs/messages.md).


class Frame(Message, kw_only=True):
    """An overhead camera frame. ``encoding`` ``bgr8`` (``data`` is height*width*3 bytes),
    ``mono8`` (height*width) or ``jpeg``. A decoded frame's ``data`` is a read-only
    ``memoryview`` of the payload, not a copy of its megabyte (``bytes(frame.data)`` makes
    one); a frame to send may hold ``bytes`` or any buffer.

    The pixels come last in the map (they always have on the wire), so the fields are
    keyword-only."""

    SPEC: ClassVar = TopicSpec(
        "camera/frame", "overhead camera frames (raw BGR or JPEG)", droppable=True, keep_newest=True
    )
    UNITS: ClassVar = {
        "width": "px",
        "height": "px",
        "encoding": "how data holds the pixels",
        "camera": "camera id",
        "data": "pixel bytes, row-major from the top-left",
    }
    MAX_SIZE: ClassVar[int] = MAX_FRAME_PAYLOAD
    width: int
    height: int
    encoding: FrameEncoding
    stamp: Finite = 0.0
    seq: int = -1
    camera: str = ""
    # msgspec decodes a memoryview field as a view of the payload: no copy of the pixels.
    data: memoryview

    def _validate(self) -> None:
        if self.encoding not in _ENCODINGS:
            raise MessageError(_one_of(FrameEncoding), field="encoding")
        if not (0 < self.width <= 16384):
            raise MessageError(f"must be in 1..16384, got {self.width}", field="width")
        if not (0 < self.height <= 16384):
            raise MessageError(f"must be in 1..16384, got {self.height}", field="height")
        channels = {FrameEncoding.BGR8: 3, FrameEncoding.MONO8: 1}.get(self.encoding)
        if channels is not None:
            expected = self.width * self.height * channels
            if len(self.data) != expected:
                raise MessageError(
                    f"has {len(self.data)} bytes, expected {self.width}x{self.height}x{channels}"
                    f" = {expected} for {self.encoding}",
                    field="data",
                )
        else:
            _require(self.data[:2] == b"\xff\xd8", "data", "is not a JPEG (no SOI marker)")

    def summary(self) -> dict[str, Any]:
        """The frame's fields with ``data`` replaced by its length (for printing)."""
        d = self.to_dict()
        d["data"] = f"<{len(self.data)} bytes>"
        return d


class Pose(Message):
    """Measured hub pose in the world frame (m, m, rad)."""

    SPEC: ClassVar = TopicSpec(
        "pose", "measured hub pose of the robot in the world frame", keep_newest=True
    )
    UNITS: ClassVar = {
        "x": WORLD_X,
        "y": WORLD_Y,
        "theta": THETA,
        "markers_seen": "hub markers measured in the frame (of 4); 1 = a degraded pose"
        " (heading held from the last pose), not to plan from",
        "reconstructed": "indices of markers placed from the fitted pose (occluded)",
        "quality": "m, RMS residual of the marker fit",
        "source": SOURCE,
        "markers_px": "px, [u, v] per marker id: the detected blob centroid in the camera"
        " image the pose was measured on ([] for a marker not detected; the whole list empty"
        " when not given)",
    }
    x: Finite
    y: Finite
    theta: Finite
    stamp: Finite = 0.0
    seq: int = -1
    markers_seen: int = 4
    reconstructed: list[int] = []
    quality: Finite = 0.0
    source: str = ""
    # Added after the golden capture: last, with a default, so that old logs decode.
    markers_px: list[list[Finite]] = []

    def _validate(self) -> None:
        _require(0 <= self.markers_seen <= 64, "markers_seen", "must be in 0..64")
        _require(self.quality >= 0, "quality", "must be >= 0 (fit residual, m)")
        px = self.markers_px
        if px:  # nothing to check (and no cost) for a pose without pixels
            _require(len(px) <= 64, "markers_px", "at most 64 markers")
            _require(
                all(len(p) in (0, 2) for p in px),
                "markers_px",
                "each marker must be [u, v] (px) or [] (not detected)",
            )
            _require(
                not any(0 <= i < len(px) and px[i] for i in self.reconstructed),
                "markers_px",
                "a reconstructed marker was not detected: its entry must be []",
            )


class World(Message):
    """Obstacle map of the floor in world metres, with optional start and goal.

    Obstacles are rectangles, polygons, an occupancy grid, or any of them together (their
    union).
    """

    SPEC: ClassVar = TopicSpec("world", "obstacle map, start, goal and acceptance radius")
    UNITS: ClassVar = {
        "name": "world name",
        "width": "m",
        "height": "m",
        "obstacles": "rectangles",
        "grid": "occupancy grid",
        "start": POSE3,
        "goal": XY,
        "goal_radius": "m",
        "source": SOURCE,
        "polygons": "polygons",
        "surface": "the floor's surface outside every area (\"\": the robot's default)",
        "surfaces": "surface areas over the floor's surface (later ones win)",
    }
    LATE_FIELDS: ClassVar = ("surface", "surfaces")
    name: str
    width: Finite
    height: Finite
    obstacles: list[Rect] = []
    grid: Grid | None = None
    start: list[Finite] | None = None
    goal: list[Finite] | None = None
    goal_radius: Finite = 0.05
    stamp: Finite = 0.0
    seq: int = -1
    source: str = ""
    polygons: list[Polygon] = []
    surface: str = ""
    surfaces: list[SurfaceArea] = []

    def _validate(self) -> None:
        _require(self.width > 0, "width", "must be > 0 m")
        _require(self.height > 0, "height", "must be > 0 m")
        _require(self.goal_radius > 0, "goal_radius", "must be > 0 m")
        if self.start is not None:
            _pose3(self.start, "start")
        if self.goal is not None:
            if len(self.goal) != 2:
                raise MessageError(f"must have 2 values (x, y), got {len(self.goal)}", field="goal")
        _validate_items("obstacles", self.obstacles)
        _validate_items("polygons", self.polygons)
        _validate_items("surfaces", self.surfaces)
        if self.grid is not None:
            try:
                self.grid._validate()
            except MessageError as e:
                raise MessageError(e.reason, field=f"grid.{e.field}") from None


class Goal(Message):
    """Goal position (m) and acceptance radius delta_goal (m)."""

    SPEC: ClassVar = TopicSpec("goal", "goal position and acceptance radius")
    UNITS: ClassVar = {"x": WORLD_X, "y": WORLD_Y, "radius": "m"}
    x: Finite
    y: Finite
    radius: Finite = 0.05
    stamp: Finite = 0.0
    seq: int = -1

    def _validate(self) -> None:
        if not self.radius > 0:  # NaN too
            raise MessageError(f"must be > 0 m, got {self.radius}", field="radius")


class Plan(Message):
    """A gait plan. ``predicted`` holds [x, y, theta] of the start and after every gait cycle
    (so ``len(predicted) == 1 + sum(step.cycles)``). ``status`` is ``ok`` or ``no_plan`` (then
    ``no_plan_reason`` says why and ``steps`` is empty)."""

    SPEC: ClassVar = TopicSpec("plan", "a gait plan with the predicted pose after every gait cycle")
    UNITS: ClassVar = {
        "plan_id": PLAN_ID,
        "steps": "the gait sequence",
        "predicted": "list of [x m, y m, theta rad]",
        "reason": "why the supervisor planned (its re-planning policy)",
        "cost": "cost-to-go of the plan's end plus path cost",
        "start": POSE3,
        "goal": XY,
        "goal_radius": "m",
        "status": "a plan, or none (no_plan_reason says why)",
        "no_plan_reason": "why no plan was found",
        "expansions": "poses expanded by the search",
        "planning_time": "s",
        "surfaces": "the surface each step was planned for (its library), one per step; "
        "empty: the one library",
    }
    LATE_FIELDS: ClassVar = ("surfaces",)
    plan_id: int
    steps: list[PlanStep]
    predicted: list[list[Finite]]
    reason: PlanReason = PlanReason.INITIAL
    cost: Finite = 0.0
    start: list[Finite] = msgspec.field(default_factory=lambda: [0.0, 0.0, 0.0])
    goal: list[Finite] = msgspec.field(default_factory=lambda: [0.0, 0.0])
    goal_radius: Finite = 0.05
    status: PlanStatus = PlanStatus.OK
    no_plan_reason: str = ""
    expansions: int = 0
    planning_time: Finite = 0.0
    stamp: Finite = 0.0
    seq: int = -1
    surfaces: list[str] = []

    def _validate(self) -> None:
        if self.surfaces and len(self.surfaces) != len(self.steps):
            raise MessageError(
                f"has {len(self.surfaces)} entries for {len(self.steps)} steps", field="surfaces"
            )
        if self.reason not in _REASONS:
            raise MessageError(_one_of(PlanReason), field="reason")
        if self.status not in _PLAN_STATUSES:
            raise MessageError(_one_of(PlanStatus), field="status")
        _pose3(self.start, "start")
        _require(len(self.goal) == 2, "goal", "must have 2 values (x, y)")
        for i, p in enumerate(self.predicted):
            _pose3(p, f"predicted[{i}]")
        _validate_items("steps", self.steps)
        if self.status == PlanStatus.OK and self.predicted:
            n = 1 + sum(s.cycles for s in self.steps)
            if len(self.predicted) != n:
                raise MessageError(
                    f"has {len(self.predicted)} poses, expected 1 + total cycles = {n}",
                    field="predicted",
                )


MAX_SEQUENCE_STATES = 4096  # a GaitCommand with ``sequence`` (a tour is 241 states)


def _check_states(states: list[int], fieldname: str = "states", most: int = 64) -> None:
    _require(len(states) >= 1, fieldname, "must have at least one state")
    _require(len(states) <= most, fieldname, f"must have at most {most} states")
    for i, s in enumerate(states):
        if not (1 <= s <= 16):
            raise MessageError(f"state must be in 1..16, got {s}", field=f"{fieldname}[{i}]")


class GaitCommand(Message):
    """Run ``gait`` (its cycle of robot ``states``, numbers 1..16) for ``cycles`` cycles.

    ``command_id`` identifies the command in every status that answers it (-1: the bridge
    uses ``seq``). ``state_duration`` is the time per state in seconds (0.45 on the robot).
    ``source`` names the sender (``planner`` for the supervisor); a bridge may be told to
    accept commands from given sources only.
    ``sequence``: ``states`` is a sequence run once from first to last (an Euler tour, up
    to 4096 states), not a cycle; ``cycles`` must then be 1 (0: nothing). The bridge splits
    it into what the board can store, every transition executed exactly once.
    """

    SPEC: ClassVar = TopicSpec(
        "gait/command", "a gait to run on the robot: states and number of cycles"
    )
    UNITS: ClassVar = {
        "gait": GAIT,
        "states": "robot state numbers 1..16 (limb 1 = most significant bit)",
        "cycles": CYCLES,
        "command_id": COMMAND_ID,
        "state_duration": "s per limb state",
        "plan_id": PLAN_ID,
        "source": SOURCE,
        "sequence": "true: states run once, first to last (a tour), not as a cycle",
    }
    gait: str
    states: list[int]
    cycles: int
    command_id: int = -1
    state_duration: Finite = 0.45
    plan_id: int = -1
    source: str = ""
    sequence: bool = False
    stamp: Finite = 0.0
    seq: int = -1

    def _validate(self) -> None:
        _require(bool(self.gait), "gait", "must not be empty")
        _check_states(self.states, most=MAX_SEQUENCE_STATES if self.sequence else 64)
        if not (0 <= self.cycles <= 100_000):
            raise MessageError(f"must be in 0..100000, got {self.cycles}", field="cycles")
        if self.sequence and self.cycles > 1:
            raise MessageError("a sequence runs once: cycles must be 0 or 1", field="cycles")
        _require(0.01 <= self.state_duration <= 60, "state_duration", "must be in 0.01..60 seconds")


class GaitStatus(Message):
    """Progress of a gait command, published by the bridge.

    ``kind``: ``accepted`` (command taken), ``state`` (a state began), ``cycle`` (a cycle
    completed), ``done`` (all cycles completed), ``error`` (the command failed, see ``error``),
    ``stopped`` (stopped by estop or a stop request). ``cycle`` counts completed cycles,
    ``state`` is the current state number (0 when unknown), ``done`` is true on the last
    status of a command. ``index`` is the position in the command's ``states`` of the state
    that began (-1 when unknown); for a sequence, the edge ``states[index-1] -> states[index]``
    has just begun, and a later status says it completed. ``stop_cause`` says why a
    ``stopped`` command stopped (a :class:`StopCause`).
    """

    SPEC: ClassVar = TopicSpec(
        "gait/status", "progress of the running gait command, per state and per cycle"
    )
    UNITS: ClassVar = {
        "gait": GAIT,
        "cycle": "cycles of the command completed so far",
        "state": STATE,
        "done": "true on the last status of a command",
        "kind": "which step of the command this status reports",
        "cycles": CYCLES,
        "command_id": COMMAND_ID,
        "error": "why the command failed ('' if it did not)",
        "board_millis": BOARD_MILLIS,
        "index": "position in the command's states of the state that began (-1: unknown)",
        "stop_cause": "why a stopped command stopped ('': unknown, or not stopped)",
    }
    gait: str
    cycle: int
    state: int
    done: bool
    kind: GaitStatusKind = GaitStatusKind.STATE
    cycles: int = 0
    command_id: int = -1
    error: str = ""
    board_millis: int = -1
    index: int = -1
    stamp: Finite = 0.0
    seq: int = -1
    stop_cause: StopCause = StopCause.NONE

    def _validate(self) -> None:
        if self.kind not in _KINDS:
            raise MessageError(_one_of(GaitStatusKind), field="kind")
        if self.stop_cause not in _STOP_CAUSES:
            raise MessageError(_one_of(StopCause), field="stop_cause")
        if not (0 <= self.state <= 16):
            raise MessageError(f"must be in 0..16, got {self.state}", field="state")
        _require(self.cycle >= 0, "cycle", "must be >= 0")


class SupervisorStatus(Message):
    """Closed-loop supervisor state, published at a steady rate.

    Errors are between the measured pose and the plan's predicted pose (m, rad); they and
    ``distance_to_goal`` (m) are null while unknown.
    """

    SPEC: ClassVar = TopicSpec(
        "supervisor/status", "closed-loop supervisor mode, errors and distance to goal"
    )
    UNITS: ClassVar = {
        "mode": "what the supervisor is doing",
        "distance_to_goal": "m",
        "position_error": "m",
        "heading_error": "rad",
        "replans": "re-plans so far in this run",
        "plan_id": PLAN_ID,
        "gait": GAIT,
        "cycles_done": "gait cycles completed in this run",
        "reason": REASON,
        "surface": 'the surface the supervisor plans the robot\'s next step on ("": one library)',
    }
    LATE_FIELDS: ClassVar = ("surface",)
    mode: SupervisorMode
    distance_to_goal: Finite | None = None
    position_error: Finite | None = None
    heading_error: Finite | None = None
    replans: int = 0
    plan_id: int = -1
    gait: str = ""
    cycles_done: int = 0
    reason: str = ""
    stamp: Finite = 0.0
    seq: int = -1
    surface: str = ""

    def _validate(self) -> None:
        if self.mode not in _MODES:
            raise MessageError(_one_of(SupervisorMode), field="mode")


class Estop(Message):
    """Emergency stop: relax all limbs. ``active=False`` releases a previous stop."""

    SPEC: ClassVar = TopicSpec("estop", "emergency stop (active) or its release")
    UNITS: ClassVar = {
        "reason": REASON,
        "active": "true: stop now; false: release",
        "source": SOURCE,
    }
    reason: str
    active: bool = True
    source: str = ""
    stamp: Finite = 0.0
    seq: int = -1


class SimTruth(Message):
    """Ground-truth state of the simulated robot: hub pose (m, rad), robot state 1..16,
    collisions so far and simulated time (s)."""

    SPEC: ClassVar = TopicSpec(
        "sim/truth", "ground-truth pose of the simulated robot", keep_newest=True
    )
    UNITS: ClassVar = {
        "x": WORLD_X,
        "y": WORLD_Y,
        "theta": THETA,
        "state": STATE,
        "collisions": "collisions so far",
        "sim_time": "s of simulated time",
    }
    x: Finite
    y: Finite
    theta: Finite
    state: int = 1
    collisions: int = 0
    sim_time: Finite = 0.0
    stamp: Finite = 0.0
    seq: int = -1

    def _validate(self) -> None:
        if not (1 <= self.state <= 16):
            raise MessageError(f"must be in 1..16, got {self.state}", field="state")


class LimbState(Message):
    """The limb state a board (the emulator, or real firmware's telemetry) has just entered:
    robot state number 1..16 (limb 1 the most significant bit). The simulated body follows
    these, so the bridge talks real bytes to an emulated board that moves a simulated robot."""

    SPEC: ClassVar = TopicSpec(
        "sim/limbs", "limb state entered by the emulated board (drives the simulated body)"
    )
    UNITS: ClassVar = {"state": STATE, "board_millis": BOARD_MILLIS, "source": SOURCE}
    state: int
    board_millis: int = -1
    source: str = ""
    stamp: Finite = 0.0
    seq: int = -1

    def _validate(self) -> None:
        if not (1 <= self.state <= 16):
            raise MessageError(f"must be in 1..16, got {self.state}", field="state")


def _check_details(value: Any, name: str, depth: int = 0) -> None:
    """Free-form data (event details): maps with string keys, lists and finite scalars,
    which msgspec's ``Any`` does not promise (it takes any key, NaN and ext types)."""
    if depth > 8:
        raise MessageError("nested too deeply", field=name)
    if isinstance(value, float):
        if value - value != 0.0:
            raise MessageError(f"must be finite, got {value}", field=name)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _check_details(v, f"{name}[{i}]", depth + 1)
    elif isinstance(value, dict):
        for k, v in value.items():
            _require(isinstance(k, str), name, "map keys must be strings")
            _check_details(v, f"{name}.{k}", depth + 1)
    elif isinstance(value, msgspec.msgpack.Ext):
        raise MessageError("must not hold msgpack ext types", field=name)


class Event(Message):
    """Something notable: ``kind`` is a short machine-readable tag (``tracking_lost``,
    ``collision``, ``replan``, ``serial_fault``...), ``message`` the human sentence,
    ``data`` free-form details. Each agent publishes its events on ``events/<agent>``
    (subscribers read ``events/**``); a receiver takes ``source`` from that key, and a
    payload ``source`` that disagrees is kept in ``data["claimed_source"]``. The plain
    ``events`` key (older senders, old logs) keeps the payload's ``source``."""

    SPEC: ClassVar = TopicSpec(
        "events", "notable happenings: lost tracking, collisions, faults, re-plans"
    )
    UNITS: ClassVar = {
        "kind": "machine-readable tag",
        "message": "human-readable sentence",
        "source": SOURCE,
        "level": "severity",
        "data": "free-form details (string keys)",
    }
    kind: str
    message: str = ""
    source: str = ""
    level: EventLevel = EventLevel.INFO
    data: dict[str, Any] = {}
    stamp: Finite = 0.0
    seq: int = -1

    def _validate(self) -> None:
        if self.level not in _LEVELS:
            raise MessageError(_one_of(EventLevel), field="level")
        _require(bool(self.kind), "kind", "must not be empty")
        _check_details(self.data, "data")


class Surface(Message):
    """What the robot walks on, as the supervisor believes after a completed gait cycle:
    the posterior probability of each of the robot's surfaces (they sum to 1), the most
    likely one, and the completed cycles since the last change point (the run length of the
    most probable segment, Bayesian online change-point detection:
    :mod:`agents.planner.surface_filter`). ``switched`` is true on the cycle where the
    confident surface changed (the supervisor then switches library and re-plans);
    ``map_surface`` is the map's surface at the measured pose (``""``: no map regions)."""

    SPEC: ClassVar = TopicSpec(
        "surface", "posterior over the surfaces the robot walks on, after each gait cycle"
    )
    UNITS: ClassVar = {
        "probabilities": "surface name -> posterior probability (sum 1)",
        "most_likely": "the surface of highest probability",
        "cycles_since_change": "completed cycles since the last change point",
        "cycle": "completed gait cycles in this run",
        "gait": GAIT,
        "confident": "the surface the supervisor plans with (changes only past the threshold)",
        "switched": "true on the cycle where the confident surface changed",
        "map_surface": "the map's surface at the measured pose",
        "source": SOURCE,
    }
    probabilities: dict[str, Finite]
    most_likely: str
    cycles_since_change: int = 0
    cycle: int = 0
    gait: str = ""
    confident: str = ""
    switched: bool = False
    map_surface: str = ""
    source: str = ""
    stamp: Finite = 0.0
    seq: int = -1

    def _validate(self) -> None:
        _require(bool(self.probabilities), "probabilities", "must name at least one surface")
        _require(
            self.most_likely in self.probabilities,
            "most_likely",
            "must be one of probabilities' surfaces",
        )
        for k, v in self.probabilities.items():
            if not 0.0 <= v <= 1.0:
                raise MessageError(f"must be in [0, 1], got {v}", field=f"probabilities.{k}")
        _require(self.cycles_since_change >= 0, "cycles_since_change", "must be >= 0")


def _topic_types() -> dict[str, type[Message]]:
    """Topic name -> the message type that carries it, from the classes above (in the order
    they are defined); a topic claimed twice is a mistake caught at import."""
    out: dict[str, type[Message]] = {}
    for cls in Message.__subclasses__():
        if cls.__module__ != __name__:
            continue
        if cls.TOPIC in out:
            raise TypeError(f"topic {cls.TOPIC!r} of {cls.__name__} is {out[cls.TOPIC].__name__}'s")
        out[cls.TOPIC] = cls
    return out


TOPIC_TYPES: dict[str, type[Message]] = _topic_types()

# The codec reads the types above (TOPIC_TYPES, MessageError), so it is imported once they
# exist; the types' encode/decode/from_dict/to_dict are conveniences that call it.
from common import codec  # noqa: E402
