"""The rule by which the open-source Foxglove viewers (Lichtblick, the old Foxglove Studio)
read a channel's JSON Schema, applied in Python: what they refuse is refused here too
("Unsupported type"), though a JSON Schema validator (ajv) accepts it.

Their reader walks ``properties``: the root and every nested object must say
``"type": "object"`` and list ``properties``; a property's ``type`` is one string among
boolean, string, number, integer, object, array (an array's ``items`` the same, but no
array of arrays); ``oneOf`` only as numeric constants; a string's ``contentEncoding`` only
base64 (not in an array). Anything else (``["number", "null"]``, ``"null"``, ``anyOf``,
``$ref``, a missing ``type``) makes them drop the whole channel.
"""

from __future__ import annotations

from typing import Any

__all__ = ["viewer_refusals"]

_SCALARS = {"boolean", "string", "number", "integer"}


def viewer_refusals(schema: dict[str, Any], where: str = "") -> list[str]:
    """Why the viewers would refuse ``schema`` (one line per offending field; [] if none)."""
    out: list[str] = []
    _object(schema, where or str(schema.get("title", "schema")), out)
    return out


def _object(schema: Any, path: str, out: list[str]) -> None:
    if not isinstance(schema, dict) or schema.get("type") != "object":
        out.append(f'{path}: expected "type": "object", got {_type(schema)}')
        return
    props = schema.get("properties")
    if not isinstance(props, dict):
        out.append(f"{path}: an object without properties")
        return
    for name, prop in props.items():
        _field(prop, f"{path}.{name}", out)


def _type(node: Any) -> str:
    return repr(node.get("type")) if isinstance(node, dict) else repr(node)


def _field(prop: Any, path: str, out: list[str]) -> None:
    if isinstance(prop, dict) and isinstance(prop.get("oneOf"), list):
        if not all(
            isinstance(a, dict) and isinstance(a.get("const"), (int, float)) for a in prop["oneOf"]
        ):
            out.append(f"{path}: oneOf alternatives must have number values")
        return
    t = prop.get("type") if isinstance(prop, dict) else None
    if t == "string":
        if prop.get("contentEncoding") not in (None, "base64"):
            out.append(f"{path}: unsupported contentEncoding {prop['contentEncoding']!r}")
    elif isinstance(t, str) and t in _SCALARS:
        pass
    elif t == "object":
        _object(prop, path, out)
    elif t == "array":
        items = prop.get("items")
        it = items.get("type") if isinstance(items, dict) else None
        if it == "string" and items.get("contentEncoding") is not None:
            out.append(f"{path}[]: unsupported contentEncoding in an array")
        elif it == "object":
            _object(items, f"{path}[]", out)
        elif not (isinstance(it, str) and it in _SCALARS):
            out.append(f"{path}[]: unsupported type {_type(items)} for an array item")
    else:
        out.append(f"{path}: unsupported type {_type(prop)}")
