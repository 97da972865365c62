"""A gait plan: steps (gait, cycles), the predicted pose after every cycle, cost and reason.

Convertible to the bus message :class:`common.messages.Plan` and to plain JSON.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from common import messages, se2
from common.gaits import Gait, GaitLibrary
from common.messages import PlanStatus

__all__ = [
    "GaitPlan",
    "NO_PLAN_CODES",
    "merge_steps",
    "merge_surface_steps",
    "predict",
    "step_libraries",
]

# Why there is no plan (the code starts ``no_plan_reason``; a sentence follows).
NO_PLAN_CODES = ("start_in_collision", "goal_in_obstacle", "goal_unreachable", "lattice_exhausted")


def merge_steps(steps: list[tuple[str, int]]) -> list[tuple[str, int]]:
    """Join consecutive steps of the same gait (exp(n1 xi Q) exp(n2 xi Q) = exp((n1+n2) xi Q))."""
    out: list[tuple[str, int]] = []
    for gait, n in steps:
        if n <= 0:
            continue
        if out and out[-1][0] == gait:
            out[-1] = (gait, out[-1][1] + n)
        else:
            out.append((gait, n))
    return out


def merge_surface_steps(
    steps: list[tuple[str, int, str]],
) -> tuple[list[tuple[str, int]], list[str]]:
    """Join consecutive steps ``(gait, cycles, surface)`` of the same gait on the same
    surface; returns the steps and their surfaces (a step's library is its surface's)."""
    out: list[tuple[str, int]] = []
    surfaces: list[str] = []
    for gait, n, surface in steps:
        if n <= 0:
            continue
        if out and out[-1][0] == gait and surfaces[-1] == surface:
            out[-1] = (gait, out[-1][1] + n)
        else:
            out.append((gait, n))
            surfaces.append(surface)
    return out, surfaces


def step_libraries(library, steps) -> list[GaitLibrary]:
    """One library per step: ``library`` is one :class:`GaitLibrary` for every step, or a
    sequence of them, one per step (a plan across surfaces)."""
    if isinstance(library, GaitLibrary):
        return [library] * len(steps)
    libs = list(library)
    if len(libs) != len(steps):
        raise ValueError(f"{len(libs)} libraries for {len(steps)} steps: one per step")
    return libs


def predict(start, steps: list[tuple[str, int]], library) -> np.ndarray:
    """Poses (1 + total cycles, 3): ``start`` then after every gait cycle, integrated exactly
    with each gait's mean per-cycle motion ``exp(xi Q)``. ``library``: one
    :class:`GaitLibrary`, or one per step (:func:`step_libraries`)."""
    g = np.asarray(start, dtype=float)
    out = [g[None, :]]
    gaits = [
        lib[gait] for (gait, _), lib in zip(steps, step_libraries(library, steps), strict=True)
    ]
    # exp(xi * k * Q) for k = 1..n at once: the same as composing k single cycles. Row k
    # does not depend on n, so each gait's rows are computed once, for its longest step.
    longest: dict[int, tuple] = {}
    for gt, (_, n) in zip(gaits, steps, strict=True):
        if n > longest.get(id(gt), (gt, 0))[1]:
            longest[id(gt)] = (gt, n)
    table = {k: _cycle_table(gt, n) for k, (gt, n) in longest.items()}
    # se2.compose(g, rel) of every step from its start g, the previous step's end. Only
    # the ends are chained one step at a time (the same operations on one pose); the
    # poses in between are then composed all at once, each from its step's start and
    # that start's cos and sin: element for element the arithmetic compose does.
    rels, at, cs, sn, gs = [], [], [], [], []
    for k, (gt, (_, n)) in enumerate(zip(gaits, steps, strict=True)):
        rel = table[id(gt)][:n]
        c, s = np.cos(g[..., 2]), np.sin(g[..., 2])
        rels.append(rel)
        at.append(np.full(n, k))
        cs.append(c)
        sn.append(s)
        gs.append(g)
        e = rel[-1]
        t = np.mod(g[..., 2] + e[2] + math.pi, 2.0 * math.pi) - math.pi
        g = np.array([g[..., 0] + c * e[0] - s * e[1], g[..., 1] + s * e[0] + c * e[1], t])
        if t <= -math.pi:
            g[2] = t + 2.0 * math.pi
    if rels:
        rel = np.concatenate(rels)
        idx = np.concatenate(at)
        c, s, g0 = np.asarray(cs)[idx], np.asarray(sn)[idx], np.asarray(gs)[idx]
        poses = np.empty((len(rel), 3))
        poses[:, 0] = g0[:, 0] + c * rel[:, 0] - s * rel[:, 1]
        poses[:, 1] = g0[:, 1] + s * rel[:, 0] + c * rel[:, 1]
        t = np.mod(g0[:, 2] + rel[:, 2] + math.pi, 2.0 * math.pi) - math.pi
        poses[:, 2] = np.where(t <= -math.pi, t + 2.0 * math.pi, t)
        out.append(poses)
    return np.concatenate(out, axis=0)


# (id(gait), n) -> (gait, exp(xi * k * Q) for k = 1..n): a re-plan predicts with the same
# gaits and mostly the same longest steps. The gait is kept with its rows so that a new
# gait reusing a freed object's id is never served another's rows.
_TABLES: dict[tuple[int, int], tuple[Gait, np.ndarray]] = {}


def _cycle_table(gait: Gait, n: int) -> np.ndarray:
    key = (id(gait), n)
    hit = _TABLES.get(key)
    if hit is None or hit[0] is not gait:
        if len(_TABLES) >= 256:
            _TABLES.clear()
        rows = se2.exp(np.outer(np.arange(1, n + 1) * gait.period, gait.twist))
        rows.flags.writeable = False
        hit = _TABLES[key] = (gait, rows)
    return hit[1]


@dataclass
class GaitPlan:
    """What the planner returns.

    ``status`` is ``ok`` or ``no_plan``; with ``no_plan``, ``no_plan_reason`` starts with one
    of :data:`NO_PLAN_CODES` followed by a sentence. ``cost`` is the plan's duration (s, the
    sum of cycles times periods). ``reason`` says why the plan was made (``initial``,
    ``error_threshold``, ``interval``, ``goal_changed``, ``world_changed``, ``recovery``).
    ``search`` is ``greedy`` (the paper's search) or ``best_first`` (the fallback).
    ``surfaces``: the surface each step was predicted with (its library), one per step;
    empty when the planner has one library.
    """

    status: str
    start: tuple[float, float, float]
    goal: tuple[float, float]
    goal_radius: float
    steps: list[tuple[str, int]] = field(default_factory=list)
    predicted: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    cost: float = 0.0
    reason: str = "initial"
    no_plan_reason: str = ""
    expansions: int = 0
    search: str = "greedy"
    planning_time: float = 0.0
    explored: list[Any] = field(default_factory=list)  # for drawing (record=True)
    # P after every predicted pose (1 + cycles, 3, 3): see the ``covariance`` property.
    covariance_of: Callable[[], np.ndarray] | None = field(default=None, repr=False)
    mode: str = "paper"  # the planner mode that made it
    fallback: str = ""  # risk mode planned as the paper: why
    # cycle index (into predicted) where each lattice expansion's step starts
    step_starts: list[int] = field(default_factory=list)
    surfaces: list[str] = field(default_factory=list)  # one per step ([]: one library)

    @property
    def covariance(self) -> np.ndarray:
        """P after every predicted pose (1 + cycles, 3, 3): the pose distribution the plan
        predicts, ``predicted * exp(eps)``, ``eps ~ N(0, P)``, propagated along the whole plan
        from the start's. Computed on first use (``covariance_of``): a paper-mode plan that
        nobody asks it of does not pay for it (a cycle's 3x3 products, ~1 ms a plan)."""
        cov = self.__dict__.get("_covariance")
        if cov is None:
            make = self.covariance_of
            cov = make() if make is not None else np.zeros((0, 3, 3))
            self.__dict__["_covariance"] = cov
        return cov

    @covariance.setter
    def covariance(self, value: np.ndarray) -> None:
        self.__dict__["_covariance"] = value

    def __getstate__(self) -> dict:
        # A pickled plan carries its covariance, not the function that would make it.
        state = dict(self.__dict__)
        state["_covariance"] = self.covariance
        state["covariance_of"] = None
        return state

    @property
    def ok(self) -> bool:
        return self.status == PlanStatus.OK

    @property
    def cycles(self) -> int:
        return sum(n for _, n in self.steps)

    @property
    def end(self) -> np.ndarray:
        return self.predicted[-1] if len(self.predicted) else np.asarray(self.start, dtype=float)

    def to_message(self, plan_id: int, stamp: float = 0.0) -> messages.Plan:
        """The bus message (``predicted`` holds the start and the pose after every cycle)."""
        return messages.Plan(
            plan_id=int(plan_id),
            steps=[messages.PlanStep(gait=g, cycles=int(n)) for g, n in self.steps],
            predicted=[[float(v) for v in p] for p in self.predicted] if self.ok else [],
            reason=self.reason,
            cost=float(self.cost),
            start=[float(v) for v in self.start],
            goal=[float(v) for v in self.goal],
            goal_radius=float(self.goal_radius),
            status=self.status,
            no_plan_reason=self.no_plan_reason,
            expansions=int(self.expansions),
            planning_time=float(self.planning_time),
            stamp=stamp,
            surfaces=list(self.surfaces) if self.ok else [],
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain data for ``--json``."""
        return {
            "status": self.status,
            "no_plan_reason": self.no_plan_reason,
            "reason": self.reason,
            "search": self.search,
            "mode": self.mode,
            "fallback": self.fallback,
            "start": [float(v) for v in self.start],
            "goal": [float(v) for v in self.goal],
            "goal_radius": float(self.goal_radius),
            "steps": [
                {"gait": g, "cycles": int(n)} | ({"surface": s} if s else {})
                for (g, n), s in zip(
                    self.steps, self.surfaces or [""] * len(self.steps), strict=True
                )
            ],
            "cycles": self.cycles,
            "cost_s": round(float(self.cost), 6),
            "end": [float(v) for v in self.end],
            "expansions": int(self.expansions),
            "planning_time_s": round(float(self.planning_time), 6),
            "predicted": [[round(float(v), 6) for v in p] for p in self.predicted],
        }
