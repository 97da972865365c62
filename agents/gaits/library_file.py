"""A synthesized gait library file: the project's gait-library TOML plus its record.

The file is what :func:`common.gaits.load_library` reads (``terresoro demo --gaits FILE``,
the planner), with R and T1..TN as ``[[gait]]`` tables whose motion and covariance are the
SE(2) predictions, and the library's ``robot`` and ``surface`` (written only when they are
not the paper's robot and the unnamed surface: a four-limb library with no surface is the
file it always was; ``common/gaits.py`` documents the format). After them, a ``[synthesis]`` table (ignored by the loader) records how
the library was made: the weights, the primitives' provenance, every gait solved (direction
or sense, objective, linear sums, predictions, cuts) and the warnings::

    [synthesis]            # made_by, primitives file, warnings
    [synthesis.weights]    # alpha_t ... directions_deg
    [synthesis.provenance] # where the primitives came from
    [[synthesis.solved]]   # one per direction and sense, and T2..TN (a rotated one also
                           # with expected_direction_deg: T1's direction + k 360/N)
"""

from __future__ import annotations

import tomllib
from dataclasses import asdict
from pathlib import Path

from agents.gaits.synthesis import Synthesis
from common import toml_file
from common.gaits import LIBRARY_HEADER

__all__ = ["save_library", "read_record", "toml_data"]


def toml_data(v):
    """``v`` as values TOML writes: numpy arrays and scalars as lists and numbers, tuples as
    lists, and dict entries that are None left out (TOML has no null)."""
    if isinstance(v, dict):
        return {str(k): toml_data(x) for k, x in v.items() if x is not None}
    if isinstance(v, (list, tuple)):
        return [toml_data(x) for x in v]
    if hasattr(v, "tolist"):
        return toml_data(v.tolist())
    return v


def save_library(result: Synthesis, path: str | Path, name: str = "", made_by: str = "") -> Path:
    """Write the library with its ``[synthesis]`` record (atomically); returns the path."""
    p = Path(path)
    data = result.library(name or p.stem).to_toml_data()
    record = {
        "made_by": made_by or "agents.gaits.synthesis.synthesize",
        "warnings": list(result.warnings),
        "weights": asdict(result.weights),
        "provenance": result.provenance,
    }
    solved = []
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
        if g.expected_direction_deg is not None:
            d["expected_direction_deg"] = g.expected_direction_deg
        solved.append(d)
    if solved:
        record["solved"] = solved
    data["synthesis"] = toml_data(record)
    text = toml_file.dumps(data, LIBRARY_HEADER)
    tomllib.loads(text)  # never write a file the loader would refuse
    return toml_file.write_text(p, text)


def read_record(path: str | Path) -> dict:
    """The ``[synthesis]`` table of a library file ({} when it has none)."""
    return tomllib.loads(Path(path).read_text(encoding="utf-8")).get("synthesis", {})
