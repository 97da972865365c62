"""The msgpack codec of the terresoro bus: message types (:mod:`common.messages`) to bytes
and back, and msgspec's validation errors in this package's words.

- :func:`encode`: msgpack bytes of a message, validated first;
- :func:`decode`: a payload as a given message type; :func:`from_dict` the same for a plain
  map (JSON typed by a user);
- :func:`decode_for_key`: a sample by its key, typed for the project's topics, else a plain
  map; :func:`type_for_topic` / :func:`type_for_key` say which type a topic carries.

msgspec packs a Struct's fields in declaration order (the map this package has always
written) and checks every field's type, fixed choices included, while it decodes, in C.
Decoding anything malformed raises :class:`~common.messages.MessageError`, whose text names
the key (when known), the field and the reason; nothing else escapes. ``stamp`` and ``seq``
may be left out of a payload: :func:`decode` fills ``stamp`` with the time of decoding and
``seq`` with -1.

``Message.encode()``, ``Message.decode()``, ``Message.from_dict()`` and ``to_dict()`` call
these functions.
"""

from __future__ import annotations

import enum
import re
import time
from typing import Any

import msgpack
import msgspec

from common.keys import ESTOP_RELEASE, base_topic, event_agent
from common.messages import MAX_PAYLOAD, TOPIC_TYPES, Message, MessageError

__all__ = [
    "encode",
    "decode",
    "from_dict",
    "decode_for_key",
    "type_for_topic",
    "type_for_key",
    "to_builtins",
    "wire_map",
]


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
_DECODERS: dict[type, tuple[msgspec.msgpack.Decoder, dict[str, tuple[str, ...]]]] = {}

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
_BAD_CHOICE = re.compile(r"Invalid enum value .*")


def _choices(cls: type) -> dict[str, tuple[str, ...]]:
    """The allowed values of each fixed-choice field of ``cls`` (an ``enum`` field)."""
    out = {}
    for f in msgspec.structs.fields(cls):
        if isinstance(f.type, type) and issubclass(f.type, enum.Enum):
            out[f.name] = tuple(c.value for c in f.type)
    return out


def _message_error(err: msgspec.ValidationError, choices: dict) -> MessageError:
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
    elif _BAD_CHOICE.fullmatch(text) and field in choices:
        reason = f"must be one of {choices[field]}"
    else:
        reason = text
    if not field and reason.startswith("must be a map"):
        reason = "payload " + reason
    return MessageError(reason, field=field or None)


def _decode_struct(cls: type, payload: Any) -> Any:
    entry = _DECODERS.get(cls)
    if entry is None:
        entry = _DECODERS[cls] = (msgspec.msgpack.Decoder(cls), _choices(cls))
    try:
        return entry[0].decode(payload)
    except msgspec.ValidationError as e:
        raise _message_error(e, entry[1]) from None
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


def to_builtins(record: msgspec.Struct) -> dict[str, Any]:
    """A message or record as a plain map (what goes on the wire); bytes stay bytes, fixed
    choices are their strings."""
    return msgspec.to_builtins(
        record, builtin_types=(bytes, bytearray, memoryview), enc_hook=_enc_hook
    )


def encode(msg: Message) -> bytes:
    """msgpack bytes of ``msg`` (validated first; raises MessageError). Its type's
    ``LATE_FIELDS`` are left out while they hold their defaults (the bytes a message that
    does not use them has always had)."""
    msg._validate()
    late = msg.LATE_FIELDS
    if late and all(_is_default(msg, name) for name in late):
        return _ENCODER.encode(wire_map(msg))
    return _ENCODER.encode(msg)


def wire_map(msg: Message) -> dict[str, Any]:
    """``msg`` as the plain map that goes on the wire: its fields in order, less the
    ``LATE_FIELDS`` when they all hold their defaults (see :func:`encode`)."""
    data = to_builtins(msg)
    late = getattr(msg, "LATE_FIELDS", ())
    if late and all(_is_default(msg, name) for name in late):
        for name in late:
            del data[name]
    return data


def _is_default(msg: Message, name: str) -> bool:
    value = getattr(msg, name)
    return value == "" or value == [] or value is None or value == {} or value is False


def decode(cls: type[Message], payload: bytes, *, key: str | None = None) -> Message:
    """Decode and validate msgpack ``payload`` as a ``cls`` message; raise MessageError
    naming ``key`` on anything malformed."""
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
        if key is not None and cls is _EVENT:
            _source_from_key(msg, key)
        return msg
    except MessageError as e:
        raise e.with_key(key) if key else e from None
    except RecursionError:
        raise MessageError("payload nested too deeply", key=key) from None


def _unknown_fields(cls: type[Message], data: dict) -> str:
    """What is wrong with the fields of ``data`` that ``cls`` does not have ("" if none):
    each named, with the field it likely meant."""
    import difflib

    names = [f.encode_name for f in msgspec.structs.fields(cls)]
    unknown = [k for k in data if k not in names]
    if not unknown:
        return ""
    parts = []
    for k in unknown:
        near = difflib.get_close_matches(str(k), names, n=1)
        parts.append(f"{k!r}" + (f" (did you mean {near[0]!r}?)" if near else ""))
    return (
        f"unknown field{'s' if len(unknown) > 1 else ''} {', '.join(parts)}; "
        f"{cls.__name__} has {', '.join(names)}"
    )


def from_dict(
    cls: type[Message], data: dict, *, key: str | None = None, strict: bool = False
) -> Message:
    """Build and validate a ``cls`` message from a plain map (e.g. JSON typed by a user).

    ``stamp`` defaults to now and ``seq`` to -1 when absent. The map goes through the same
    checks as a payload off the bus. ``strict`` (a hand-written message: ``terresoro pub``)
    refuses fields the type does not have, naming them next to any other fault; receivers
    stay tolerant of fields they do not know (a newer sender's).
    """
    try:
        if not isinstance(data, dict):
            raise MessageError(f"payload must be a map, got {type(data).__name__}")
        payload = _pack_map(data)
    except MessageError as e:
        raise e.with_key(key) if key else e from None
    unknown = _unknown_fields(cls, data) if strict else ""
    try:
        msg = decode(cls, payload, key=key)
    except MessageError as e:
        if unknown:
            raise MessageError(f"{e.reason}; {unknown}", field=e.field, key=key) from None
        raise
    if unknown:
        raise MessageError(unknown, key=key)
    return msg


# Topics that carry another topic's message type: a secure deployment's estop releases
# (common.keys.ESTOP_RELEASE, only the planner's and the operators' hosts may put there).
ALIASES: dict[str, str] = {ESTOP_RELEASE: "estop"}


def type_for_topic(topic: str) -> type[Message] | None:
    """Message type carried on ``topic`` (e.g. ``gait/status``; ``events/<agent>`` carries
    events), or None for other topics."""
    topic = base_topic(topic)
    return TOPIC_TYPES.get(ALIASES.get(topic, topic))


_EVENT = TOPIC_TYPES["events"]


def _source_from_key(event: Message, key: str) -> None:
    """An event on ``events/<agent>`` is that agent's, whatever its payload says: the key
    is what a secure deployment's routers check (:mod:`common.keys`). A payload ``source``
    that disagrees is overwritten and kept in ``data["claimed_source"]`` (flagged: a bug,
    or a host speaking for another agent); the plain ``events`` key keeps the payload's."""
    agent = event_agent(key)
    if agent is None or event.source == agent:
        return
    if event.source:
        event.data = {**event.data, "claimed_source": event.source}
    event.source = agent


def type_for_key(key: str) -> type[Message] | None:
    """Message type of a full key ``terresoro/<robot>/<topic>``, or None when not typed."""
    parts = str(key).split("/", 2)
    if len(parts) < 3 or parts[0] != "terresoro":
        return None
    return type_for_topic(parts[2])


def decode_for_key(key: str, payload: bytes) -> Message | dict:
    """Decode a sample by its key: a typed message for known topics, else a plain msgpack map.

    Raises MessageError for malformed payloads either way.
    """
    cls = type_for_key(key)
    if cls is not None:
        return decode(cls, payload, key=key)
    try:
        if len(payload) > MAX_PAYLOAD:
            raise MessageError(f"payload of {len(payload)} bytes is over the limit")
        try:
            return msgpack.unpackb(bytes(payload), raw=False)
        except Exception as e:
            raise MessageError(f"not valid msgpack ({type(e).__name__}: {e})") from None
    except MessageError as e:
        raise e.with_key(key) from None
