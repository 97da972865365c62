"""Does a primitives table predict the robot? A gait's cycle predicted against its real runs.

Paper, Sec. "Gait Synthesis": a gait's per-cycle motion is the SE(2) product of its edges'
mean poses, the edge into the first state from the last first, then each following one
(:func:`agents.gaits.synthesis.predict_cycle`, the synthesis' own prediction, with its
first-order covariance). Here that prediction, from the table learned on each surface, is
set against the per-cycle motion measured on a real gait run
(:class:`agents.gaits.gait_cycles.GaitCycles`): the mean, and the spread (standard deviation
per axis) of the cycles against the predicted one.

:func:`prediction_table` returns one :class:`Prediction` per (run, table) pair; ``error``
is predicted minus measured, ``z`` that error in units of the measured standard error of
the mean (so |z| >> 2 means the table's prediction is off, not the run's noise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from agents.gaits.synthesis import cycle_edges, predict_cycle
from common.primitives import Primitives

__all__ = ["Prediction", "gait_edges", "predict_gait", "prediction_table", "markdown_table"]


def gait_edges(states, n_states: int) -> list[int]:
    """0-based edge labels one cycle of ``states`` traverses, as synthesis counts them
    (:func:`agents.gaits.synthesis.cycle_edges`: the last state's edge into the first one
    first, as the board runs a cycle after the previous one)."""
    return cycle_edges(states, n_states)


def predict_gait(prim: Primitives, states) -> tuple[np.ndarray, np.ndarray]:
    """``(mean (3,), cov (3, 3))``: the cycle of ``states`` predicted from ``prim``; raises
    ValueError naming an edge the table has not measured."""
    edges = gait_edges(states, prim.n_states)
    for e in edges:
        if prim.n[e] < 1:
            i, j = prim.edge(e + 1)
            raise ValueError(f"edge {i} -> {j} of gait {list(states)} is not in the table")
    cov = np.where(np.isfinite(prim.cov), prim.cov, 0.0)
    return predict_cycle(prim.mean, cov, edges)


@dataclass
class Prediction:
    """One gait run against one table (SI: m, m, rad per cycle)."""

    gait: str
    run_surface: str
    table_surface: str
    states: tuple[int, ...]
    measured: np.ndarray  # mean per cycle
    measured_sd: np.ndarray  # standard deviation of the cycles
    cycles: int
    predicted: np.ndarray
    predicted_sd: np.ndarray  # first-order, from the edges' covariances

    @property
    def own(self) -> bool:
        """The table is of the run's own surface."""
        return self.run_surface == self.table_surface

    @property
    def error(self) -> np.ndarray:
        """Predicted minus measured mean."""
        return self.predicted - self.measured

    @property
    def z(self) -> np.ndarray:
        """The error in standard errors of the measured mean."""
        return self.error / (self.measured_sd / math.sqrt(self.cycles))

    @property
    def translation_error(self) -> float:
        """m: the distance between predicted and measured per-cycle translation."""
        return float(np.hypot(*self.error[:2]))

    def to_json(self) -> dict:
        """JSON-ready (SI)."""
        r = [float(v) for v in self.measured]
        return {
            "gait": self.gait,
            "run_surface": self.run_surface,
            "table_surface": self.table_surface,
            "states": list(self.states),
            "cycles": self.cycles,
            "measured": r,
            "measured_sd": [float(v) for v in self.measured_sd],
            "predicted": [float(v) for v in self.predicted],
            "predicted_sd": [float(v) for v in self.predicted_sd],
            "translation_error": self.translation_error,
        }


def prediction_table(runs, tables: dict[str, Primitives]) -> list[Prediction]:
    """Every run (``GaitCycles``) against every table (by surface name), runs in order,
    each run's own surface first."""
    out = []
    for g in runs:
        order = sorted(tables, key=lambda s: (s != g.surface, s))
        for s in order:
            mean, cov = predict_gait(tables[s], g.states)
            out.append(
                Prediction(
                    g.gait,
                    g.surface,
                    s,
                    tuple(g.states),
                    g.mean,
                    g.per_cycle.std(axis=0, ddof=1),
                    g.cycles,
                    mean,
                    np.sqrt(np.clip(np.diag(cov), 0.0, None)),
                )
            )
    return out


def _cell(v: np.ndarray, sd: np.ndarray | None = None) -> str:
    """(dx, dy) mm and dtheta deg, with the spread when given."""
    x, y, th = v[0] * 1000, v[1] * 1000, math.degrees(v[2])
    if sd is None:
        return f"{x:.1f}, {y:.1f}, {th:.1f}"
    return f"{x:.1f}±{sd[0] * 1000:.1f}, {y:.1f}±{sd[1] * 1000:.1f}, {th:.1f}±{math.degrees(sd[2]):.1f}"


def markdown_table(preds: list[Prediction]) -> str:
    """The prediction table of ``docs/gaits.md``: one row per run, the measured cycle (mean
    ± sd) and the three tables' predictions (mm, mm, deg per cycle; the run's own surface in
    bold with its predicted ± sd) with their translation error (mm)."""
    runs: dict[tuple[str, str], list[Prediction]] = {}
    for p in preds:
        runs.setdefault((p.gait, p.run_surface), []).append(p)
    surfaces = sorted({p.table_surface for p in preds})
    head = "| gait | states | run on | measured (dx mm, dy mm, dθ deg) ± sd | " + " | ".join(
        f"from {s}: predicted (error mm)" for s in surfaces
    )
    lines = [head + " |", "| " + " | ".join(["---"] * (4 + len(surfaces))) + " |"]
    for (gait, surface), ps in runs.items():
        by = {p.table_surface: p for p in ps}
        cells = []
        for s in surfaces:
            p = by[s]
            if p.own:  # with the spread the table predicts for one cycle
                cells.append(
                    f"**{_cell(p.predicted, p.predicted_sd)} ({p.translation_error * 1000:.1f})**"
                )
            else:
                cells.append(f"{_cell(p.predicted)} ({p.translation_error * 1000:.1f})")
        p0 = ps[0]
        lines.append(
            f"| {gait} | {' '.join(map(str, p0.states))} | {surface} | "
            f"{_cell(p0.measured, p0.measured_sd)} | " + " | ".join(cells) + " |"
        )
    return "\n".join(lines)
