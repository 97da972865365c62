"""Rows of ``terresoro eval --json``: one JSON object a line out, and read back for
``--from-json``. JSON has no NaN or infinity: they travel as null."""

from __future__ import annotations

import json
import math

__all__ = ["load_rows", "json_safe"]


def load_rows(paths) -> list[dict]:
    """Rows printed by ``--json`` (one object a line), from several files, sorted by world,
    noise and variant; null figures become NaN again. A bad line is refused with its file
    and line number."""
    rows = []
    for path in paths:
        try:
            lines = open(path, encoding="utf-8").read().splitlines()
        except OSError as e:
            raise ValueError(f"cannot read eval rows {path}: {e.strerror or e}") from None
        for n, line in enumerate(lines, 1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
                row["world"], row["runs"], row["success"]  # noqa: B018 (must be there)
            except (json.JSONDecodeError, KeyError, TypeError) as e:
                raise ValueError(f"{path}:{n}: not a row of terresoro eval --json ({e})") from None
            rows.append({k: v if k == "failures" else _nan_back(v) for k, v in row.items()})
    rows.sort(key=lambda r: (r["world"], r.get("noise") or 0.0, r.get("variant", "")))
    return rows


def _nan_back(v):
    if v is None:
        return math.nan
    if isinstance(v, list):
        return [_nan_back(x) for x in v]
    return v


def json_safe(v):
    """NaN (no successful run to time) and infinity (no obstacle near) become null, in
    lists too: JSON has neither."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_safe(x) for x in v]
    return v
