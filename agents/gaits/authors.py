"""The authors' gaits beside ours: every gait predicted on one surface's primitives.

The three-limb reference (``three_limb/gaits.json``) lists every gait of the authors'
experiments: its states (1-based, a cycle), the surface whose data it was synthesized from
(``null``: chosen by hand) and its goal (translation, rotation, ad hoc). Given one surface's
primitives table and a synthesis on it, :func:`compare_with_authors` predicts every gait's
per-cycle motion the way the synthesis does (the SE(2) product of the mean edge poses in
traversal order, :func:`agents.gaits.synthesis.predict_cycle`) and its speed per cycle and
per second (period Q = states x the robot's transition time): the BILP's R, T1..TN first,
then the authors' gaits synthesized for that surface, then their others (other surfaces,
hand-picked), all on the same table. ``terresoro gaits synthesize --compare-authors FILE``
prints it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agents.gaits.synthesis import Synthesis, cycle_edges, predict_cycle
from common.primitives import Primitives
from common.robot import load_robot

__all__ = ["AuthorsGait", "GaitPrediction", "load_authors_gaits", "compare_with_authors",
           "format_comparison"]  # fmt: skip

GOALS = ("translation", "rotation", "ad hoc")


@dataclass(frozen=True)
class AuthorsGait:
    """One gait of ``gaits.json``."""

    name: str
    states: tuple[int, ...]
    synthesized_for: str | None  # the surface, or None: chosen by hand
    goal: str


@dataclass
class GaitPrediction:
    """One gait's predicted motion on a table: per cycle and per second (SI)."""

    source: str  # "BILP" | "authors"
    name: str  # R, T1.. for ours, A, B, ... for theirs
    goal: str  # translation | rotation | ad hoc
    states: list[int]
    synthesized_for: str | None  # surface the gait was made for (None: by hand)
    mean: np.ndarray  # (dx m, dy m, dtheta rad) per cycle; NaN where an edge is unmeasured
    cov: np.ndarray  # (3, 3), NaN where an edge has no spread
    period: float  # s

    @property
    def distance(self) -> float:
        """Translation per cycle (m)."""
        return float(np.hypot(self.mean[0], self.mean[1]))

    @property
    def speed(self) -> float:
        """Translation per second (m/s)."""
        return self.distance / self.period

    @property
    def turn_rate(self) -> float:
        """Rotation per second (rad/s, counter-clockwise positive)."""
        return float(self.mean[2]) / self.period

    def to_json(self) -> dict:
        def num(v):
            return float(v) if math.isfinite(v) else None

        return {
            "source": self.source,
            "name": self.name,
            "goal": self.goal,
            "states": list(self.states),
            "synthesized_for": self.synthesized_for,
            "period": self.period,
            "mean": [num(v) for v in self.mean],
            "cov": [[num(v) for v in row] for row in self.cov],
            "distance_per_cycle": num(self.distance),
            "speed": num(self.speed),
            "turn_per_cycle": num(float(self.mean[2])),
            "turn_rate": num(self.turn_rate),
        }


def load_authors_gaits(path: str | Path, n_states: int = 8) -> list[AuthorsGait]:
    """The gaits of ``gaits.json``; a bad entry raises ValueError naming file, gait and key."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ValueError(f"{p}: cannot read the authors' gaits ({exc})") from None
    if not isinstance(doc, dict) or not doc:
        raise ValueError(f"{p}: must be an object of gaits by name")
    out = []
    for name, g in doc.items():
        where = f"{p}: gait {name!r}"
        if not isinstance(g, dict):
            raise ValueError(f"{where}: must be an object")
        states = g.get("states")
        if (
            not isinstance(states, list)
            or len(states) < 2
            or not all(isinstance(s, int) and not isinstance(s, bool) for s in states)
            or not all(1 <= s <= n_states for s in states)
        ):
            raise ValueError(f"{where}: key 'states' must be 2 or more states in 1..{n_states}")
        if any(states[k] == states[k - 1] for k in range(len(states))):
            raise ValueError(f"{where}: key 'states': a state follows itself")
        surface = g.get("synthesized_for")
        if surface is not None and not isinstance(surface, str):
            raise ValueError(f"{where}: key 'synthesized_for' must be a surface or null")
        goal = g.get("goal")
        if goal not in GOALS:
            raise ValueError(f"{where}: key 'goal' must be one of {GOALS}, got {goal!r}")
        out.append(AuthorsGait(str(name), tuple(states), surface, goal))
    return out


def _predict(prims: Primitives, states, period: float) -> tuple[np.ndarray, np.ndarray]:
    edges = cycle_edges(states, prims.n_states)
    if np.any(prims.n[edges] == 0):
        return np.full(3, np.nan), np.full((3, 3), np.nan)
    return predict_cycle(prims.mean, prims.cov, edges)


def compare_with_authors(
    prims: Primitives, authors: list[AuthorsGait], synthesis: Synthesis, surface: str = ""
) -> list[GaitPrediction]:
    """The BILP's library gaits, then the authors' gaits for ``surface`` (default: the
    synthesis'), then their others, each predicted on ``prims`` (module doc)."""
    surface = surface or synthesis.surface
    tt = load_robot(synthesis.robot).transition_time
    rows = []
    for label in synthesis.labels:
        g = synthesis.by_label(label)
        rows.append(GaitPrediction("BILP", label, g.kind, list(g.states), surface or None,
                                   np.asarray(g.mean), np.asarray(g.cov), g.period))  # fmt: skip
    mine = [a for a in authors if surface and a.synthesized_for == surface]
    rest = [a for a in authors if a not in mine]
    for a in mine + rest:
        period = len(a.states) * tt
        mean, cov = _predict(prims, a.states, period)
        rows.append(GaitPrediction("authors", a.name, a.goal, list(a.states),
                                   a.synthesized_for, mean, cov, period))  # fmt: skip
    return rows


def format_comparison(rows: list[GaitPrediction], surface: str = "") -> str:
    """A table of :func:`compare_with_authors` (cm and deg, per cycle and per second), and
    the fastest translation and rotation gait of each source."""
    head = (
        f"{'source':<8} {'gait':<4} {'goal':<11} {'for':<11} {'states':<16} {'Q s':>5} "
        f"{'cm/cyc':>7} {'deg/cyc':>8} {'cm/s':>6} {'deg/s':>6}"
    )
    lines = [f"predicted on the primitives of surface {surface or '(unnamed)'}", head]
    lines.append("-" * len(head))
    for r in rows:
        lines.append(
            f"{r.source:<8} {r.name:<4} {r.goal:<11} {r.synthesized_for or '-':<11} "
            f"{' '.join(map(str, r.states)):<16} {r.period:>5.2f} {r.distance * 100:>7.2f} "
            f"{math.degrees(r.mean[2]):>8.2f} {r.speed * 100:>6.2f} "
            f"{math.degrees(r.turn_rate):>6.2f}"
        )
    for source in ("BILP", "authors"):
        ok = [r for r in rows if r.source == source and math.isfinite(r.distance)]
        tr = [r for r in ok if r.goal == "translation"]
        rot = [r for r in ok if r.goal == "rotation"]
        if tr:
            a, b = max(tr, key=lambda r: r.distance), max(tr, key=lambda r: r.speed)
            lines.append(
                f"{source}: fastest translation per cycle {a.name} ({a.distance * 100:.2f} cm), "
                f"per second {b.name} ({b.speed * 100:.2f} cm/s)"
            )
        if rot:
            a = max(rot, key=lambda r: abs(r.mean[2]))
            b = max(rot, key=lambda r: abs(r.turn_rate))
            lines.append(
                f"{source}: most turn per cycle {a.name} ({math.degrees(a.mean[2]):.1f} deg), "
                f"per second {b.name} ({math.degrees(b.turn_rate):.1f} deg/s)"
            )
    lines.append("motion per cycle: SE(2) product of the mean edge poses; per second: / Q")
    return "\n".join(lines)
