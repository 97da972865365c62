"""Message types of the terresoro bus and their msgpack codec.

Every payload is a msgpack map with string keys and snake_case fields, no ext types, so any
script can read it with ``msgpack.unpackb(sample.payload.to_bytes())``. Every message has

- ``stamp``: seconds since the Unix epoch at the moment the data was captured (a pose
  carries its frame's capture time, not its publish time);
- ``seq``: a per-publisher counter (the bus publisher fills it), for latency and loss.

Both may be left out by a hand-written message: the decoder fills ``stamp`` with the time of
decoding and ``seq`` with -1 ("not numbered").

The types are :class:`msgspec.Struct` s: msgspec packs their fields in declaration order
(the map this package has always written) and checks every field's type while it decodes,
in C. What types cannot say (ranges, lengths, one field against another) each type checks in
``_validate``, on decode and before encode. Decoding anything malformed raises
:class:`MessageError`, whose text names the key (when known), the field and the reason.
Nothing else escapes :func:`decode`.

The field tables, units and meanings are documented in ``docs/messages.md``; the JSON
Schema of every type comes from :mod:`common.message_schema`.
"""

from __future__ import annotations

import re
import sys
import time
from typing import Annotated, Any, ClassVar

import msgpack
import msgspec

__all__ = [
    "MessageError",
    "Message",
    "Pose",
    "Rect",
    "Polygon",
    "Grid",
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
    "TOPIC_TYPES",
    "type_for_topic",
    "type_for_key",
    "decode",
    "decode_for_key",
    "encode",
    "MAX_PAYLOAD",
    "MAX_FRAME_PAYLOAD",
]

# Payload size limits: a message larger than this is refused before unpacking.
MAX_PAYLOAD = 4 * 1024 * 1024
# 1920x1080 BGR is 6.2 MB; leave room for 4K-wide industrial cameras.
MAX_FRAME_PAYLOAD = 64 * 1024 * 1024

SUPERVISOR_MODES = ("idle", "planning", "executing", "stopped", "reached", "failed")
GAIT_STATUS_KINDS = ("accepted", "state", "cycle", "done", "error", "stopped")
# Why the bridge stopped a command (GaitStatus.stop_cause): "" unknown or not stopped;
# "estop" an emergency stop; "supervisor_lost" the supervisor fell silent (the bridge's
# watchdog) or left (its liveliness), so a supervisor that hears it is back and may resume.
STOP_CAUSES = ("", "estop", "supervisor_lost")
EVENT_LEVELS = ("debug", "info", "warning", "error")
FRAME_ENCODINGS = ("bgr8", "jpeg", "mono8")
PLAN_REASONS = (
    "initial",
    "error_threshold",
    "interval",
    "goal_changed",
    "world_changed",
    "manual",
    "recovery",
    "surprise",
)

# A float that must be finite: msgspec rejects NaN and infinities against these bounds while
# it decodes (NaN fails every comparison). JSON has neither, so the schema drops the bounds.
FLOAT_MAX = sys.float_info.max
Finite = Annotated[float, msgspec.Meta(ge=-FLOAT_MAX, le=FLOAT_MAX)]


class MessageError(ValueError):
    """A payload that is not a valid message. The text names key, field and reason."""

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


# ---------------------------------------------------------------------------------------------
# The codec.


def _enc_hook(value: Any) -> Any:
    # What msgspec does not encode itself: numpy scalars and arrays (planner and camera
    # results), as the plain numbers and lists they hold; uint8 arrays (pixels, grid cells)
    # as the bytes they are, like a buffer.
    dtype = getattr(value, "dtype", None)
    if dtype is not None and dtype.kind == "u" and dtype.itemsize == 1 and value.ndim == 1:
        return value.tobytes()
    tolist = getattr(value, "tolist", None)
    if tolist is None:
        raise TypeError(f"cannot encode a value of type {type(value).__name__}")
    return tolist()


# msgspec's Encoder and Decoder keep no state between calls: one of each serves every thread.
_ENCODER = msgspec.msgpack.Encoder(enc_hook=_enc_hook)
_DECODERS: dict[type, msgspec.msgpack.Decoder] = {}

# msgspec's names for wire types, as the errors of this package have always said them.
_NOUNS = {
    "float": "a number",
    "int": "an integer",
    "str": "a string",
    "bool": "true or false",
    "bytes": "bytes",
    "array": "a list",
    "object": "a map",
    "null": "null",
}
_EXPECTED = re.compile(r"Expected `([^`]*)`, got `([^`]*)`")
_MISSING_FIELD = re.compile(r"Object missing required field `([^`]*)`")
_NOT_FINITE = re.compile(r"Expected `float` [<>]= [-+]?1\.7976931348623157e\+308")


def _message_error(err: msgspec.ValidationError) -> MessageError:
    """A msgspec validation error in this package's words: field path and reason."""
    text, _, where = str(err).partition(" - at `")
    path = where[:-1] if where.endswith("`") else where
    if path.startswith("key` in `"):  # a map key that is not a string
        path = path[len("key` in `") :]
        text = "map keys must be strings"
    field = path[1:].lstrip(".") if path.startswith("$") else path
    if m := _MISSING_FIELD.fullmatch(text):
        field = f"{field}.{m[1]}" if field else m[1]
        reason = "is missing"
    elif _NOT_FINITE.match(text):
        reason = "must be finite (not NaN or infinity)"
    elif m := _EXPECTED.fullmatch(text):
        want = " or ".join(_NOUNS.get(t, t) for t in m[1].split(" | "))
        got = "null" if m[2] == "None" else m[2]
        reason = f"must be {want}, got {got}"
    else:
        reason = text
    if not field and reason.startswith("must be a map"):
        reason = "payload " + reason
    return MessageError(reason, field=field or None)


def _decode_struct(cls: type, payload: Any) -> Any:
    decoder = _DECODERS.get(cls)
    if decoder is None:
        decoder = _DECODERS[cls] = msgspec.msgpack.Decoder(cls)
    try:
        return decoder.decode(payload)
    except msgspec.ValidationError as e:
        raise _message_error(e) from None
    except msgspec.DecodeError as e:
        raise MessageError(f"not valid msgpack ({e})") from None


def _without_null_stamp(payload: bytes) -> bytes:
    """``payload`` re-packed without a null ``stamp``/``seq`` (what "left out" means)."""
    data = msgspec.msgpack.decode(payload)  # a map: the typed decoder got as far as its fields
    for name in ("stamp", "seq"):
        if name in data and data[name] is None:
            del data[name]
    return _ENCODER.encode(data)


def _pack_map(data: dict) -> bytes:
    """msgpack bytes of a plain map; what cannot be packed (an integer beyond 64 bits, an
    object) is refused naming its field."""
    try:
        return msgpack.packb(data, use_bin_type=True)
    except (OverflowError, TypeError, ValueError) as e:
        bad = next((k for k, v in data.items() if not _packs(v)), None)
        raise MessageError(f"cannot be sent as msgpack ({e})", field=bad) from None


def _packs(value: Any) -> bool:
    try:
        msgpack.packb(value, use_bin_type=True)
    except (OverflowError, TypeError, ValueError):
        return False
    return True


class _StampOnly(msgspec.Struct):
    stamp: Any = None


_STAMP_DECODER = msgspec.msgpack.Decoder(_StampOnly)


def _stamp_was_left_out(payload: bytes) -> bool:
    # Only asked when the decoded stamp is 0.0 (the default): a payload without the bytes
    # "stamp" cannot hold the key; one with them is read again for that key alone.
    return b"stamp" not in payload or _STAMP_DECODER.decode(payload).stamp is None


class _Record(msgspec.Struct):
    """Base of messages and their nested records: a msgspec Struct with cross-field checks."""

    def to_dict(self) -> dict[str, Any]:
        """The message as a plain map (what goes on the wire); bytes stay bytes."""
        return msgspec.to_builtins(
            self, builtin_types=(bytes, bytearray, memoryview), enc_hook=_enc_hook
        )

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
    """Base of every bus message. Subclasses are Structs with ``stamp`` and ``seq``."""

    TOPIC: ClassVar[str] = ""
    MAX_SIZE: ClassVar[int] = MAX_PAYLOAD

    def encode(self) -> bytes:
        """msgpack bytes of this message (validated first)."""
        self._validate()
        return _ENCODER.encode(self)

    @classmethod
    def from_dict(cls, data: dict, *, key: str | None = None):
        """Build and validate a message from a plain map (e.g. JSON typed by a user).

        ``stamp`` defaults to now and ``seq`` to -1 when absent. The map goes through the
        same checks as a payload off the bus.
        """
        try:
            if not isinstance(data, dict):
                raise MessageError(f"payload must be a map, got {type(data).__name__}")
            payload = _pack_map(data)
        except MessageError as e:
            raise e.with_key(key) if key else e from None
        return cls.decode(payload, key=key)

    @classmethod
    def decode(cls, payload: bytes, *, key: str | None = None):
        """Decode and validate msgpack ``payload``; raise MessageError on anything malformed."""
        try:
            if not isinstance(payload, (bytes, bytearray, memoryview)):
                raise MessageError(f"payload must be bytes, got {type(payload).__name__}")
            if len(payload) > cls.MAX_SIZE:
                raise MessageError(
                    f"payload of {len(payload)} bytes is over the {cls.MAX_SIZE}-byte limit"
                )
            if len(payload) == 0:
                raise MessageError("payload is empty")
            if type(payload) is not bytes:
                # Decoded views (a frame's pixels) must not see a buffer that can change.
                payload = bytes(payload)
            try:
                msg = _decode_struct(cls, payload)
            except MessageError as e:
                if e.field not in ("stamp", "seq") or not e.reason.endswith("got null"):
                    raise
                payload = _without_null_stamp(payload)
                msg = _decode_struct(cls, payload)
            if msg.stamp == 0.0 and _stamp_was_left_out(payload):
                msg.stamp = time.time()
            msg._validate()
            return msg
        except MessageError as e:
            raise e.with_key(key) if key else e from None
        except RecursionError:
            raise MessageError("payload nested too deeply", key=key) from None


# ---------------------------------------------------------------------------------------------
# Nested records.


class Rect(_Record):
    """An obstacle rectangle: centre (m), half-extents (m) and rotation (rad, CCW)."""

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

    points: list[list[Finite]]

    def _validate(self) -> None:
        if len(self.points) < 3:
            raise MessageError(f"needs >= 3 vertices, got {len(self.points)}", field="points")
        for i, p in enumerate(self.points):
            if len(p) != 2:
                raise MessageError(f"must be [x, y], got {len(p)} values", field=f"points[{i}]")


class Grid(_Record):
    """An occupancy grid: ``data`` is ``width*height`` uint8 cells, row-major, row 0 at
    ``origin_y`` (the bottom), 0 = free and anything else = obstacle."""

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

    gait: str
    cycles: int

    def _validate(self) -> None:
        if self.cycles < 1:
            raise MessageError(f"must be >= 1, got {self.cycles}", field="cycles")
        _require(bool(self.gait), "gait", "must not be empty")


# ---------------------------------------------------------------------------------------------
# Messages.


class Pose(Message):
    """Measured hub pose in the world frame (m, m, rad)."""

    TOPIC: ClassVar[str] = "pose"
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


class Goal(Message):
    """Goal position (m) and acceptance radius delta_goal (m)."""

    TOPIC: ClassVar[str] = "goal"
    x: Finite
    y: Finite
    radius: Finite = 0.05
    stamp: Finite = 0.0
    seq: int = -1

    def _validate(self) -> None:
        if not self.radius > 0:  # NaN too
            raise MessageError(f"must be > 0 m, got {self.radius}", field="radius")


class World(Message):
    """Obstacle map of the floor in world metres, with optional start and goal.

    Obstacles are rectangles, polygons, an occupancy grid, or any of them together (their
    union).
    """

    TOPIC: ClassVar[str] = "world"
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
        if self.grid is not None:
            try:
                self.grid._validate()
            except MessageError as e:
                raise MessageError(e.reason, field=f"grid.{e.field}") from None


class Plan(Message):
    """A gait plan. ``predicted`` holds [x, y, theta] of the start and after every gait cycle
    (so ``len(predicted) == 1 + sum(step.cycles)``). ``status`` is ``ok`` or ``no_plan`` (then
    ``no_plan_reason`` says why and ``steps`` is empty)."""

    TOPIC: ClassVar[str] = "plan"
    plan_id: int
    steps: list[PlanStep]
    predicted: list[list[Finite]]
    reason: str = "initial"
    cost: Finite = 0.0
    start: list[Finite] = msgspec.field(default_factory=lambda: [0.0, 0.0, 0.0])
    goal: list[Finite] = msgspec.field(default_factory=lambda: [0.0, 0.0])
    goal_radius: Finite = 0.05
    status: str = "ok"
    no_plan_reason: str = ""
    expansions: int = 0
    planning_time: Finite = 0.0
    stamp: Finite = 0.0
    seq: int = -1

    def _validate(self) -> None:
        if self.reason not in PLAN_REASONS:
            raise MessageError(f"must be one of {PLAN_REASONS}", field="reason")
        _require(self.status in ("ok", "no_plan"), "status", "must be 'ok' or 'no_plan'")
        _pose3(self.start, "start")
        _require(len(self.goal) == 2, "goal", "must have 2 values (x, y)")
        for i, p in enumerate(self.predicted):
            _pose3(p, f"predicted[{i}]")
        _validate_items("steps", self.steps)
        if self.status == "ok" and self.predicted:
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

    TOPIC: ClassVar[str] = "gait/command"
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
    ``stopped`` command stopped (one of :data:`STOP_CAUSES`).
    """

    TOPIC: ClassVar[str] = "gait/status"
    gait: str
    cycle: int
    state: int
    done: bool
    kind: str = "state"
    cycles: int = 0
    command_id: int = -1
    error: str = ""
    board_millis: int = -1
    index: int = -1
    stamp: Finite = 0.0
    seq: int = -1
    stop_cause: str = ""

    def _validate(self) -> None:
        if self.kind not in GAIT_STATUS_KINDS:
            raise MessageError(f"must be one of {GAIT_STATUS_KINDS}", field="kind")
        if self.stop_cause not in STOP_CAUSES:
            raise MessageError(f"must be one of {STOP_CAUSES}", field="stop_cause")
        if not (0 <= self.state <= 16):
            raise MessageError(f"must be in 0..16, got {self.state}", field="state")
        _require(self.cycle >= 0, "cycle", "must be >= 0")


class SupervisorStatus(Message):
    """Closed-loop supervisor state, published at a steady rate.

    Errors are between the measured pose and the plan's predicted pose (m, rad); they and
    ``distance_to_goal`` (m) are null while unknown.
    """

    TOPIC: ClassVar[str] = "supervisor/status"
    mode: str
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

    def _validate(self) -> None:
        if self.mode not in SUPERVISOR_MODES:
            raise MessageError(f"must be one of {SUPERVISOR_MODES}", field="mode")


class Estop(Message):
    """Emergency stop: relax all limbs. ``active=False`` releases a previous stop."""

    TOPIC: ClassVar[str] = "estop"
    reason: str
    active: bool = True
    source: str = ""
    stamp: Finite = 0.0
    seq: int = -1


class Frame(Message, kw_only=True):
    """An overhead camera frame. ``encoding`` ``bgr8`` (``data`` is height*width*3 bytes),
    ``mono8`` (height*width) or ``jpeg``. A decoded frame's ``data`` is a read-only
    ``memoryview`` of the payload, not a copy of its megabyte (``bytes(frame.data)`` makes
    one); a frame to send may hold ``bytes`` or any buffer.

    The pixels come last in the map (they always have on the wire), so the fields are
    keyword-only."""

    TOPIC: ClassVar[str] = "camera/frame"
    MAX_SIZE: ClassVar[int] = MAX_FRAME_PAYLOAD
    width: int
    height: int
    encoding: str
    stamp: Finite = 0.0
    seq: int = -1
    camera: str = ""
    # msgspec decodes a memoryview field as a view of the payload: no copy of the pixels.
    data: memoryview

    def _validate(self) -> None:
        if self.encoding not in FRAME_ENCODINGS:
            raise MessageError(f"must be one of {FRAME_ENCODINGS}", field="encoding")
        if not (0 < self.width <= 16384):
            raise MessageError(f"must be in 1..16384, got {self.width}", field="width")
        if not (0 < self.height <= 16384):
            raise MessageError(f"must be in 1..16384, got {self.height}", field="height")
        channels = {"bgr8": 3, "mono8": 1}.get(self.encoding)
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


class SimTruth(Message):
    """Ground-truth state of the simulated robot: hub pose (m, rad), robot state 1..16,
    collisions so far and simulated time (s)."""

    TOPIC: ClassVar[str] = "sim/truth"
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

    TOPIC: ClassVar[str] = "sim/limbs"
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
    ``data`` free-form details."""

    TOPIC: ClassVar[str] = "events"
    kind: str
    message: str = ""
    source: str = ""
    level: str = "info"
    data: dict[str, Any] = {}
    stamp: Finite = 0.0
    seq: int = -1

    def _validate(self) -> None:
        if self.level not in EVENT_LEVELS:
            raise MessageError(f"must be one of {EVENT_LEVELS}", field="level")
        _require(bool(self.kind), "kind", "must not be empty")
        _check_details(self.data, "data")


TOPIC_TYPES: dict[str, type[Message]] = {
    cls.TOPIC: cls
    for cls in (
        Frame,
        Pose,
        World,
        Goal,
        Plan,
        GaitCommand,
        GaitStatus,
        SupervisorStatus,
        Estop,
        SimTruth,
        LimbState,
        Event,
    )
}


def type_for_topic(topic: str) -> type[Message] | None:
    """Message type carried on ``topic`` (e.g. ``gait/status``), or None for other topics."""
    return TOPIC_TYPES.get(topic)


def type_for_key(key: str) -> type[Message] | None:
    """Message type of a full key ``terresoro/<robot>/<topic>``, or None when not typed."""
    parts = str(key).split("/", 2)
    if len(parts) < 3 or parts[0] != "terresoro":
        return None
    return TOPIC_TYPES.get(parts[2])


def decode(cls: type[Message], payload: bytes, *, key: str | None = None) -> Message:
    """Decode ``payload`` as a ``cls`` message (raises MessageError)."""
    return cls.decode(payload, key=key)


def decode_for_key(key: str, payload: bytes) -> Message | dict:
    """Decode a sample by its key: a typed message for known topics, else a plain msgpack map.

    Raises MessageError for malformed payloads either way.
    """
    cls = type_for_key(key)
    if cls is not None:
        return cls.decode(payload, key=key)
    try:
        if len(payload) > MAX_PAYLOAD:
            raise MessageError(f"payload of {len(payload)} bytes is over the limit")
        try:
            return msgpack.unpackb(bytes(payload), raw=False)
        except Exception as e:
            raise MessageError(f"not valid msgpack ({type(e).__name__}: {e})") from None
    except MessageError as e:
        raise e.with_key(key) from None


def encode(msg: Message) -> bytes:
    """msgpack bytes of ``msg``."""
    return msg.encode()
