"""The simulated robot body: limb-state changes move it by random motion primitives.

Paper, Sec. "Gait Synthesis": each transition ``i -> j`` between robot states (a motion
primitive, an edge e of the digraph) moves the body by a draw ``w_e ~ N(mu_e, Sigma_e)``
expressed in the body frame of the starting state. :class:`Body` applies exactly that to its
hub pose ``g``: ``g <- g * w_e``, with these knobs on top of the model
(:class:`agents.sim.model.MotionModel`, of N_s = 2^N states for N limbs: the limb bits of a
state are :func:`common.robot.state_bits`, limb 1 the most significant):

- ``noise_scale``: multiplies every standard deviation (0 = the means, exactly);
- ``limb_asymmetry``: one factor a_k per limb; a transition that changes limbs C moves
  ``1 + mean(a_k, k in C)`` times as far (a weaker or stronger limb);
- ``drift``: a slow change of the substrate, an Ornstein-Uhlenbeck process over simulated
  time (time constant ``drift_time``) that scales translations by ``1 + d_s`` and adds a
  rotation bias ``d_r`` per primitive (0 = off);
- ``seed``: every draw comes from one ``numpy.random.Generator``; the same seed and the same
  state sequence give the same poses, bit for bit;
- ``broken_limb``: limb K (1..N; 0 = none) no longer curls: the body ignores K's bit of every
  commanded state, so it is in the state with K relaxed, a change of K alone moves nothing
  and ``i -> j`` moves as ``i' -> j'`` (both with K relaxed); ``curl_at`` shows K relaxed.

Surfaces: with a :class:`agents.sim.floor.Floor` (a world that names surfaces), each
transition is drawn from the model of the surface under the hub where it starts, on the
world's floor layer (:mod:`agents.sim.floor`); the draw takes the same random numbers on
every surface, so a world without surfaces moves exactly as before. ``surface`` says where
the hub is, ``surface_changes`` counts the crossings onto another surface.

Obstacles are physical: the body is a disc of ``model.body_radius`` around the hub that
slides along the primitive's path (the SE(2) geodesic ``g * exp(s log w)``, s in [0, 1]) and
stops at the last free sample before it would overlap an obstacle or leave the floor. Each
blocked primitive counts one collision.

:class:`TimedBody` adds time for the sim agent: a primitive that starts at time t moves the
body along its path during ``motion_time`` seconds, so rendered frames see it move.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from agents.sim.floor import Floor
from agents.sim.model import ModelError, MotionModel
from common import se2
from common.robot import state_bits
from common.world import WorldMap

__all__ = ["Body", "TimedBody", "Step", "BodyKnobs"]

_PATH_STEP = 0.002  # m between collision samples along a primitive's path
_ANGLE_STEP = 0.05  # rad between collision samples


@dataclass
class BodyKnobs:
    """The body's knobs (see the module doc)."""

    noise_scale: float = 1.0
    limb_asymmetry: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)  # one per limb
    drift: float = 0.0  # standard deviation of the stationary drift (fraction, rad/primitive)
    drift_time: float = 120.0  # s, time constant of the drift
    seed: int = 0
    broken_limb: int = 0  # 1..N: that limb no longer curls (0: none)

    def validate(self, limbs: int = 4) -> None:
        """Raise ValueError for a knob out of range; ``limb_asymmetry`` needs one factor per
        limb (all zeros, the default of ``[sim] limb_asymmetry``, fit any limb count)."""
        if not (math.isfinite(self.noise_scale) and self.noise_scale >= 0):
            raise ValueError(f"noise_scale must be >= 0, got {self.noise_scale}")
        if not any(self.limb_asymmetry):
            self.limb_asymmetry = (0.0,) * limbs
        if len(self.limb_asymmetry) != limbs or not all(
            math.isfinite(a) and -1.0 < a < 1.0 for a in self.limb_asymmetry
        ):
            raise ValueError(
                f"limb_asymmetry must be {limbs} numbers in (-1, 1) (one per limb), got "
                f"{list(self.limb_asymmetry)}"
            )
        k = self.broken_limb
        if isinstance(k, bool) or not isinstance(k, int) or not 0 <= k <= limbs:
            raise ValueError(f"broken_limb must be 0 (none) or a limb 1..{limbs}, got {k!r}")
        if not (math.isfinite(self.drift) and self.drift >= 0):
            raise ValueError(f"drift must be >= 0, got {self.drift}")
        if not self.drift_time > 0:
            raise ValueError(f"drift_time must be > 0 s, got {self.drift_time}")


@dataclass
class Step:
    """What one limb-state change did: the primitive, the drawn motion, where it ended."""

    from_state: int
    to_state: int
    drawn: np.ndarray  # w_e as drawn (body frame of from_state)
    start: np.ndarray  # hub pose before
    end: np.ndarray  # hub pose after (short of ``start * drawn`` when blocked)
    fraction: float  # of the drawn path travelled (1.0 unless blocked)
    collided: bool
    surface: str = ""  # the surface it was drawn on ("" without a floor)


class Body:
    """The discrete body: :meth:`transition` applies one primitive at once (the evaluator's
    fast path; :class:`TimedBody` spreads it over time). With a ``floor``, ``model`` is the
    floor's own surface's (``floor.default``) and each transition moves by the model of the
    surface under the hub."""

    def __init__(
        self,
        model: MotionModel,
        world: WorldMap | None = None,
        pose=(0.0, 0.0, 0.0),
        state: int = 1,
        knobs: BodyKnobs | None = None,
        floor: Floor | None = None,
    ):
        self.floor = floor
        model = floor.default if floor is not None else model
        self.model = model
        self.world = world
        self.limbs = model.limbs
        self.knobs = knobs or BodyKnobs()
        self.knobs.validate(self.limbs)
        self.rng = np.random.default_rng(self.knobs.seed)
        self.pose = np.asarray(pose, dtype=float).copy()
        # Limb bits of every state, computed once (the evaluator draws millions of edges).
        self.bits = {s: state_bits(s, self.limbs) for s in range(1, model.n_states + 1)}
        # The broken limb's bit is cleared from every commanded state (its mask in the
        # state number: limb 1 is the most significant bit of state - 1).
        k = self.knobs.broken_limb
        self._broken_mask = (1 << (self.limbs - k)) if k else 0
        self.state = self.effective(self._checked(state))
        self.collisions = 0
        self.transitions = 0
        self.sim_time = 0.0
        self._drift = np.zeros(2)  # (translation scale, rotation bias)
        # Each surface's edge means and Cholesky factors, computed once.
        self.surface = ""  # the surface under the hub ("" without a floor)
        self.surface_changes = 0
        if floor is None:
            self._tables = {"": (model.mean, _edge_factors(model))}
        else:
            self._tables = {}
            for name, m in floor.models.items():
                if m.n_states != model.n_states:
                    raise ModelError(
                        f"motion model {m.name!r} of surface {name!r} has {m.n_states} "
                        f"states, the body {model.n_states}"
                    )
                self._tables[name] = (m.mean, _shared_factors(m))
            self.surface = floor.surface_at(self.pose[0], self.pose[1])
        self._mean, self._chol = self._tables[self.surface]

    def _checked(self, state) -> int:
        s = int(state)
        if s not in self.bits:
            raise ModelError(
                f"state {state} is not a state of motion model {self.model.name!r} "
                f"(1..{self.model.n_states}, {self.limbs} limbs)"
            )
        return s

    def effective(self, state: int) -> int:
        """The state the body is in when ``state`` is commanded (the broken limb relaxed)."""
        return ((state - 1) & ~self._broken_mask) + 1

    # -- the model ----------------------------------------------------------------------------
    def draw(self, i: int, j: int, dt: float) -> np.ndarray:
        """One draw w_e of primitive ``i -> j`` with the knobs applied (advances the RNG)."""
        mu = self._mean[i - 1, j - 1]
        z = self.rng.standard_normal(3)
        w = mu + self.knobs.noise_scale * (self._chol[i - 1, j - 1] @ z)
        changed = [
            k for k, (a, b) in enumerate(zip(self.bits[i], self.bits[j], strict=True)) if a != b
        ]
        gain = 1.0 + float(np.mean([self.knobs.limb_asymmetry[k] for k in changed]))
        if self.knobs.drift > 0:
            self._advance_drift(dt)
            gain *= 1.0 + self._drift[0]
            w[2] += self._drift[1]
        w[:2] *= gain
        return w

    def _advance_drift(self, dt: float) -> None:
        # Exact discretisation of an OU process with stationary std ``drift``.
        a = math.exp(-max(dt, 0.0) / self.knobs.drift_time)
        s = self.knobs.drift * math.sqrt(max(1.0 - a * a, 0.0))
        scale = np.array([1.0, 0.02])  # rotation bias in rad is ~1/50 of the fractional gain
        self._drift = a * self._drift + s * scale * self.rng.standard_normal(2)

    def _enter(self, surface: str) -> None:
        """The hub is on ``surface``: later draws come from its model."""
        if surface != self.surface:
            self.surface = surface
            self.surface_changes += 1
            self._mean, self._chol = self._tables[surface]

    def surface_model(self) -> MotionModel:
        """The motion model the next transition is drawn from."""
        if self.floor is None:
            return self.model
        return self.floor.models[self.surface]

    # -- collisions ---------------------------------------------------------------------------
    def blocked(self, x, y) -> np.ndarray:
        """Whether the body disc centred at hub points (x, y) overlaps an obstacle."""
        if self.world is None:
            return np.zeros(np.shape(x), dtype=bool)
        r = self.model.body_radius
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        w = self.world
        hit = (x < r) | (y < r) | (x > w.width - r) | (y > w.height - r)
        for ob in w.obstacles:
            hit |= ob.contains(x, y, r)  # rectangle grown by r: close to the disc test
        if w.grid is not None:
            hit |= w.grid.contains(x, y)
        return hit

    def clearance(self, x: float, y: float) -> float:
        """Distance (m) from the body disc's edge to the nearest obstacle (negative inside)."""
        if self.world is None or not self.world.obstacles:
            return math.inf
        return float(self.world.clearance(x, y)) - self.model.body_radius

    def _far_from_everything(self, start: np.ndarray, w: np.ndarray) -> bool:
        """Whether no point of the primitive's path can touch anything: the hub moves at most
        about |translation| (the geodesic's arc is within 1.6x its chord for |dtheta| < 1)."""
        if self.world is None:
            return True
        if self.world.grid is not None or abs(w[2]) > 1.0:
            return False
        reach = 1.6 * math.hypot(w[0], w[1]) + self.model.body_radius + 1e-3
        x, y = float(start[0]), float(start[1])
        wd = self.world
        if not (reach < x < wd.width - reach and reach < y < wd.height - reach):
            return False
        return not wd.obstacles or float(wd.clearance(x, y)) > reach

    def _resolve(self, start: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, float, bool]:
        """Slide along start * exp(s log w); stop before the first blocked sample."""
        if self._far_from_everything(start, w):
            return se2.compose(start, w), 1.0, False
        xi = se2.log(w)
        n = max(
            1, int(math.ceil(max(math.hypot(xi[0], xi[1]) / _PATH_STEP, abs(xi[2]) / _ANGLE_STEP)))
        )
        s = np.linspace(0.0, 1.0, n + 1)[1:]
        path = se2.compose(start, se2.exp(xi[None, :] * s[:, None]))
        hit = self.blocked(path[:, 0], path[:, 1])
        if not hit.any():
            return path[-1], 1.0, False
        k = int(np.argmax(hit))
        if k == 0:
            return start.copy(), 0.0, True
        return path[k - 1], float(s[k - 1]), True

    # -- stepping -----------------------------------------------------------------------------
    def transition(self, new_state: int, dt: float | None = None) -> Step | None:
        """Enter ``new_state`` (1..N_s) ``dt`` s (default: the model's transition time) after
        the previous change; None if unchanged."""
        new_state = self.effective(self._checked(new_state))
        dt = self.model.transition_time if dt is None else dt
        self.sim_time += dt
        if new_state == self.state:
            return None
        i, j = self.state, new_state
        start = self.pose.copy()
        if self.floor is not None:  # the surface under the hub where the transition starts
            self._enter(self.floor.surface_at(start[0], start[1]))
        w = self.draw(i, j, dt)
        end, frac, hit = self._resolve(start, w)
        self.pose = end
        self.state = j
        self.transitions += 1
        if hit:
            self.collisions += 1
        return Step(i, j, w, start, end, frac, hit, self.surface)

    def run_states(self, states, cycles: int = 1, dt: float | None = None) -> list[Step]:
        """Run a cycle of states ``cycles`` times, as the firmware does (the evaluator's path)."""
        out = []
        for _ in range(int(cycles)):
            for s in states:
                st = self.transition(s, dt)
                if st is not None:
                    out.append(st)
        return out


class TimedBody:
    """A :class:`Body` in simulated time: each primitive moves the hub along its (resolved)
    path during ``model.motion_time`` seconds after the limb change."""

    def __init__(self, body: Body):
        self.body = body
        self._last_change = 0.0
        self._moving: Step | None = None
        self._t0 = 0.0

    def set_state(self, state: int, t: float) -> Step | None:
        """The board entered ``state`` at simulated time ``t`` (s)."""
        dt = (
            max(t - self._last_change, 0.0)
            if self.body.transitions
            else self.body.model.transition_time
        )
        self._last_change = t
        step = self.body.transition(state, dt)
        if step is not None:
            self._moving = step
            self._t0 = t
        return step

    def pose_at(self, t: float) -> np.ndarray:
        """Hub pose at simulated time ``t`` (interpolated during the current primitive)."""
        m = self._moving
        if m is None:
            return self.body.pose.copy()
        s = (t - self._t0) / self.body.model.motion_time
        if s >= 1.0:
            return self.body.pose.copy()
        s = max(s, 0.0)
        xi = se2.log(se2.between(m.start, m.end))
        return se2.compose(m.start, se2.exp(xi * s))

    def curl_at(self, t: float) -> tuple[float, ...]:
        """Per-limb curl 0..1 at time ``t`` (limbs curl or relax over the motion time)."""
        bits = self.body.bits[self.body.state]
        m = self._moving
        if m is None:
            return tuple(float(b) for b in bits)
        s = min(max((t - self._t0) / self.body.model.motion_time, 0.0), 1.0)
        prev = self.body.bits[m.from_state]
        return tuple(float(a + (b - a) * s) for a, b in zip(prev, bits, strict=True))


# The factors of the surfaces' models, which agents.sim.floor loads once per process: the
# evaluator builds a body per run (id -> (model, factors); the model kept so the id stays
# its own).
_FACTORS: dict[int, tuple[MotionModel, np.ndarray]] = {}


def _shared_factors(model: MotionModel) -> np.ndarray:
    hit = _FACTORS.get(id(model))
    if hit is None or hit[0] is not model:
        hit = _FACTORS[id(model)] = (model, _edge_factors(model))
    return hit[1]


def _edge_factors(model: MotionModel) -> np.ndarray:
    """A factor L_e (L L^T = Sigma_e) of every edge of ``model``."""
    chol = np.zeros_like(model.cov)
    for i in range(model.n_states):
        for j in range(model.n_states):
            if i != j:
                chol[i, j] = _psd_sqrt(model.cov[i, j])
    return chol


def _psd_sqrt(c: np.ndarray) -> np.ndarray:
    """A factor L with L L^T = c for a symmetric PSD c (eigen-decomposition, robust to rank)."""
    w, v = np.linalg.eigh(0.5 * (c + c.T))
    return v @ np.diag(np.sqrt(np.clip(w, 0.0, None)))
