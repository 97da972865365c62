"""JSON Schemas of the bus messages, for the recorder's MCAP channels.

Each recorded channel of a typed topic carries the schema of its message type (encoding
``jsonschema``), so that a log can be understood without this project's source: the
payloads themselves are msgpack maps with exactly these fields. The schemas are msgspec's,
from the message Structs (:mod:`common.message_schema`), nested records inlined.
"""

from __future__ import annotations

import functools
import json
from typing import Any

from common.codec import type_for_key
from common.message_schema import message_schema
from common.messages import TOPIC_TYPES, Message

__all__ = ["json_schema", "schema_bytes", "schema_for_key", "SCHEMA_ENCODING"]

SCHEMA_ENCODING = "jsonschema"


def json_schema(cls: type[Message]) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of message type ``cls``'s msgpack map."""
    return message_schema(cls)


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
