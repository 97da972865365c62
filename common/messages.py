"""Message types of the terresoro bus and their msgpack codec.

Every payload is a msgpack map with string keys and snake_case fields, no ext types, so any
script can read it with ``msgpack.unpackb(sample.payload.to_bytes())``. Every message has

- ``stamp``: seconds since the Unix epoch at the moment the data was captured (a pose
  carries its frame's capture time, not its publish time);
- ``seq``: a per-publisher counter (the bus publisher fills it), for latency and loss.

Both may be left out by a hand-written message: the decoder fills ``stamp`` with the time of
decoding and ``seq`` with -1 ("not numbered").

Decoding anything malformed raises :class:`MessageError`, whose text names the key (when
known), the field and the reason. Nothing else escapes :func:`decode`.

The field tables, units and meanings are documented in ``docs/messages.md``.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar, Union

import msgpack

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
)


_packers = threading.local()


def _pack_default(value: Any) -> Any:
    # What msgpack cannot pack itself: nested records and numpy scalars (what to_dict
    # converts), met while packing a message's fields.
    if isinstance(value, _Record):
        return value.to_dict()
    if hasattr(value, "item") and callable(value.item):
        return value.item()
    raise TypeError(f"cannot encode a value of type {type(value).__name__}")


def _pack(value: Any) -> bytes:
    """msgpack bytes of ``value`` through this thread's own Packer (``packb`` builds a new
    Packer on every call, which costs as much as the packing of a small message; a Packer
    is not thread-safe, hence one per thread)."""
    try:
        packer = _packers.packer
    except AttributeError:
        packer = _packers.packer = msgpack.Packer(use_bin_type=True, default=_pack_default)
    return packer.pack(value)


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
# Field validation driven by the dataclass annotations.


def _check_value(value: Any, tp: Any, name: str) -> Any:
    """Return ``value`` converted to ``tp`` or raise MessageError naming ``name``."""
    origin = typing.get_origin(tp)
    if origin in (Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _check_value(value, arg, name)
            except MessageError as e:
                errors.append(e.reason)
        raise MessageError("; ".join(errors) or "is null", field=name)
    if tp is Any:
        return _check_free(value, name, depth=0)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise MessageError(f"must be a number, got {type(value).__name__}", field=name)
        v = float(value)
        if not math.isfinite(v):
            raise MessageError(f"must be finite, got {v}", field=name)
        return v
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise MessageError(f"must be an integer, got {type(value).__name__}", field=name)
        if not -(2**63) <= value < 2**64:
            raise MessageError("integer out of range", field=name)
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise MessageError(f"must be true or false, got {type(value).__name__}", field=name)
        return value
    if tp is str:
        if not isinstance(value, str):
            raise MessageError(f"must be a string, got {type(value).__name__}", field=name)
        return value
    if tp is bytes:
        if not isinstance(value, (bytes, bytearray, memoryview)):
            raise MessageError(f"must be bytes, got {type(value).__name__}", field=name)
        return bytes(value)
    if origin is list:
        (item_tp,) = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise MessageError(f"must be a list, got {type(value).__name__}", field=name)
        return [_check_value(v, item_tp, f"{name}[{i}]") for i, v in enumerate(value)]
    if origin is dict:
        if not isinstance(value, dict):
            raise MessageError(f"must be a map, got {type(value).__name__}", field=name)
        return _check_free(value, name, depth=0)
    if isinstance(tp, type) and issubclass(tp, _Record):
        if not isinstance(value, dict):
            raise MessageError(f"must be a map, got {type(value).__name__}", field=name)
        return tp._from_map(value, prefix=f"{name}.")
    raise TypeError(f"unsupported field type {tp!r} for {name}")  # a bug in this module


def _check_free(value: Any, name: str, depth: int) -> Any:
    """Free-form data (event details): maps with string keys, lists and finite scalars."""
    if depth > 8:
        raise MessageError("nested too deeply", field=name)
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise MessageError(f"must be finite, got {value}", field=name)
        return value
    if isinstance(value, (bytes, bytearray)):
        return bytes(value)
    if isinstance(value, (list, tuple)):
        return [_check_free(v, f"{name}[{i}]", depth + 1) for i, v in enumerate(value)]
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise MessageError("map keys must be strings", field=name)
            out[k] = _check_free(v, f"{name}.{k}", depth + 1)
        return out
    raise MessageError(f"unsupported value of type {type(value).__name__}", field=name)


def _to_plain(value: Any) -> Any:
    if isinstance(value, _Record):
        return value.to_dict()
    if isinstance(value, (list, tuple)):
        return [_to_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _to_plain(v) for k, v in value.items()}
    if hasattr(value, "item") and callable(value.item):  # numpy scalars
        return value.item()
    return value


_PLAIN_TYPES = (float, int, str, bool, bytes, type(None))


def _compile(tp: Any, name: str) -> Callable[[Any, str], Any]:
    """A checker for values of annotation ``tp``; fast paths for the common scalar types."""
    if tp is float:

        def check_float(v, fname):
            if type(v) is float:
                if v - v == 0.0:  # finite: inf - inf and nan - nan are nan
                    return v
                raise MessageError(f"must be finite, got {v}", field=fname)
            return _check_value(v, float, fname)

        return check_float
    if tp is int:

        def check_int(v, fname):
            if type(v) is int and -(2**63) <= v < 2**64:
                return v
            return _check_value(v, int, fname)

        return check_int
    if tp is str:

        def check_str(v, fname):
            if type(v) is str:
                return v
            return _check_value(v, str, fname)

        return check_str
    if tp is bytes:

        def check_bytes(v, fname):
            if type(v) is bytes:
                return v
            if type(v) is memoryview and type(v.obj) is bytes and v.format == "B" and v.ndim == 1:
                return v  # a view of immutable bytes (a decoded frame's pixels): no copy
            return _check_value(v, bytes, fname)

        return check_bytes
    if typing.get_origin(tp) is list:
        (item_tp,) = typing.get_args(tp)
        item_check = _compile(item_tp, name)

        def check_list(v, fname):
            if type(v) is not list:
                return _check_value(v, tp, fname)
            return [item_check(x, f"{fname}[{i}]") for i, x in enumerate(v)]

        return check_list
    return lambda v, fname: _check_value(v, tp, fname)


class _FieldSpec(typing.NamedTuple):
    name: str
    check: Callable[[Any, str], Any]
    required: bool
    default: Any  # the default value, or a factory when ``factory`` is true
    factory: bool


_SPECS: dict[type, tuple[_FieldSpec, ...]] = {}


def _specs(cls: type) -> tuple[_FieldSpec, ...]:
    specs = _SPECS.get(cls)
    if specs is None:
        hints = typing.get_type_hints(cls)
        specs = tuple(
            _FieldSpec(
                f.name,
                _compile(hints[f.name], f.name),
                f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING,
                f.default_factory if f.default_factory is not dataclasses.MISSING else f.default,
                f.default_factory is not dataclasses.MISSING,
            )
            for f in dataclasses.fields(cls)
        )
        _SPECS[cls] = specs
    return specs


_MISSING = object()
_MAP_DECODERS: dict[type, Callable[[dict], Any]] = {}


def _map_decoder(cls: type) -> Callable[[dict], Any]:
    """A function that builds a ``cls`` message from a decoded map, with the same checks,
    defaults and errors as :meth:`Message.from_dict`, generated once per type as one flat
    function: the bus decodes every sample through it, and after a thread wakes from idle
    each further function and closure it walks through costs several microseconds of cold
    caches (a small message's decode took ~40 us that way, against 4 us warm)."""
    fn = _MAP_DECODERS.get(cls)
    if fn is not None:
        return fn
    hints = typing.get_type_hints(cls)
    env: dict[str, Any] = {
        "MessageError": MessageError,
        "_new": object.__new__,
        "_cls": cls,
        "time": time,  # looked up per call, like from_dict's time.time()
        "_MISSING": _MISSING,
    }
    lines = ["def decode_map(data):", "    get = data.get", "    values = {}"]
    for k, spec in enumerate(_specs(cls)):
        name = spec.name
        env[f"check{k}"] = spec.check
        env[f"default{k}"] = spec.default
        lines.append(f"    v = get({name!r}, _MISSING)")
        if name in ("stamp", "seq"):  # from_dict: absent or null -> now / -1
            lines.append("    if v is None or v is _MISSING:")
            lines.append("        v = time.time()" if name == "stamp" else "        v = -1")
        lines.append("    if v is _MISSING:")
        if spec.required:
            lines.append(f"        raise MessageError('is missing', field={name!r})")
        else:
            lines.append(f"        v = default{k}()" if spec.factory else f"        v = default{k}")
        tp = hints[name]
        # Fast paths for plain scalars; anything else goes through the field's checker.
        if tp is float:
            lines.append("    elif type(v) is not float or v - v != 0.0:")
        elif tp is int:
            lines.append("    elif type(v) is not int or not -9223372036854775808 <= v < 2**64:")
        elif tp is str:
            lines.append("    elif type(v) is not str:")
        else:
            lines.append("    else:")
        lines.append(f"        v = check{k}(v, {name!r})")
        lines.append(f"    values[{name!r}] = v")
    lines += [
        "    obj = _new(_cls)",
        "    obj.__dict__ = values",
        "    obj._validate()",
        "    return obj",
    ]
    exec("\n".join(lines), env)  # noqa: S102 - source built above from field names only
    fn = _MAP_DECODERS[cls] = env["decode_map"]
    return fn


class _Record:
    """Base of messages and their nested records: dict conversion with validation."""

    def to_dict(self) -> dict[str, Any]:
        """The message as a plain map (what goes on the wire)."""
        # Dataclass instances keep exactly their fields in __dict__: copy, then convert the
        # few values that are not plain (nested records, lists of them, numpy scalars).
        out = self.__dict__.copy()
        for k, v in out.items():
            if type(v) not in _PLAIN_TYPES:
                out[k] = _to_plain(v)
        return out

    @classmethod
    def _from_map(cls, data: dict, prefix: str = ""):
        if not isinstance(data, dict):
            raise MessageError(f"payload must be a map, got {type(data).__name__}")
        values = {}
        for spec in _specs(cls):
            if spec.name in data:
                fname = prefix + spec.name if prefix else spec.name
                values[spec.name] = spec.check(data[spec.name], fname)
            elif spec.required:
                raise MessageError("is missing", field=prefix + spec.name)
            else:
                values[spec.name] = spec.default() if spec.factory else spec.default
        # Unknown fields are ignored so that newer publishers can add fields. Every field is
        # checked above, so the dataclass __init__ is skipped (it is the costliest part).
        obj = object.__new__(cls)
        obj.__dict__ = values
        try:
            obj._validate()
        except MessageError as e:
            if e.field and prefix and not e.field.startswith(prefix):
                raise MessageError(e.reason, field=prefix + e.field) from None
            raise
        return obj

    def _validate(self) -> None:
        """Cross-field checks; raise MessageError. Overridden where needed."""


def _require(cond: bool, fieldname: str, reason: str) -> None:
    if not cond:
        raise MessageError(reason, field=fieldname)


def _pose3(values: list[float], fieldname: str) -> None:
    _require(len(values) == 3, fieldname, f"must have 3 values (x, y, theta), got {len(values)}")


class Message(_Record):
    """Base of every bus message. Subclasses are dataclasses with ``stamp`` and ``seq``."""

    TOPIC: ClassVar[str] = ""
    MAX_SIZE: ClassVar[int] = MAX_PAYLOAD

    def encode(self) -> bytes:
        """msgpack bytes of this message (validated first)."""
        self._validate()
        # The fields as they are (the same map as to_dict: msgpack converts what is not
        # plain through _pack_default), without copying them first.
        return _pack(self.__dict__)

    @classmethod
    def from_dict(cls, data: dict, *, key: str | None = None):
        """Build and validate a message from a plain map (e.g. JSON typed by a user).

        ``stamp`` defaults to now and ``seq`` to -1 when absent.
        """
        try:
            if isinstance(data, dict):
                return _map_decoder(cls)(data)
            return cls._from_map(data)  # says what the payload is instead of a map
        except MessageError as e:
            raise e.with_key(key) if key else e from None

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
            try:
                data = msgpack.unpackb(
                    bytes(payload),
                    raw=False,
                    strict_map_key=True,
                )
            except Exception as e:  # msgpack raises many types on garbage
                raise MessageError(f"not valid msgpack ({type(e).__name__}: {e})") from None
            if not isinstance(data, dict):
                raise MessageError(f"payload must be a msgpack map, got {type(data).__name__}")
            return cls.from_dict(data)
        except MessageError as e:
            raise e.with_key(key) if key else e from None
        except RecursionError:
            raise MessageError("payload nested too deeply", key=key) from None


# ---------------------------------------------------------------------------------------------
# Nested records.


@dataclass
class Rect(_Record):
    """An obstacle rectangle: centre (m), half-extents (m) and rotation (rad, CCW)."""

    cx: float
    cy: float
    half_w: float
    half_h: float
    angle: float = 0.0

    def _validate(self) -> None:
        _require(self.half_w > 0, "half_w", "must be > 0")
        _require(self.half_h > 0, "half_h", "must be > 0")


@dataclass
class Polygon(_Record):
    """An obstacle polygon: ``points`` are its vertices [[x, y], ...] (m), in order, at
    least three, not self-intersecting."""

    points: list[list[float]]

    def _validate(self) -> None:
        _require(len(self.points) >= 3, "points", f"needs >= 3 vertices, got {len(self.points)}")
        for i, p in enumerate(self.points):
            _require(len(p) == 2, f"points[{i}]", f"must be [x, y], got {len(p)} values")


@dataclass
class Grid(_Record):
    """An occupancy grid: ``data`` is ``width*height`` uint8 cells, row-major, row 0 at
    ``origin_y`` (the bottom), 0 = free and anything else = obstacle."""

    resolution: float
    origin_x: float
    origin_y: float
    width: int
    height: int
    data: bytes

    def _validate(self) -> None:
        _require(self.resolution > 0, "resolution", "must be > 0 (metres per cell)")
        _require(0 < self.width <= 100_000, "width", "must be in 1..100000 cells")
        _require(0 < self.height <= 100_000, "height", "must be in 1..100000 cells")
        _require(
            len(self.data) == self.width * self.height,
            "data",
            f"has {len(self.data)} bytes, expected width*height = {self.width * self.height}",
        )


@dataclass
class PlanStep(_Record):
    """One step of a plan: run ``gait`` for ``cycles`` full cycles."""

    gait: str
    cycles: int

    def _validate(self) -> None:
        _require(self.cycles >= 1, "cycles", f"must be >= 1, got {self.cycles}")
        _require(bool(self.gait), "gait", "must not be empty")


# ---------------------------------------------------------------------------------------------
# Messages.


@dataclass
class Pose(Message):
    """Measured hub pose in the world frame (m, m, rad)."""

    TOPIC: ClassVar[str] = "pose"
    x: float
    y: float
    theta: float
    stamp: float = 0.0
    seq: int = -1
    markers_seen: int = 4
    reconstructed: list[int] = field(default_factory=list)
    quality: float = 0.0
    source: str = ""

    def _validate(self) -> None:
        _require(0 <= self.markers_seen <= 64, "markers_seen", "must be in 0..64")
        _require(self.quality >= 0, "quality", "must be >= 0 (fit residual, m)")


@dataclass
class Goal(Message):
    """Goal position (m) and acceptance radius delta_goal (m)."""

    TOPIC: ClassVar[str] = "goal"
    x: float
    y: float
    radius: float = 0.05
    stamp: float = 0.0
    seq: int = -1

    def _validate(self) -> None:
        _require(self.radius > 0, "radius", f"must be > 0 m, got {self.radius}")


@dataclass
class World(Message):
    """Obstacle map of the floor in world metres, with optional start and goal.

    Obstacles are rectangles, polygons, an occupancy grid, or any of them together (their
    union).
    """

    TOPIC: ClassVar[str] = "world"
    name: str
    width: float
    height: float
    obstacles: list[Rect] = field(default_factory=list)
    grid: Grid | None = None
    start: list[float] | None = None
    goal: list[float] | None = None
    goal_radius: float = 0.05
    stamp: float = 0.0
    seq: int = -1
    source: str = ""
    polygons: list[Polygon] = field(default_factory=list)

    def _validate(self) -> None:
        _require(self.width > 0, "width", "must be > 0 m")
        _require(self.height > 0, "height", "must be > 0 m")
        _require(self.goal_radius > 0, "goal_radius", "must be > 0 m")
        if self.start is not None:
            _pose3(self.start, "start")
        if self.goal is not None:
            _require(
                len(self.goal) == 2, "goal", f"must have 2 values (x, y), got {len(self.goal)}"
            )
        for name, items in (("obstacles", self.obstacles), ("polygons", self.polygons)):
            for i, r in enumerate(items):
                try:
                    r._validate()
                except MessageError as e:
                    raise MessageError(e.reason, field=f"{name}[{i}].{e.field}") from None
        if self.grid is not None:
            try:
                self.grid._validate()
            except MessageError as e:
                raise MessageError(e.reason, field=f"grid.{e.field}") from None


@dataclass
class Plan(Message):
    """A gait plan. ``predicted`` holds [x, y, theta] of the start and after every gait cycle
    (so ``len(predicted) == 1 + sum(step.cycles)``). ``status`` is ``ok`` or ``no_plan`` (then
    ``no_plan_reason`` says why and ``steps`` is empty)."""

    TOPIC: ClassVar[str] = "plan"
    plan_id: int
    steps: list[PlanStep]
    predicted: list[list[float]]
    reason: str = "initial"
    cost: float = 0.0
    start: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    goal: list[float] = field(default_factory=lambda: [0.0, 0.0])
    goal_radius: float = 0.05
    status: str = "ok"
    no_plan_reason: str = ""
    expansions: int = 0
    planning_time: float = 0.0
    stamp: float = 0.0
    seq: int = -1

    def _validate(self) -> None:
        _require(self.reason in PLAN_REASONS, "reason", f"must be one of {PLAN_REASONS}")
        _require(self.status in ("ok", "no_plan"), "status", "must be 'ok' or 'no_plan'")
        _pose3(self.start, "start")
        _require(len(self.goal) == 2, "goal", "must have 2 values (x, y)")
        for i, p in enumerate(self.predicted):
            _pose3(p, f"predicted[{i}]")
        for i, s in enumerate(self.steps):
            try:
                s._validate()
            except MessageError as e:
                raise MessageError(e.reason, field=f"steps[{i}].{e.field}") from None
        if self.status == "ok" and self.predicted:
            n = 1 + sum(s.cycles for s in self.steps)
            _require(
                len(self.predicted) == n,
                "predicted",
                f"has {len(self.predicted)} poses, expected 1 + total cycles = {n}",
            )


def _check_states(states: list[int], fieldname: str = "states") -> None:
    _require(len(states) >= 1, fieldname, "must have at least one state")
    _require(len(states) <= 64, fieldname, "must have at most 64 states")
    for i, s in enumerate(states):
        _require(1 <= s <= 16, f"{fieldname}[{i}]", f"state must be in 1..16, got {s}")


@dataclass
class GaitCommand(Message):
    """Run ``gait`` (its cycle of robot ``states``, numbers 1..16) for ``cycles`` cycles.

    ``command_id`` identifies the command in every status that answers it (-1: the bridge
    uses ``seq``). ``state_duration`` is the time per state in seconds (0.45 on the robot).
    """

    TOPIC: ClassVar[str] = "gait/command"
    gait: str
    states: list[int]
    cycles: int
    command_id: int = -1
    state_duration: float = 0.45
    plan_id: int = -1
    stamp: float = 0.0
    seq: int = -1

    def _validate(self) -> None:
        _require(bool(self.gait), "gait", "must not be empty")
        _check_states(self.states)
        _require(0 <= self.cycles <= 100_000, "cycles", f"must be in 0..100000, got {self.cycles}")
        _require(0.01 <= self.state_duration <= 60, "state_duration", "must be in 0.01..60 seconds")


@dataclass
class GaitStatus(Message):
    """Progress of a gait command, published by the bridge.

    ``kind``: ``accepted`` (command taken), ``state`` (a state began), ``cycle`` (a cycle
    completed), ``done`` (all cycles completed), ``error`` (the command failed, see ``error``),
    ``stopped`` (stopped by estop or a stop request). ``cycle`` counts completed cycles,
    ``state`` is the current state number (0 when unknown), ``done`` is true on the last
    status of a command.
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
    stamp: float = 0.0
    seq: int = -1

    def _validate(self) -> None:
        _require(self.kind in GAIT_STATUS_KINDS, "kind", f"must be one of {GAIT_STATUS_KINDS}")
        _require(0 <= self.state <= 16, "state", f"must be in 0..16, got {self.state}")
        _require(self.cycle >= 0, "cycle", "must be >= 0")


@dataclass
class SupervisorStatus(Message):
    """Closed-loop supervisor state, published at a steady rate.

    Errors are between the measured pose and the plan's predicted pose (m, rad); they and
    ``distance_to_goal`` (m) are null while unknown.
    """

    TOPIC: ClassVar[str] = "supervisor/status"
    mode: str
    distance_to_goal: float | None = None
    position_error: float | None = None
    heading_error: float | None = None
    replans: int = 0
    plan_id: int = -1
    gait: str = ""
    cycles_done: int = 0
    reason: str = ""
    stamp: float = 0.0
    seq: int = -1

    def _validate(self) -> None:
        _require(self.mode in SUPERVISOR_MODES, "mode", f"must be one of {SUPERVISOR_MODES}")


@dataclass
class Estop(Message):
    """Emergency stop: relax all limbs. ``active=False`` releases a previous stop."""

    TOPIC: ClassVar[str] = "estop"
    reason: str
    active: bool = True
    source: str = ""
    stamp: float = 0.0
    seq: int = -1


@dataclass
class Frame(Message):
    """An overhead camera frame. ``encoding`` ``bgr8`` (``data`` is height*width*3 bytes),
    ``mono8`` (height*width) or ``jpeg``. When a frame is decoded whose pixels come last in
    the map (as this package writes frames), ``data`` is a read-only ``memoryview`` of the
    payload, not a copy of its megabyte (``bytes(frame.data)`` makes one)."""

    TOPIC: ClassVar[str] = "camera/frame"
    MAX_SIZE: ClassVar[int] = MAX_FRAME_PAYLOAD
    width: int
    height: int
    encoding: str
    data: bytes
    stamp: float = 0.0
    seq: int = -1
    camera: str = ""

    def _validate(self) -> None:
        _require(self.encoding in FRAME_ENCODINGS, "encoding", f"must be one of {FRAME_ENCODINGS}")
        _require(0 < self.width <= 16384, "width", f"must be in 1..16384, got {self.width}")
        _require(0 < self.height <= 16384, "height", f"must be in 1..16384, got {self.height}")
        channels = {"bgr8": 3, "mono8": 1}.get(self.encoding)
        if channels is not None:
            expected = self.width * self.height * channels
            _require(
                len(self.data) == expected,
                "data",
                f"has {len(self.data)} bytes, expected {self.width}x{self.height}x{channels}"
                f" = {expected} for {self.encoding}",
            )
        else:
            _require(self.data[:2] == b"\xff\xd8", "data", "is not a JPEG (no SOI marker)")

    def encode(self) -> bytes:
        """msgpack bytes of the frame, the same map as every message's.

        The pixel bytes are appended once after a hand-written bin header instead of going
        through msgpack's growing buffer, which copies a 1 MB frame several times (~1 ms).
        """
        self._validate()
        fields = dict(self.__dict__)
        data = fields.pop("data")
        fields["data"] = None  # packed last as nil (one byte, 0xc0), replaced by the pixels
        head = _pack(fields)
        size = len(data)
        if size < 256:
            bin_head = b"\xc4" + size.to_bytes(1, "big")
        elif size < 65536:
            bin_head = b"\xc5" + size.to_bytes(2, "big")
        else:
            bin_head = b"\xc6" + size.to_bytes(4, "big")
        return b"".join((memoryview(head)[:-1], bin_head, data))

    @classmethod
    def decode(cls, payload: bytes, *, key: str | None = None):
        """Decode and validate a frame; raise MessageError on anything malformed.

        When the pixels are the map's last value (as :meth:`encode` writes them), ``data``
        is a read-only ``memoryview`` of ``payload`` instead of a copy of its megabyte
        (``bytes(frame.data)`` copies when bytes are needed); any other layout goes through
        the general decoder.
        """
        if isinstance(payload, bytes) and len(payload) > 65536:
            fast = cls._decode_tail_pixels(payload, key)
            if fast is not None:
                return fast
        return super().decode(payload, key=key)

    @classmethod
    def _decode_tail_pixels(cls, payload: bytes, key: str | None):
        # The fields before the pixels are a few small scalars: look for the "data" key with
        # a bin32 header near the start, whose length runs exactly to the payload's end.
        i = payload.find(b"\xa4data\xc6", 1, 1024)
        if i < 0 or len(payload) > cls.MAX_SIZE:
            return None
        start = i + 10
        if int.from_bytes(payload[i + 6 : start], "big") != len(payload) - start:
            return None
        # The head with the pixels replaced by nil must be a whole map on its own, else the
        # match was inside another field: then the general decoder decides.
        try:
            data = msgpack.unpackb(payload[: i + 5] + b"\xc0", raw=False, strict_map_key=True)
        except Exception:
            return None
        if not isinstance(data, dict) or "data" not in data or data["data"] is not None:
            return None
        data["data"] = memoryview(payload)[start:]
        try:
            return cls.from_dict(data)
        except MessageError as e:
            raise e.with_key(key) if key else e from None

    def summary(self) -> dict[str, Any]:
        """The frame's fields with ``data`` replaced by its length (for printing)."""
        d = self.to_dict()
        d["data"] = f"<{len(self.data)} bytes>"
        return d


@dataclass
class SimTruth(Message):
    """Ground-truth state of the simulated robot: hub pose (m, rad), robot state 1..16,
    collisions so far and simulated time (s)."""

    TOPIC: ClassVar[str] = "sim/truth"
    x: float
    y: float
    theta: float
    state: int = 1
    collisions: int = 0
    sim_time: float = 0.0
    stamp: float = 0.0
    seq: int = -1

    def _validate(self) -> None:
        _require(1 <= self.state <= 16, "state", f"must be in 1..16, got {self.state}")


@dataclass
class LimbState(Message):
    """The limb state a board (the emulator, or real firmware's telemetry) has just entered:
    robot state number 1..16 (limb 1 the most significant bit). The simulated body follows
    these, so the bridge talks real bytes to an emulated board that moves a simulated robot."""

    TOPIC: ClassVar[str] = "sim/limbs"
    state: int
    board_millis: int = -1
    source: str = ""
    stamp: float = 0.0
    seq: int = -1

    def _validate(self) -> None:
        _require(1 <= self.state <= 16, "state", f"must be in 1..16, got {self.state}")


@dataclass
class Event(Message):
    """Something notable: ``kind`` is a short machine-readable tag (``tracking_lost``,
    ``collision``, ``replan``, ``serial_fault``...), ``message`` the human sentence,
    ``data`` free-form details."""

    TOPIC: ClassVar[str] = "events"
    kind: str
    message: str = ""
    source: str = ""
    level: str = "info"
    data: dict[str, Any] = field(default_factory=dict)
    stamp: float = 0.0
    seq: int = -1

    def _validate(self) -> None:
        _require(self.level in EVENT_LEVELS, "level", f"must be one of {EVENT_LEVELS}")
        _require(bool(self.kind), "kind", "must not be empty")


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
