"""A synthesized gait library file: the project's gait-library TOML plus its record.

The file is what :func:`common.gaits.load_library` reads (``terresoro demo --gaits FILE``,
the planner), with R and T1..T4 as ``[[gait]]`` tables whose motion and covariance are the
SE(2) predictions. After them, a ``[synthesis]`` table (ignored by the loader) records how
the library was made: the weights, the primitives' provenance, every gait solved (direction
or sense, objective, linear sums, predictions, cuts) and the warnings::

    [synthesis]            # made_by, primitives file, warnings
    [synthesis.weights]    # alpha_t ... directions_deg
    [synthesis.provenance] # where the primitives came from
    [[synthesis.solved]]   # one per direction and sense, and T2..T4
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict
from pathlib import Path

from agents.gaits.synthesis import Synthesis

__all__ = ["save_library", "read_record", "toml_value"]


def toml_value(v) -> str:
    """A TOML value: numbers, booleans, strings, lists, and dicts as inline tables."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        esc = v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
        return f'"{esc}"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        items = ", ".join(f"{_key(k)} = {toml_value(x)}" for k, x in v.items() if x is not None)
        return "{" + items + "}"
    if hasattr(v, "tolist"):
        return toml_value(v.tolist())
    raise TypeError(f"cannot write {type(v).__name__} {v!r} as TOML")


def _key(k: str) -> str:
    k = str(k)
    return k if k.replace("_", "").replace("-", "").isalnum() else toml_value(k)


def _table(header: str, d: dict) -> list[str]:
    lines = ["", header]
    lines += [f"{_key(k)} = {toml_value(v)}" for k, v in d.items() if v is not None]
    return lines


def save_library(result: Synthesis, path: str | Path, name: str = "", made_by: str = "") -> Path:
    """Write the library with its ``[synthesis]`` record (atomically); returns the path."""
    p = Path(path)
    lib = result.library(name or p.stem)
    lines = [lib.to_toml().rstrip("\n")]
    head = {
        "made_by": made_by or "agents.gaits.synthesis.synthesize",
        "warnings": list(result.warnings),
    }
    lines += _table("[synthesis]", head)
    lines += _table("[synthesis.weights]", asdict(result.weights))
    lines += _table("[synthesis.provenance]", result.provenance)
    for g in result.gaits:
        d = g.to_json()
        pred = d.pop("predicted")
        d["linear"] = pred["linear"]
        d["predicted_mean"] = pred["mean"]
        d["predicted_cov"] = pred["cov"]
        d["source"] = g.source
        d["cuts"] = g.cuts
        d["solves"] = g.solves
        d["seconds"] = round(g.seconds, 4)
        lines += _table("[[synthesis.solved]]", d)
    text = "\n".join(lines) + "\n"
    tomllib.loads(text)  # never write a file the loader would refuse
    tmp = p.with_suffix(p.suffix + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(p)
    return p


def read_record(path: str | Path) -> dict:
    """The ``[synthesis]`` table of a library file ({} when it has none)."""
    return tomllib.loads(Path(path).read_text(encoding="utf-8")).get("synthesis", {})
