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

The filter is Bayesian online change-point detection (Adams and MacKay 2007) with a
finite set of segment labels (the surfaces): the floor under the robot persists from one
cycle to the next, or a new segment begins with hazard ``h`` on a surface drawn from ``q``
(the map's surface at the pose, weighted ``map_weight``, else uniform). The run length is
kept, not summed out, because the models drift: inside a segment each (surface, gait) mean
follows a Kalman random walk (:mod:`agents.planner.surface_bocpd`), started at the
library's model when the segment begins. So a gait whose motion wanders slowly within a run
(the real runs: gait H on the mat 0.67 cm a cycle in cycles 1-10, 0.32 cm in 51-60, noise
0.06 cm) is followed, while a jump (the floor changed) fits neither the tracked model nor
noise and starts a new segment, whose label is the library model that explains the new
cycles best. A fixed-model filter (``FilterOptions(drift=False)``, the same recursion with
models that never move: an HMM with transition ``(1-h) I + h q``) compares a drifted run
with its library's mean and misses changes or makes false ones; it is kept as the
baseline. The confident surface (what the supervisor plans with) changes only when another
surface's probability passes ``threshold``; the hazard is what keeps noise from switching
it back and forth (a change costs ``log h`` that the cycles must pay back). The drift rate
default is fitted on the real runs (:mod:`agents.planner.surface_drift`), a model
characterized from a run carries its own, and a library file may state its surfaces' drift
prior (its ``[identification]`` table, :class:`SurfaceModels`' ``priors``: the simulator's
synthetic surfaces do not drift, and their library says so).

Two things the filter measures as it goes (issue 22's evaluation): the noise the models do
not hold (:class:`NoiseScale`: one scale ``lambda`` of every model's cycle noise, from the
gaits' cycle-to-cycle differences, so a robot noisier than its library does not take its
noise for another surface), and how far the map is to be believed (:class:`MapTrust`: the
map's weight in every segment's label prior falls where the cycles fit the map's surface
worse than another), and per map region how far the map has proved right there
(:mod:`agents.planner.surface_region_trust`: a region confirmed is taken on the map at its
boundary). ``docs/surfaces.md`` ("Noise the models do not hold", "Trust per map region")
has the why and the measurements.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from agents.planner.surface_bocpd import RunLengths
from agents.planner.surface_region_trust import RegionTrust
from agents.planner.surface_scales import MapTrust, NoiseScale

__all__ = [
    "SurfaceModels",
    "SurfaceFilter",
    "SurfaceEstimate",
    "FilterOptions",
    "NoiseScale",
    "MapTrust",
]


@dataclass
class FilterOptions:
    """The filter's settings (m, m, rad; per completed cycle).

    - ``hazard`` (0.02): the prior probability that a segment ends at a cycle (the expected
      segment 50 cycles). It is what keeps the surface from switching back and forth on
      noise: a change must be paid for by cycles that fit the other surface better.
    - ``threshold`` (0.9): the probability another surface needs before the confident
      surface (the one the supervisor plans with) switches to it.
    - ``map_weight`` (0.8): how much of a new segment's surface prior follows the map's
      surface at the pose (0: none; the rest is uniform, so the map can be wrong).
    - ``floor_std`` (0.3 mm, 0.3 mm, 0.003 rad): noise added to every model's cycle noise
      (the pose's own error, which a model characterized in the lab may not hold); no more
      than the quietest real run's cycle noise (gait A on the mat: 0.34 mm in dx).
    - ``drift`` (True): each (surface, gait) mean follows a random walk inside a segment
      (module docstring); False: the fixed-model filter, the models never move (baseline).
    - ``drift_std`` (0.25 mm, 0.25 mm, 0.004 rad): the drift per cycle of a model that
      states none (a library's gait whose file has no ``[identification]`` table; a
      characterized run fits its own, :mod:`agents.planner.surface_drift`; a library file
      may state its own, :class:`SurfaceModels`' ``priors``). The medians of the fits on the six shipped runs
      of gaits A and D (``docs/make_surface_identification.py`` prints them): 0.26 mm in dx,
      0.13 mm in dy (the larger taken for both), 3.8 mrad in the heading.
    - ``model_std`` (1 mm, 1 mm, 0.01 rad): how far the segment's true mean may be from the
      library's when the segment begins (another day, another part of the run: the halves
      of the shipped runs differ by a median 0.7 mm, 0.5 mm and 8 mrad); added to the drift
      accumulated over ``model_cycles``.
    - ``model_cycles`` (10): cycles of drift the library's mean is taken to be off by.
    - ``max_run`` (100): run lengths kept apart (longer ones are merged).
    - ``noise_scale`` (True): every model's cycle noise ``R + F`` is multiplied by one
      scale ``lambda`` that the filter measures (:class:`NoiseScale`): the cycles' spread
      about the best-fitting surface's tracked model, over about ``scale_cycles`` cycles,
      with ``scale_prior`` cycles of prior at 1 (the library's noise), held in
      ``[1, scale_max]``. The same scale for every surface, so it favours none; a robot
      noisier than its library (noise 2: lambda about 4) no longer sees a cycle's noise as
      evidence of another surface. False: lambda = 1 (the filter before).
    - ``scale_free`` (2): a measured ratio up to this is left at 1. A wider model gives a
      real change less evidence too, and under drifting models that evidence is bounded
      (the old segment's models catch up with the new floor): widened by the 1.5-2 that
      the pose's own error makes of a library measured without it, the supervisor's
      5-cycle detections were lost (``docs/surfaces.md``).
    - ``confirm`` (1): updates in a row another surface must hold ``threshold`` before the
      switch. 2 removes one-cycle spikes on noise but also the real detections, which peak
      at a change's first cycles (``docs/surfaces.md``); kept for experiments.
    - ``boundary_hazard`` (0.5): the probability that a segment ends at a cycle over which
      the map's surface changed (``update(..., crossed=True)``: the robot walked over one
      of the map's boundaries), times the map's measured reliability (``map_trust``),
      never below ``hazard``. The map that is right says where the floor changes; with the
      everywhere-hazard alone the first cycles on the new surface had to pay ``log 1/h``
      (3.9 nats) before the switch, which a gait that tells the two surfaces apart poorly
      takes many cycles to gather (``docs/surfaces.md``, "Where `aware` lost its cycles").
      0: the map's boundaries are not used (the filter before).
    - ``boundary_mixed`` (True): that cycle is not evidence for any surface (as a cycle of a
      gait no two surfaces know): it walked part on each floor, so it fits neither model and
      often the old floor's best (on ``patch3_carpet``'s edges the carpet's model explained
      the first cycle back on the mat 3 nats better than the mat's). False: it is.
    - ``map_trust`` (True): the map's weight in a new segment's prior is ``map_weight``
      times the map's measured reliability (:class:`MapTrust`): from 1, it falls while the
      cycles fit the map's surface worse than the best one (the map has been wrong under
      the robot) and comes back when they fit it again, over about ``trust_cycles`` cycles,
      with ``trust_prior`` cycles of prior that the map is right. False: ``map_weight``.
    - ``region_trust`` (True; ``[supervisor] surface_region_trust``; measured in
      ``docs/surfaces.md``, "Trust per map region"): the map's weight and the boundary
      hazard per map region
      (:mod:`agents.planner.surface_region_trust`): a region whose surface the filter has
      identified with confidence as the map says moves, at a crossing into it, toward
      ``region_weight`` and (between two confirmed regions) ``region_hazard`` (0.99, 0.99:
      the change is taken on the map at once); one identified as another surface toward no
      weight at every cycle in it, with
      ``region_prior`` cycles (2) of no evidence; a region never identified with confidence
      has the weight and hazard above (the filter before). ``update(..., region=KEY)``
      names the region (else the map's surface label is the region). False: the filter
      before bit for bit.
    - ``mixed_cycles`` (False; tried and left off, ``docs/surfaces.md``, "`patch3_carpet`
      at noise 2 with region trust on"): a cycle that stood on another surface's regions
      within it (``update(..., mixed=KEYS)``, a robot turning on a patch's edge) is no
      evidence where each of those regions and its own are confirmed to
      ``mixed_confirmed`` (0.5). It took the false switches on ``patch3_carpet`` at noise 2
      from 0.78 to 0.52 a run and no cycle off its median (117 either way), and
      ``patch3_whiteboard`` at noise 1 was slower with it (median 175 -> 207.5, faster in
      12 of 33 seeds, p = 0.16).
    """

    hazard: float = 0.02
    threshold: float = 0.9
    map_weight: float = 0.8
    floor_std: tuple[float, float, float] = (0.0003, 0.0003, 0.003)
    drift: bool = True
    drift_std: tuple[float, float, float] = (0.00025, 0.00025, 0.004)
    model_std: tuple[float, float, float] = (0.001, 0.001, 0.01)
    model_cycles: float = 10.0
    max_run: int = 100
    noise_scale: bool = True
    scale_cycles: float = 20.0
    scale_prior: float = 2.0
    scale_max: float = 16.0
    scale_free: float = 2.0
    confirm: int = 1
    boundary_hazard: float = 0.9
    boundary_mixed: bool = True
    map_trust: bool = True
    trust_cycles: float = 20.0
    trust_prior: float = 3.0
    region_trust: bool = True
    region_weight: float = 0.99
    region_hazard: float = 0.99
    region_prior: float = 2.0
    mixed_cycles: bool = False
    mixed_confirmed: float = 0.5

    def validate(self) -> None:
        """Raise ValueError naming the setting that is out of range."""
        if not 0.0 < self.hazard < 1.0:
            raise ValueError(f"hazard must be in (0, 1), got {self.hazard}")
        if not 0.0 <= self.boundary_hazard < 1.0:
            raise ValueError(f"boundary_hazard must be in [0, 1), got {self.boundary_hazard}")
        if not 0.5 < self.threshold < 1.0:
            raise ValueError(f"threshold must be in (0.5, 1), got {self.threshold}")
        if not 0.0 <= self.map_weight <= 1.0:
            raise ValueError(f"map_weight must be in [0, 1], got {self.map_weight}")
        if not 0.0 <= self.region_weight <= 1.0:
            raise ValueError(f"region_weight must be in [0, 1], got {self.region_weight}")
        if not 0.0 <= self.region_hazard < 1.0:
            raise ValueError(f"region_hazard must be in [0, 1), got {self.region_hazard}")
        if not 0.0 <= self.mixed_confirmed <= 1.0:
            raise ValueError(f"mixed_confirmed must be in [0, 1], got {self.mixed_confirmed}")
        if not (math.isfinite(self.region_prior) and self.region_prior > 0):
            raise ValueError(f"region_prior must be > 0 (cycles), got {self.region_prior}")
        for name in ("floor_std", "drift_std", "model_std"):
            v = getattr(self, name)
            if len(v) != 3 or any(not (math.isfinite(a) and a >= 0) for a in v):
                raise ValueError(f"{name} must be 3 numbers >= 0 (m, m, rad), got {v}")
        if not (math.isfinite(self.model_cycles) and self.model_cycles >= 0):
            raise ValueError(f"model_cycles must be >= 0, got {self.model_cycles}")
        if int(self.max_run) < 1:
            raise ValueError(f"max_run must be >= 1, got {self.max_run}")
        for name in ("scale_cycles", "trust_cycles"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 1):
                raise ValueError(f"{name} must be >= 1 (cycles), got {v}")
        for name in ("scale_prior", "trust_prior"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0 (cycles), got {v}")
        if int(self.confirm) < 1:
            raise ValueError(f"confirm must be >= 1 (updates), got {self.confirm}")
        if not (math.isfinite(self.scale_free) and self.scale_free >= 0):
            raise ValueError(f"scale_free must be >= 0, got {self.scale_free}")
        if not (math.isfinite(self.scale_max) and self.scale_max >= 1):
            raise ValueError(f"scale_max must be >= 1, got {self.scale_max}")


class SurfaceModels:
    """Per surface, per gait (its states as a tuple), one cycle's mean motion and
    covariance (body frame of the cycle's start), and optionally the drift of that mean per
    cycle (3x3; ``(mean, cov, drift)``; None: the filter's ``drift_std``).

    ``priors`` (optional, per surface): the drift prior its models' source states, a dict
    of any of ``drift_std``, ``model_std`` (3 numbers, m, m, rad) and ``model_cycles`` (a
    library file's ``[identification]`` table, :mod:`common.gaits`): they take the place of
    the filter's options of those names for that surface's models (a gait model's own
    ``drift`` still wins over ``drift_std``). The filter's defaults were measured on the
    real three-limb runs; the simulator's synthetic surfaces do not drift, and their library
    says so (``gaits/terresoro4_surfaces.toml``)."""

    def __init__(self, models: dict[str, dict[tuple[int, ...], tuple]], priors=None):
        if not models:
            raise ValueError("surface models: no surface given")
        self.priors: dict[str, dict] = {}
        for s, pr in (priors or {}).items():
            if s not in models:
                raise ValueError(f"surface models: a drift prior for unknown surface {s!r}")
            unknown = set(pr) - {"drift_std", "model_std", "model_cycles"}
            if unknown:
                raise ValueError(f"surface models: {s}: unknown drift prior keys {sorted(unknown)}")
            self.priors[s] = dict(pr)
        self.models: dict[str, dict] = {}
        self.drifts: dict[str, dict] = {}
        for s, g in models.items():
            self.models[s], self.drifts[s] = {}, {}
            for k, entry in g.items():
                key = tuple(int(v) for v in k)
                mean, cov = np.asarray(entry[0], float), np.asarray(entry[1], float)
                if mean.shape != (3,) or cov.shape != (3, 3):
                    raise ValueError(
                        f"surface models: {s} gait {list(key)}: mean must be 3 numbers and "
                        f"cov 3x3, got shapes {mean.shape} and {cov.shape}"
                    )
                self.models[s][key] = (mean, cov)
                if len(entry) > 2 and entry[2] is not None:
                    self.drifts[s][key] = np.asarray(entry[2], float).reshape(3, 3)

    @property
    def surfaces(self) -> list[str]:
        """The surfaces, in the order given."""
        return list(self.models)

    @property
    def gaits(self) -> list[tuple[int, ...]]:
        """Every gait (states) that some surface has a model of, first seen first."""
        return list(dict.fromkeys(k for g in self.models.values() for k in g))

    def model(self, surface: str, states) -> tuple[np.ndarray, np.ndarray] | None:
        """``(mean, cov)`` of one cycle of ``states`` on ``surface``; None when unknown."""
        return self.models[surface].get(tuple(int(v) for v in states))

    def drift(self, surface: str, states) -> np.ndarray | None:
        """The per-cycle drift covariance of that model; None when it states none."""
        return self.drifts[surface].get(tuple(int(v) for v in states))

    def prior(self, surface: str, options: FilterOptions) -> FilterOptions:
        """``options`` with ``surface``'s stated drift prior (``priors``) in place."""
        pr = self.priors.get(surface)
        return replace(options, **pr) if pr else options

    @classmethod
    def from_libraries(cls, libraries, fallback=None) -> SurfaceModels:
        """Models from per-surface gait libraries (:class:`common.gaits.GaitLibraries`):
        every gait of every surface's library (role ``other`` included: that is what it is
        for), on every surface. A gait whose states a surface's library does not hold comes
        from ``fallback(surface, states)`` (e.g. the motion composed from that surface's
        primitives) when given, else is left out. Each library's ``identification`` (its
        file's ``[identification]`` table) is its surface's drift prior (``priors``)."""
        states = {tuple(g.states) for s in libraries.surfaces for g in libraries[s]}
        priors = {
            s: dict(libraries[s].identification)
            for s in libraries.surfaces
            if getattr(libraries[s], "identification", None)
        }
        out: dict = {}
        for s in libraries.surfaces:
            own = {tuple(g.states): (g.mean, g.cov) for g in libraries[s]}
            for st in sorted(states):
                if st in own:
                    out.setdefault(s, {})[st] = own[st]
                elif fallback is not None and (got := fallback(s, st)) is not None:
                    out.setdefault(s, {})[st] = got
            out.setdefault(s, {})
        return cls(out, priors)


@dataclass
class SurfaceEstimate:
    """The posterior after a cycle: ``probabilities`` per surface, ``most_likely``,
    ``confident`` (switches only past the threshold), ``switched`` (on this cycle),
    ``cycles_since_change`` (the most probable run length: cycles since the current
    segment began), ``cycle`` (updates so far), ``used`` (False: fewer than two surfaces
    have a model of this gait, the cycle told nothing), ``log_likelihood`` per surface of
    the cycle under the most probable segment's models, ``noise_scale`` the measured
    ``lambda`` the next cycle's models use (:class:`NoiseScale`), ``map_trust`` the
    map's measured reliability (:class:`MapTrust`) and ``map_weight`` the map's weight in
    this cycle's new segments (its region's, ``FilterOptions.region_trust``)."""

    probabilities: dict[str, float]
    most_likely: str
    confident: str
    switched: bool = False
    cycles_since_change: int = 0
    cycle: int = 0
    used: bool = True
    log_likelihood: dict[str, float] = field(default_factory=dict)
    noise_scale: float = 1.0
    map_trust: float = 1.0
    map_weight: float = 0.0


class SurfaceFilter:
    """The change-point filter with drifting models (see the module docstring)."""

    def __init__(
        self, models: SurfaceModels, options: FilterOptions | None = None, start: str | None = None
    ):
        self.models = models
        self.options = options or FilterOptions()
        self.options.validate()
        self.surfaces = models.surfaces
        self._gaits = {st: k for k, st in enumerate(models.gaits)}
        self._runs = self._run_lengths()
        o = self.options
        self.scale = NoiseScale(o.scale_cycles, o.scale_prior, o.scale_max, o.scale_free)
        self.trust = MapTrust(o.trust_cycles, o.trust_prior)
        self.regions = RegionTrust(o.region_prior)
        self.reset(start)

    def _run_lengths(self) -> RunLengths:
        o, ms = self.options, self.models
        n_s, n_g = len(self.surfaces), max(1, len(self._gaits))
        mean0, noise = np.zeros((n_s, n_g, 3)), np.tile(np.eye(3), (n_s, n_g, 1, 1))
        p0, drift = np.zeros((n_s, n_g, 3, 3)), np.zeros((n_s, n_g, 3, 3))
        known = np.zeros((n_s, n_g), bool)
        floor = np.diag(np.square(o.floor_std))
        for i, s in enumerate(self.surfaces):
            so = ms.prior(s, o)  # the surface's stated drift prior, else the options'
            so.validate()
            default_q = np.diag(np.square(so.drift_std))
            for st, j in self._gaits.items():
                got = ms.model(s, st)
                if got is None:
                    continue
                known[i, j] = True
                mean0[i, j], noise[i, j] = got[0], got[1] + floor
                if o.drift:
                    q = ms.drift(s, st)
                    drift[i, j] = default_q if q is None else q
                    p0[i, j] = np.diag(np.square(so.model_std)) + so.model_cycles * drift[i, j]
        return RunLengths(mean0, p0, noise, drift, known, o.max_run)

    @property
    def p(self) -> np.ndarray:
        """The posterior over ``surfaces`` (in their order)."""
        return self._runs.surface_probabilities()

    def reset(self, surface: str | None = None) -> None:
        """Start again: sure of ``surface``, or uniform over the surfaces."""
        n = len(self.surfaces)
        if surface is not None and surface not in self.surfaces:
            raise ValueError(f"unknown surface {surface!r}: the models have {self.surfaces}")
        p = np.full(n, 1.0 / n) if surface is None else np.eye(n)[self.surfaces.index(surface)]
        self._runs.reset(p)
        self.confident = surface if surface is not None else self.surfaces[0]
        self.cycle = 0
        self.run_length = 0
        self._held, self._held_by = 0, -1
        self.scale.reset()
        self.trust.reset()
        self.regions.reset()
        # per run length: the map's surface (index, -1 none), region and weight its segments
        # were born with, so that a change of the map's trust re-weighs them (_retrust)
        self._born = np.full(self._runs.h, -1)
        self._born_w = np.zeros(self._runs.h)
        self._born_cd = np.zeros((self._runs.h, 2))
        self._last_key = None  # the region of the last update's end

    def _map_weight(self, cd=(0.0, 0.0)) -> float:
        """The map's weight in a new segment's label prior, in a region confirmed and
        disproved by ``cd`` (:meth:`RegionTrust.fractions`)."""
        o = self.options
        w0 = o.map_weight * (self.trust.value if o.map_trust else 1.0)
        if not o.region_trust:
            return w0
        return RegionTrust.move(w0, o.region_weight, 0.0, *cd)

    def _retrust(self) -> None:
        """The map's trust is a latent of every segment's label prior: a segment born where
        the map said ``m`` had ``q(s) = (1 - w)/S + w [s = m]`` with the weight ``w`` of
        then; as the trust is learnt, each segment's weight takes the prior of now, ``w
        *= q_now(s) / q_then(s)`` (exact for a trust known at last, not only for the
        segments born after it was). With ``region_trust`` a segment keeps how far its
        region was confirmed when it was born: what a region's cycles proved is a prior of
        the segments born there after, not a reason to re-weigh the one the robot is in
        (that made the floor's segment stickier at a wrong map's band: ``wrongmap4``'s
        switch came later in 17 of 50 runs at noise 2)."""
        born = np.flatnonzero(self._born >= 0)
        if not len(born):
            return
        target = np.array([self._map_weight(self._born_cd[r]) for r in born])
        moved = target != self._born_w[born]
        rows, w_now = born[moved], target[moved][:, None]
        if not len(rows):
            return
        n = len(self.surfaces)
        eye = np.eye(n)[self._born[rows]]
        then = (1 - self._born_w[rows, None]) / n + self._born_w[rows, None] * eye
        now = (1 - w_now) / n + w_now * eye
        self._runs.w[rows] *= now / then
        self._runs.w /= self._runs.w.sum()
        self._born_w[rows] = w_now[:, 0]

    def _shift_born(self, prior, w_now: float, cd) -> None:
        """The run lengths moved on by one (as :class:`RunLengths` moves them): the new
        segments of this cycle were born with the map's surface ``prior``, ``w_now`` and
        their region's fractions ``cd``."""
        self._born[1:-1], self._born_w[1:-1] = self._born[:-2], self._born_w[:-2]
        self._born_cd[1:-1] = self._born_cd[:-2]
        self._born_cd[0] = cd
        named = isinstance(prior, str) and prior in self.surfaces and self.options.map_weight
        self._born[0] = self.surfaces.index(prior) if named else -1
        self._born_w[0] = w_now

    def _prior(self, prior, w: float) -> np.ndarray:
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
        return (1 - w) * q + w * m

    def _hazard(self, crossed: bool, key=None) -> float:
        """The change probability of this cycle: ``hazard``, or over one of the map's
        boundaries ``boundary_hazard`` times the map's trust (never less), moved toward
        ``region_hazard`` as far as both the region left and the region entered (``key``)
        are confirmed (``region_trust``): the floor surely changes there only when the map
        is right on both sides. Leaving a band the map has wrong (``wrongmap4``: the robot
        whose hub stands on its edge goes out and in) is then no sure change back, which
        would forget the band's evidence at each step out."""
        o = self.options
        if not crossed or not o.boundary_hazard:
            return o.hazard
        trust = self.trust.value if o.map_trust else 1.0
        h0 = max(o.hazard, o.boundary_hazard * trust)
        if not o.region_trust:
            return h0
        return max(o.hazard, self.regions.hazard(self._last_key, key, h0, o.region_hazard))

    def _mixed_known(self, mixed, key) -> bool:
        """(``mixed_cycles``, off by default.) Whether a cycle that stood on the regions ``mixed`` of another surface within it
        (and began and ended in region ``key``) is a known mixture, no evidence: where
        ``region_trust`` has confirmed every one of those regions to ``mixed_confirmed``
        (the map proved right on both sides of that edge, so the cycle walked part on each
        of two known floors: on ``patch3_carpet`` at noise 2, 22 of 39 false switches came
        from such cycles of a robot turning on the patch's edge). Where a region is not
        confirmed the cycle stays evidence, as before: a robot standing on a wrong map's
        band's edge (``wrongmap4``) learns the band's floor from those cycles."""
        o = self.options
        on = o.mixed_cycles and o.region_trust and o.boundary_hazard and o.boundary_mixed
        if not mixed or not on:
            return False
        return min(self.regions.fractions(k)[0] for k in (*mixed, key)) >= o.mixed_confirmed

    def update(
        self, states, motion, prior=None, crossed: bool = False, region=None, mixed=()
    ) -> SurfaceEstimate:
        """One completed cycle of gait ``states`` that moved the robot by ``motion``
        (``[dx, dy, dtheta]``, body frame of the cycle's start); ``prior``: the map's
        surface at the pose (a name) or probabilities per surface; ``crossed``: the map's
        surface at the cycle's end is not the one at its start (``boundary_hazard``);
        ``region``: a key of the map region at the cycle's end (``region_trust``; None: the
        map's surface label ``prior`` is the region); ``mixed``: the keys of the regions of
        another surface of the map the robot stood on within the cycle, which began and
        ended on one (with ``mixed_cycles``, no evidence where ``region_trust`` has
        confirmed every region it touched: :meth:`_mixed_known`; no change expected)."""
        o = self.options
        x = np.asarray(motion, dtype=float)
        if x.shape != (3,) or not np.all(np.isfinite(x)):
            raise ValueError(f"motion must be 3 finite numbers (dx m, dy m, dtheta rad), got {x}")
        key = region if region is not None else (prior if isinstance(prior, str) else None)
        self._retrust()
        cd = self.regions.fractions(key) if o.region_trust else (0.0, 0.0)
        if not crossed:
            # confirmed only says the map is right where the robot crossed into the region:
            # a region as large as the floor may still be wrong further on (the supervisor's
            # map-is-wrong test: a carpet the map calls mat, inside the confirmed floor)
            cd = (0.0, cd[1])
        w_now = self._map_weight(cd)
        q = self._prior(prior, w_now)
        hazard = self._hazard(crossed, key)
        g = self._gaits.get(tuple(int(v) for v in states))
        used = g is not None and int(self._runs.known[:, g].sum()) >= 2
        # A cycle over one of the map's boundaries walked part on each floor: it is evidence
        # of neither model (it may even fit the old floor's best), only of the change.
        used = used and not (crossed and o.boundary_hazard and o.boundary_mixed)
        used = used and not self._mixed_known(mixed, key)
        ll = None
        if used:
            best = int(np.argmax(self.p))  # the most probable surface before the cycle
            ll = self._runs.update(g, x, hazard, q, self.scale.value)
            if o.noise_scale and self._runs.known[best, g]:
                self.scale.update(g, x, best, self._runs.noise[best, g], self._runs.drift[best, g])
            if o.map_trust:
                self.trust.update(self._runs.fresh_ll, self.surfaces, prior)
        else:
            self._runs.drift_only(hazard, q)
        self._shift_born(prior, w_now, cd)
        self._last_key = key
        post = self.p
        self.cycle += 1
        best = int(np.argmax(post))
        self.run_length = self._runs.map_run_length()
        switched = False
        if self.surfaces[best] != self.confident and post[best] >= o.threshold:
            # held for ``confirm`` updates in a row (a one-cycle spike is noise: below)
            self._held = self._held + 1 if self._held_by == best else 1
            self._held_by = best
            if self._held >= o.confirm:
                self.confident = self.surfaces[best]
                switched = True
                self._held, self._held_by = 0, -1
        else:
            self._held, self._held_by = 0, -1
        if used and o.region_trust:
            c = self.surfaces.index(self.confident)
            self.regions.update(key, prior, self.confident, float(post[c]), o.threshold)
        lls = {}
        if ll is not None:
            row = ll[min(max(self.run_length - 1, 0), len(ll) - 1)]
            lls = {s: float(v) for s, v in zip(self.surfaces, row, strict=True)}
        return SurfaceEstimate(
            probabilities={s: float(v) for s, v in zip(self.surfaces, post, strict=True)},
            most_likely=self.surfaces[best],
            confident=self.confident,
            switched=switched,
            cycles_since_change=self.run_length,
            cycle=self.cycle,
            used=used,
            log_likelihood=lls,
            noise_scale=self.scale.value,
            map_trust=self.trust.value,
            map_weight=w_now,
        )
