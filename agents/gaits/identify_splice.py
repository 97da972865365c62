"""Surface identification measured on the real three-limb runs: spliced runs, detection
delay, false switches (``docs/make_surface_identification.py``, ``docs/surfaces.md``).

Pure numpy on the per-cycle motion of the shipped gait runs of gaits A and D
(:func:`agents.gaits.gait_cycles.gait_cycles`). Each run (60 cycles) is cut at the cycle
boundary in its middle into halves ``0`` (cycles 1-30) and ``1`` (31-60).

- A **splice** ``(gait, first, second, half)``: the half ``half`` of the first surface's run
  followed by the half ``half`` of the second's (cut at cycle boundaries; the second part
  moved to continue from the first's last pose, which leaves the body-frame motion per
  cycle as it is). The models of the two surfaces are characterized from their other
  halves, the third surface's from its whole run: no spliced cycle is in a model.
  The filter starts sure of the first surface; the **delay** is the number of cycles of the
  second surface up to and including the one where the confident surface becomes the
  second (None: not within the 30 cycles).
- An **unspliced** run ``(gait, surface, half)``: the half alone, the models as above; every
  switch of the confident surface is a false one.

Six kinds of models: ``drift`` (characterized, each model with its fitted drift: the
filter), ``fixed`` (the same models, ``FilterOptions(drift=False)``: the baseline),
``library`` (what a library written by ``gaits characterize`` holds: the mean and the
sample covariance of the cycles, which includes their drift; the filter's default
``drift_std``) and ``library_fixed`` (those held fixed: the fixed-model filter as a library
gives it), ``composed`` (each gait composed from the surface's 56 learned primitives,
``agents/sim/models/terresoro3_<surface>.json``, with the drift filter) and
``composed_fixed`` (those, with fixed models); ``widened`` and ``widened_fixed`` (the
composed models with their covariance widened by the composed means' measured error,
:func:`agents.gaits.identify_composed.composed_model`: what the shipped library's role
``other`` gaits hold) and ``widened_own`` (the black mat's, the surface gaits A and D were
synthesized for, left as composed and the others widened: the shipped library's mix, where
a surface's own gaits keep the composed covariance that the planner uses).
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agents.gaits.gait_cycles import gait_cycles
from agents.gaits.identify import models_from_runs
from agents.gaits.identify_composed import COMPOSED_SCALE, composed_model
from agents.gaits.prediction import predict_gait
from agents.planner.surface_filter import FilterOptions, SurfaceFilter, SurfaceModels
from common.primitives import load_primitives

__all__ = [
    "SURFACES",
    "GAITS",
    "Trial",
    "load_runs",
    "splices",
    "unspliced",
    "summary",
    "primitives",
]

SURFACES = ("black_mat", "carpet", "whiteboard")
GAITS = ("A", "D")
HALF = 30
KINDS = (
    "drift",
    "fixed",
    "library",
    "library_fixed",
    "composed",
    "composed_fixed",
    "widened",
    "widened_fixed",
    "widened_own",
)
DRIFTING = ("drift", "library", "composed", "widened", "widened_own")
# The surface gaits A and D were synthesized for (three_limb/gaits.json): in ``widened_own``
# its models stay as composed, as a surface's own gaits do in the shipped library.
OWN = "black_mat"
MODELS_DIR = Path(__file__).resolve().parents[2] / "agents/sim/models"


@dataclass
class Trial:
    """One spliced or unspliced run through the filter: ``truth`` and ``confident`` per
    cycle, ``p`` (cycles, surfaces) the posterior, ``change`` the first cycle (0-based) of
    the second surface (None: unspliced)."""

    kind: str
    gait: str
    first: str
    second: str | None
    half: int
    truth: list[str]
    confident: list[str]
    p: np.ndarray
    change: int | None

    @property
    def delay(self) -> int | None:
        """Cycles of the second surface up to its detection (None: not detected)."""
        if self.change is None:
            return None
        for k in range(self.change, len(self.confident)):
            if self.confident[k] == self.second:
                return k - self.change + 1
        return None

    @property
    def switches(self) -> int:
        """Switches of the confident surface to a surface it is not on."""
        out, cur = 0, self.first
        for c, t in zip(self.confident, self.truth, strict=True):
            if c != cur:
                out += int(c != t)
                cur = c
        return out

    @property
    def wrong_cycles(self) -> int:
        """Cycles whose confident surface is not the true one."""
        return sum(c != t for c, t in zip(self.confident, self.truth, strict=True))


def load_runs(reference: Path) -> dict[tuple[str, str], object]:
    """``(gait, surface) -> GaitCycles`` of the shipped runs (``reference`` = three_limb/)."""
    out = {}
    for g in GAITS:
        for s in SURFACES:
            out[(g, s)] = gait_cycles(reference / "gait_runs" / s / f"gait_{g}_L.npz")
    return out


def _halves(run, half: int) -> tuple[np.ndarray, np.ndarray]:
    x = run.per_cycle
    part = x[:HALF] if half == 0 else x[HALF : 2 * HALF]
    rest = x[HALF : 2 * HALF] if half == 0 else x[:HALF]
    return part, rest


def _models(runs, gait: str, used: set[str], half: int, kind: str) -> SurfaceModels:
    out = {}
    for s in SURFACES:
        run = runs[(gait, s)]
        if kind.startswith("composed"):
            prim = _primitives(s)
            out[s] = {tuple(run.states): predict_gait(prim, run.states)}
            continue
        if kind.startswith("widened"):
            scale = 1.0 if kind == "widened_own" and s == OWN else COMPOSED_SCALE
            out[s] = {tuple(run.states): composed_model(_primitives(s), run.states, scale)}
            continue
        cycles = _halves(run, half)[1] if s in used else run.per_cycle
        if kind.startswith("library"):  # what a characterized library holds: mean, sample cov
            out[s] = {tuple(run.states): (cycles.mean(axis=0), np.cov(cycles, rowvar=False))}
            continue
        out[s] = models_from_runs([{"states": run.states, "per_cycle": cycles}])
    return SurfaceModels(out)


_PRIMS: dict = {}


def primitives(surface: str):
    """The shipped table of ``surface`` (``agents/sim/models/terresoro3_<surface>.json``),
    loaded once."""
    return _primitives(surface)


def _primitives(surface: str):
    if surface not in _PRIMS:
        _PRIMS[surface] = load_primitives(MODELS_DIR / f"terresoro3_{surface}.json")
    return _PRIMS[surface]


def _run(kind, runs, gait, first, second, half, options) -> Trial:
    used = {first} | ({second} if second else set())
    models = _models(runs, gait, used, half, kind)
    opts = dataclasses.replace(options, drift=kind in DRIFTING)
    parts = [(first, _halves(runs[(gait, first)], half)[0])]
    if second:
        parts.append((second, _halves(runs[(gait, second)], half)[0]))
    f = SurfaceFilter(models, opts, start=first)
    states = runs[(gait, first)].states
    truth, conf, p = [], [], []
    for surface, cycles in parts:
        for x in cycles:
            est = f.update(states, x)
            truth.append(surface)
            conf.append(est.confident)
            p.append([est.probabilities[s] for s in SURFACES])
    change = len(parts[0][1]) if second else None
    return Trial(kind, gait, first, second, half, truth, conf, np.array(p), change)


def splices(runs, options: FilterOptions | None = None, kinds=KINDS) -> list[Trial]:
    """Every ordered pair of surfaces, both gaits, both halves, each kind of model."""
    o = options or FilterOptions()
    return [
        _run(k, runs, g, a, b, h, o)
        for k in kinds
        for g in GAITS
        for a, b in itertools.permutations(SURFACES, 2)
        for h in (0, 1)
    ]


def unspliced(runs, options: FilterOptions | None = None, kinds=KINDS) -> list[Trial]:
    """Every run's halves alone (false switches), each kind of model."""
    o = options or FilterOptions()
    return [
        _run(k, runs, g, s, None, h, o)
        for k in kinds
        for g in GAITS
        for s in SURFACES
        for h in (0, 1)
    ]


def _pair(t: Trial) -> str:
    return "/".join(sorted((t.first.replace("black_", ""), (t.second or "").replace("black_", ""))))


def summary(spliced: list[Trial], alone: list[Trial]) -> dict:
    """Per kind of model and pair of surfaces: changes, detected, median delay; per kind
    false switches per 100 cycles and wrong cycles (%) on the unspliced runs."""
    out: dict = {}
    for kind in dict.fromkeys(t.kind for t in spliced + alone):
        rows = {}
        for pair in ("carpet/mat", "mat/whiteboard", "carpet/whiteboard"):
            ts = [t for t in spliced if t.kind == kind and _pair(t) == pair]
            d = [t.delay for t in ts if t.delay is not None]
            rows[pair] = {
                "changes": len(ts),
                "detected": len(d),
                "median_delay": float(np.median(d)) if d else None,
                "delays": [t.delay for t in ts],
                "false_switches": sum(t.switches for t in ts),
            }
        al = [t for t in alone if t.kind == kind]
        n = sum(len(t.truth) for t in al)
        out[kind] = {
            "pairs": rows,
            "unspliced_cycles": n,
            "false_switches_per_100": 100.0 * sum(t.switches for t in al) / max(n, 1),
            "wrong_cycles_pct": 100.0 * sum(t.wrong_cycles for t in al) / max(n, 1),
        }
    return out
