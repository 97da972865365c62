"""Which surface is the robot on: a posterior over the robot's surfaces, updated after every
completed gait cycle from the cycle's measured motion.

The interface the supervisor, ``terresoro gaits identify`` and the evaluator use:

>>> models = SurfaceModels({"mat": {(6, 3): ([0.01, 0, 0], np.eye(3) * 1e-6)},
...                         "carpet": {(6, 3): ([0.02, 0, 0], np.eye(3) * 1e-6)}})
>>> f = SurfaceFilter(models)
>>> est = f.update((6, 3), [0.02, 0.0, 0.0])
>>> est.most_likely
'carpet'

- :class:`SurfaceModels`: per surface, the motion of one cycle of a gait (keyed by its
  states) in the body frame of the cycle's start, mean ``[dx, dy, dtheta]`` (m, rad) and
  3x3 covariance, as a gait library holds them (:meth:`SurfaceModels.from_libraries`).
- :class:`SurfaceFilter`: ``update(states, motion, prior=None)`` after a completed cycle;
  ``prior`` is the map's surface at the pose (or a map of probabilities), mixed into the
  change-point prior. Returns a :class:`SurfaceEstimate`.

The filter is a change-point model: a surface persists from one cycle to the next, or
changes with hazard ``h`` (Bayesian online change-point detection, Adams and MacKay 2007,
with a finite set of segment labels; with labels, the run-length recursion sums to the
forward recursion of a hidden Markov model whose transition matrix is
``(1-h) I + h Q``, Q the prior over the next segment's surface). A confident surface
(what the supervisor plans with) changes only when another surface's probability passes
``threshold``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["SurfaceModels", "SurfaceFilter", "SurfaceEstimate", "FilterOptions"]


@dataclass
class FilterOptions:
    """The filter's settings: ``hazard`` the prior probability of a change per cycle,
    ``threshold`` the probability another surface needs before the confident surface
    switches, ``map_weight`` how much of the change prior follows the map (0: none),
    ``floor_std`` (m, rad) added to every model's spread (noise the models do not hold)."""

    hazard: float = 0.02
    threshold: float = 0.9
    map_weight: float = 0.8
    floor_std: tuple[float, float, float] = (0.002, 0.002, 0.02)

    def validate(self) -> None:
        if not 0.0 < self.hazard < 1.0:
            raise ValueError(f"hazard must be in (0, 1), got {self.hazard}")
        if not 0.5 < self.threshold < 1.0:
            raise ValueError(f"threshold must be in (0.5, 1), got {self.threshold}")
        if not 0.0 <= self.map_weight <= 1.0:
            raise ValueError(f"map_weight must be in [0, 1], got {self.map_weight}")


class SurfaceModels:
    """Per surface, per gait (its states as a tuple), one cycle's mean motion and
    covariance (body frame of the cycle's start)."""

    def __init__(self, models: dict[str, dict[tuple[int, ...], tuple]]):
        if not models:
            raise ValueError("surface models: no surface given")
        self.models = {
            s: {
                tuple(int(v) for v in k): (np.asarray(m, float), np.asarray(c, float))
                for k, (m, c) in g.items()
            }
            for s, g in models.items()
        }

    @property
    def surfaces(self) -> list[str]:
        """The surfaces, in the order given."""
        return list(self.models)

    def model(self, surface: str, states) -> tuple[np.ndarray, np.ndarray] | None:
        """``(mean, cov)`` of one cycle of ``states`` on ``surface``; None when unknown."""
        return self.models[surface].get(tuple(int(v) for v in states))

    @classmethod
    def from_libraries(cls, libraries, fallback=None) -> SurfaceModels:
        """Models from per-surface gait libraries (:class:`common.gaits.GaitLibraries`):
        every gait of every surface's library, on every surface. A gait whose states a
        surface's library does not hold comes from ``fallback(surface, states)`` (e.g. the
        motion composed from that surface's primitives) when given, else is left out."""
        states = {tuple(g.states) for s in libraries.surfaces for g in libraries[s]}
        out: dict = {}
        for s in libraries.surfaces:
            own = {tuple(g.states): (g.mean, g.cov) for g in libraries[s]}
            for st in states:
                if st in own:
                    out.setdefault(s, {})[st] = own[st]
                elif fallback is not None and (got := fallback(s, st)) is not None:
                    out.setdefault(s, {})[st] = got
            out.setdefault(s, {})
        return cls(out)


@dataclass
class SurfaceEstimate:
    """The posterior after a cycle: ``probabilities`` per surface, ``most_likely``,
    ``confident`` (switches only past the threshold), ``switched`` (on this cycle),
    ``cycles_since_change`` (run length of the current segment), ``cycle`` (updates so far)."""

    probabilities: dict[str, float]
    most_likely: str
    confident: str
    switched: bool = False
    cycles_since_change: int = 0
    cycle: int = 0
    used: bool = True  # False: no surface has a model of this gait (the posterior only drifted)
    log_likelihood: dict[str, float] = field(default_factory=dict)


class SurfaceFilter:
    """The change-point filter (see the module docstring)."""

    def __init__(
        self, models: SurfaceModels, options: FilterOptions | None = None, start: str | None = None
    ):
        self.models = models
        self.options = options or FilterOptions()
        self.options.validate()
        self.surfaces = models.surfaces
        self.reset(start)

    def reset(self, surface: str | None = None) -> None:
        """Start again: sure of ``surface``, or uniform over the surfaces."""
        n = len(self.surfaces)
        if surface is not None and surface not in self.surfaces:
            raise ValueError(f"unknown surface {surface!r}: the models have {self.surfaces}")
        self.p = np.full(n, 1.0 / n) if surface is None else np.eye(n)[self.surfaces.index(surface)]
        self.confident = surface if surface is not None else self.surfaces[0]
        self.cycle = 0
        self.run_length = 0

    def _prior(self, prior) -> np.ndarray:
        n = len(self.surfaces)
        q = np.full(n, 1.0 / n)
        if prior is None or not self.options.map_weight:
            return q
        if isinstance(prior, str):
            if prior not in self.surfaces:
                return q
            m = np.eye(n)[self.surfaces.index(prior)]
        else:
            m = np.array([float(prior.get(s, 0.0)) for s in self.surfaces])
            if m.sum() <= 0:
                return q
            m = m / m.sum()
        w = self.options.map_weight
        return (1 - w) * q + w * m

    def update(self, states, motion, prior=None) -> SurfaceEstimate:
        """One completed cycle of gait ``states`` that moved the robot by ``motion``
        (``[dx, dy, dtheta]``, body frame of the cycle's start); ``prior``: the map's
        surface at the pose (a name) or probabilities per surface."""
        o = self.options
        h = o.hazard
        q = self._prior(prior)
        predicted = (1 - h) * self.p + h * q  # persist, or change to a surface drawn from q
        x = np.asarray(motion, dtype=float)
        floor = np.diag(np.square(o.floor_std))
        ll = np.full(len(self.surfaces), np.nan)
        for k, s in enumerate(self.surfaces):
            got = self.models.model(s, states)
            if got is None:
                continue
            mean, cov = got
            c = cov + floor
            d = x - mean
            d[2] = math.remainder(d[2], 2 * math.pi)
            ll[k] = -0.5 * (d @ np.linalg.solve(c, d) + math.log(np.linalg.det(2 * math.pi * c)))
        # A cycle tells surfaces apart only where at least two have a model of the gait; a
        # surface without one is taken as likely as the others on average (no evidence for
        # or against it), not as the worst, which would favour whichever library holds it.
        used = int(np.isfinite(ll).sum()) >= 2
        if used:
            ll = np.where(np.isfinite(ll), ll, np.nanmean(ll))
            post = predicted * np.exp(ll - ll.max())
            post /= post.sum()
        else:
            post = predicted
        before = int(np.argmax(self.p))
        self.p = post
        self.cycle += 1
        best = int(np.argmax(post))
        self.run_length = 0 if best != before else self.run_length + 1
        switched = False
        if self.surfaces[best] != self.confident and post[best] >= o.threshold:
            self.confident = self.surfaces[best]
            switched = True
        return SurfaceEstimate(
            probabilities={s: float(v) for s, v in zip(self.surfaces, post, strict=True)},
            most_likely=self.surfaces[best],
            confident=self.confident,
            switched=switched,
            cycles_since_change=self.run_length,
            cycle=self.cycle,
            used=used,
            log_likelihood={s: float(v) for s, v in zip(self.surfaces, ll, strict=True)}
            if used
            else {},
        )
