"""A synthesized gait library file: the project's gait-library TOML plus its record.

The file is what :func:`common.gaits.load_library` reads (``terresoro demo --gaits FILE``,
the planner), with R and T1..TN as ``[[gait]]`` tables whose motion and covariance are the
SE(2) predictions, and the library's ``robot`` and ``surface`` (written only when they are
not the paper's robot and the unnamed surface: a four-limb library with no surface is the
file it always was; ``common/gaits.py`` documents the format). After them, a
``[synthesis]`` table (ignored by the loader) records how the library was made: the weights, the primitives' provenance, every gait solved (direction
or sense, objective, linear sums, predictions, cuts) and the warnings::

    [synthesis]            # made_by, primitives file, warnings
    [synthesis.weights]    # alpha_t ... directions_deg
    [synthesis.provenance] # where the primitives came from
    [[synthesis.solved]]   # one per direction and sense, and T2..TN (a rotated one also
                           # with expected_direction_deg: T1's direction + k 360/N)

:func:`save_libraries` writes several surfaces' syntheses of one robot into one file, a
``[[library]]`` section per surface with its record as ``[library.synthesis]``.
"""

from __future__ import annotations

import tomllib
from dataclasses import asdict
from pathlib import Path

from agents.gaits.synthesis import Synthesis
from common import toml_file
from common.gaits import DEFAULT_ROBOT, LIBRARY_HEADER, GaitError, GaitLibraries

__all__ = ["save_library", "save_libraries", "read_record", "toml_data"]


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


def _record(result: Synthesis, made_by: str) -> dict:
    """The ``[synthesis]`` table of one synthesis (module docstring)."""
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
    return toml_data(record)


def _write(data: dict, p: Path) -> Path:
    text = toml_file.dumps(data, LIBRARY_HEADER)
    tomllib.loads(text)  # never write a file the loader would refuse
    return toml_file.write_text(p, text)


def save_library(result: Synthesis, path: str | Path, name: str = "", made_by: str = "") -> Path:
    """Write the library with its ``[synthesis]`` record (atomically); returns the path."""
    p = Path(path)
    data = result.library(name or p.stem).to_toml_data()
    data["synthesis"] = _record(result, made_by)
    return _write(data, p)


def save_libraries(results: list[Synthesis], path: str | Path, made_by: str = "") -> Path:
    """Write one robot's syntheses, one per surface, as a ``[[library]]`` section each
    (named after its surface, with its ``[library.synthesis]`` record); returns the path.
    Refuses (GaitError) syntheses of two robots, an unnamed surface, or a surface twice."""
    if not results:
        raise GaitError("save_libraries: no synthesis to write")
    libs = GaitLibraries(results[0].robot)
    for r in results:
        if not r.surface:
            raise GaitError("save_libraries: every synthesis needs its surface named")
        libs.add(r.library(r.surface), f"synthesis for surface {r.surface!r}")
    data = libs.to_toml_data() if len(results) > 1 else None
    if data is None:  # one surface: still a section, so more can join it
        data = {"robot": libs.robot} if libs.robot != DEFAULT_ROBOT else {}
        data["library"] = [results[0].library(results[0].surface).to_toml_data(section=True)]
    for section, r in zip(data["library"], results, strict=True):
        section["synthesis"] = _record(r, made_by)
    return _write(data, Path(path))


def read_record(path: str | Path, surface: str | None = None) -> dict:
    """The ``[synthesis]`` table of a library file, or of its section for ``surface`` ({}
    when it has none)."""
    doc = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    if surface is None:
        return doc.get("synthesis", {})
    for section in doc.get("library", []):
        if section.get("surface") == surface:
            return section.get("synthesis", {})
    return {}
