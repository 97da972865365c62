"""``terresoro gaits identify``: which surface each completed cycle of a run was walked on.

Offline, no bus: the cycles of a run (:mod:`agents.gaits.identify_runs`: a recorded MCAP
run, a raw three-limb gait run ``.npz``, or ``gaits characterize --json`` output whose runs
are taken end to end) go one by one through the surface filter
(:class:`agents.planner.surface_filter.SurfaceFilter`: change-point detection with drifting
models) with the models of ``--models SURFACE=FILE``, each FILE a gait library (TOML: the
section of that surface, or a one-surface file) or the ``--json`` output of ``gaits
characterize --gait-npz`` for that surface (each run's cycles fit their own drift,
:mod:`agents.planner.surface_drift`).

:func:`identify` returns the document ``--json`` prints, exactly
``{"cycles": [{"cycle", "gait", "surface", "p": {SURFACE: prob}}], "changes": [{"cycle",
"from", "to"}]}``: per cycle (1-based) the confident surface (it changes only past the
filter's threshold) and the posterior; a change at the cycle where the confident surface
switched.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np

from agents.gaits.learn import LearnError
from agents.planner.surface_drift import MIN_CYCLES, fit_drift
from agents.planner.surface_filter import FilterOptions, SurfaceFilter, SurfaceModels
from common.gaits import GaitError, load_libraries

__all__ = ["IdentifyError", "identify", "load_models", "models_from_runs", "parse_models"]


class IdentifyError(LearnError):
    """Bad input to ``gaits identify``; the text names the file and what is wrong."""


def parse_models(specs) -> list[tuple[str, Path]]:
    """``["mat=a.toml", ...]`` -> ``[("mat", Path("a.toml")), ...]`` (clear errors)."""
    out: list[tuple[str, Path]] = []
    for spec in specs or []:
        surface, eq, path = str(spec).partition("=")
        if not eq or not surface.strip() or not path.strip():
            raise IdentifyError(f"--models {spec!r}: give SURFACE=FILE (e.g. carpet=carpet.json)")
        if surface.strip() in {s for s, _ in out}:
            raise IdentifyError(f"--models: surface {surface.strip()!r} given twice")
        out.append((surface.strip(), Path(path.strip())))
    if len(out) < 2:
        raise IdentifyError("--models: give at least two surfaces (SURFACE=FILE each)")
    return out


def models_from_runs(runs) -> dict[tuple[int, ...], tuple]:
    """One surface's models from characterized runs (``[{"states", "per_cycle"}...]`` or
    objects with ``states`` and ``per_cycle``): per gait the mean of all its cycles, the
    cycle noise and drift fitted per run (:func:`fit_drift`) and averaged over its runs."""
    by: dict[tuple[int, ...], list[np.ndarray]] = {}
    for r in runs:
        states = r["states"] if isinstance(r, dict) else r.states
        cycles = r["per_cycle"] if isinstance(r, dict) else r.per_cycle
        by.setdefault(tuple(int(s) for s in states), []).append(np.asarray(cycles, float))
    out = {}
    for st, parts in by.items():
        allc = np.concatenate(parts)
        fits = [fit_drift(p) for p in parts if len(p) >= MIN_CYCLES]
        if fits:
            noise = np.mean([f.noise for f in fits], axis=0)
            drift = np.mean([f.drift for f in fits], axis=0)
        elif len(allc) >= 2:
            noise, drift = np.cov(allc, rowvar=False, ddof=1), None
        else:
            raise IdentifyError(f"gait {list(st)}: one cycle says nothing of its spread")
        out[st] = (allc.mean(axis=0), noise, drift)
    return out


def _json_models(path: Path, data) -> dict:
    if not isinstance(data, dict) or not isinstance(data.get("runs"), list):
        raise IdentifyError(
            f"{path}: JSON but not the output of `terresoro gaits characterize --gait-npz FILE "
            "--json` (no 'runs' list)"
        )
    try:
        return models_from_runs(data["runs"])
    except (KeyError, TypeError, ValueError) as e:
        raise IdentifyError(f"{path}: a run without 'states' and 'per_cycle' ({e})") from None


def _library_models(path: Path, surface: str) -> tuple[dict, dict]:
    """The library's gait models for ``surface`` and its ``[identification]`` drift prior."""
    try:
        libs = load_libraries(path)
    except (GaitError, OSError, ValueError) as e:
        raise IdentifyError(f"{path}: not a gait library ({e})") from None
    if surface in libs.surfaces:
        lib = libs[surface]
    elif len(libs) == 1:
        lib = libs[libs.surfaces[0]]
    else:
        raise IdentifyError(
            f"{path}: no library for surface {surface!r}; it has {', '.join(libs.surfaces)}"
        )
    return {tuple(g.states): (g.mean, g.cov) for g in lib}, dict(lib.identification)


def load_models(specs: list[tuple[str, Path]]) -> SurfaceModels:
    """The filter's models from ``[(surface, file), ...]`` (module docstring)."""
    out, priors = {}, {}
    for surface, path in specs:
        if not path.is_file():
            raise IdentifyError(f"--models {surface}={path}: no such file")
        head = path.read_bytes()[:8]
        if head.startswith(b"\x89MCAP") or path.suffix in (".npz", ".mcap"):
            raise IdentifyError(
                f"--models {surface}={path}: a run, not a model: give it as RUN, and as "
                f"--models a library (TOML) or `gaits characterize --gait-npz ... --json` output"
            )
        text = path.read_text(encoding="utf-8", errors="replace")
        if text.lstrip().startswith(("{", "[")):
            try:
                data = json.loads(text)
            except json.JSONDecodeError as e:
                raise IdentifyError(f"{path}: unreadable JSON ({e})") from None
            out[surface] = _json_models(path, data)
        else:
            try:
                tomllib.loads(text)
            except tomllib.TOMLDecodeError as e:
                raise IdentifyError(
                    f"{path}: neither a gait library (TOML: {e}) nor `gaits characterize "
                    "--json` output"
                ) from None
            out[surface], prior = _library_models(path, surface)
            if prior:  # the drift the library states (None of it: the filter's defaults)
                priors[surface] = prior
    return SurfaceModels(out, priors)


def identify(cycles, models: SurfaceModels, options: FilterOptions | None = None, start=None):
    """Run the filter over ``cycles`` (``(gait name, states, motion)`` each) and return the
    ``--json`` document (module docstring). ``start``: the surface the run starts on
    (None: uniform; the confident surface is then the most likely one after the first
    cycle that tells the surfaces apart, not a change)."""
    f = SurfaceFilter(models, options, start)
    known = start is not None
    out, changes = [], []
    for k, (gait, states, motion) in enumerate(cycles, start=1):
        before = f.confident
        est = f.update(states, motion)
        if not known and est.used:
            known = True
            f.confident = before = est.confident = est.most_likely
        out.append(
            {
                "cycle": k,
                "gait": gait,
                "surface": est.confident,
                "p": {s: round(v, 6) for s, v in est.probabilities.items()},
            }
        )
        if est.confident != before:
            changes.append({"cycle": k, "from": before, "to": est.confident})
    return {"cycles": out, "changes": changes}
