"""JSON Schemas of the bus messages, derived from the dataclasses in ``common.messages``.

Each recorded channel of a typed topic carries the schema of its message type (encoding
``jsonschema``), so that a log can be understood without this project's source: the
payloads themselves are msgpack maps with exactly these fields.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import types
import typing
from typing import Any, Union

from common.messages import TOPIC_TYPES, Message, _Record, type_for_key

__all__ = ["json_schema", "schema_bytes", "schema_for_key", "SCHEMA_ENCODING"]

SCHEMA_ENCODING = "jsonschema"


def _type_schema(tp: Any) -> dict[str, Any]:
    origin = typing.get_origin(tp)
    if origin in (Union, types.UnionType):
        return {"anyOf": [_type_schema(a) for a in typing.get_args(tp)]}
    if tp is type(None):
        return {"type": "null"}
    if tp is float:
        return {"type": "number"}
    if tp is int:
        return {"type": "integer"}
    if tp is bool:
        return {"type": "boolean"}
    if tp is str:
        return {"type": "string"}
    if tp is bytes:
        # msgpack bin; JSON Schema has no bytes type, so say so for foreign readers.
        return {"type": "string", "contentEncoding": "msgpack-bin"}
    if origin is list:
        (item,) = typing.get_args(tp)
        return {"type": "array", "items": _type_schema(item)}
    if origin is dict or tp is Any:
        return {"type": "object"} if origin is dict else {}
    if isinstance(tp, type) and issubclass(tp, _Record):
        return _record_schema(tp)
    return {}


def _record_schema(cls: type) -> dict[str, Any]:
    hints = typing.get_type_hints(cls)
    props: dict[str, Any] = {}
    required: list[str] = []
    for f in dataclasses.fields(cls):
        props[f.name] = _type_schema(hints[f.name])
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            required.append(f.name)
    out: dict[str, Any] = {"type": "object", "properties": props}
    if required:
        out["required"] = required
    if cls.__doc__:
        out["description"] = " ".join(cls.__doc__.split())
    return out


def json_schema(cls: type[Message]) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of message type ``cls``'s msgpack map."""
    schema = {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": cls.__name__}
    schema.update(_record_schema(cls))
    return schema


@functools.cache
def schema_bytes(cls: type[Message]) -> bytes:
    """``json_schema(cls)`` as compact UTF-8 JSON (what goes into the MCAP Schema record)."""
    return json.dumps(json_schema(cls), separators=(",", ":"), sort_keys=True).encode()


def schema_for_key(key: str) -> tuple[str, bytes] | None:
    """(schema name, schema bytes) of the message type on ``key``, or None for raw keys.

    The name is ``terresoro.<Type>`` (e.g. ``terresoro.Pose``).
    """
    cls = type_for_key(key)
    if cls is None:
        return None
    return f"terresoro.{cls.__name__}", schema_bytes(cls)


def type_for_schema_name(name: str) -> type[Message] | None:
    """The message type named by a schema name written by :func:`schema_for_key`."""
    if not name.startswith("terresoro."):
        return None
    wanted = name.split(".", 1)[1]
    for cls in TOPIC_TYPES.values():
        if cls.__name__ == wanted:
            return cls
    return None
