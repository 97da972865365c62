"""Gait synthesis: from a learned primitives table and weights to a gait library.

Paper, Sec. "Gait Synthesis" and "Gait Library"; the formulation is written out in
``docs/gaits.md`` ("Synthesis"). The robot has N limbs and N_s = 2^N states (the table's
``n_states``: 16 for the paper's robot, 8 for the three-limb one); with ``z in {0,1}^m``
over the m = N_s (N_s - 1) edges of the state digraph, ``P`` (2 x m) the mean translations
and ``Theta`` (1 x m) the mean rotations of the edges (cm and rad, y up), ``S_p = var_x +
var_y`` and ``S_theta = var_theta`` (sample variances, ddof 1, cm^2 and rad^2):

- translation gait for a direction phi: minimise
  ``(-alpha_t (cos phi, sin phi) P + beta_t S_p + gamma_t 1^T) z`` s.t.
  ``|Theta z| <= eps_theta``, for every phi of ``directions``; T1 is the best of the sweep
  (lowest objective), T2..TN are T1 with the limb bits rotated right by 1..N-1 places
  (:func:`common.robot.rotate_limbs`), which turns its direction by ``k 360/N`` degrees;
- rotation gait: minimise ``(alpha_theta Theta + beta_theta S_theta + gamma_theta 1^T) z``
  s.t. ``|P_x z| <= eps_p`` and ``|P_y z| <= eps_p``, for ``alpha_theta = +|alpha|`` and
  ``-|alpha|``; R is the one that turns more per cycle;

each subject to the cycle constraints of :mod:`agents.gaits.bilp`. The objective is linear
(small-angle sums); each gait's predicted motion is then the SE(2) product of its mean edge
poses in traversal order, with the covariance propagated to first order
(:func:`predict_cycle`), and a warning when the two differ much.

A broken limb K (``broken_limb``): only the states that keep limb K relaxed, and the edges
among them, may be used, so no gait curls it; rotating the limb bits would curl K, so
T2..TN are then each solved from the data, for T1's direction turned by ``k 360/N``.

:func:`synthesize` is the in-process entry point (``terresoro gaits discover`` chains it);
``terresoro gaits synthesize`` is its command.
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass, field

import numpy as np

from agents.gaits.bilp import BilpError, solve_cycle
from common import se2
from common.config import SynthesisSection
from common.gaits import DEFAULT_ROBOT, STATE_DURATION, Gait, GaitLibrary
from common.primitives import N_STATES, Primitives, edge_label, edge_of
from common.robot import ROBOTS_DIR, Robot, RobotError, load_robot
from common.robot import rotate_limbs as _rotate_limbs

__all__ = [
    "SynthesisError",
    "Weights",
    "SynthesizedGait",
    "Synthesis",
    "synthesize",
    "predict_cycle",
    "cycle_edges",
    "edge_lists",
    "rotate_limbs",
    "relaxed_states",
    "edge_matrices",
]

Weights = SynthesisSection  # alpha_t ... directions_deg, defaults in common.config
# Warn when the SE(2) prediction's translation is further from the linear sum than this
# (m, plus a fraction of the sum's length).
WARN_ABS = 0.002
WARN_REL = 0.25


@functools.lru_cache(maxsize=8)
def edge_lists(n_states: int = N_STATES) -> tuple[np.ndarray, np.ndarray]:
    """0-based tail and head state of every edge (index = label - 1) of ``n_states``."""
    pairs = [edge_of(e + 1, n_states) for e in range(n_states * (n_states - 1))]
    tails = np.array([i - 1 for i, _ in pairs])
    heads = np.array([j - 1 for _, j in pairs])
    tails.flags.writeable = heads.flags.writeable = False
    return tails, heads


# The paper's robot (16 states, 240 edges), as before.
TAILS, HEADS = edge_lists(N_STATES)


class SynthesisError(ValueError):
    """Synthesis that cannot be done: bad primitives or weights, or an infeasible BILP."""


@dataclass
class SynthesizedGait:
    """One solved (or symmetry-derived) gait with its linear and SE(2) predictions (SI)."""

    name: str
    kind: str  # "translation" | "rotation"
    states: list[int]  # state numbers 1..N_s, one cycle; the cycle starts from the last one
    objective: float
    linear: np.ndarray  # (P z / 100, Theta z): m, m, rad
    mean: np.ndarray  # SE(2) product of the mean edge poses: m, m, rad
    cov: np.ndarray  # first-order propagated covariance (3, 3)
    direction_deg: float | None = None
    alpha_theta: float | None = None
    label: str = ""
    cuts: int = 0
    solves: int = 0  # MILP solves (1 + subtour rounds); 0 when derived by symmetry
    seconds: float = 0.0
    source: str = "BILP"
    state_time: float = STATE_DURATION  # s per state on the robot
    # T_k+1 = T1 rotated by k: T1's direction of motion turned by k 360/N (deg)
    expected_direction_deg: float | None = None
    # How ``mean`` was predicted; with cross-validation (agents/gaits/holdout.py) the
    # in-sample prediction is kept in ``in_sample`` and ``predicted_var`` is the variance of
    # the prediction of the mean motion per cycle (diagonal, 3).
    prediction: str = "the primitives' means"
    in_sample: np.ndarray | None = None
    predicted_var: np.ndarray | None = None

    def to_json(self) -> dict:
        """The entry of ``terresoro gaits synthesize --json``."""
        d = {"name": self.name, "kind": self.kind, "states": list(self.states)}
        if self.kind == "translation":
            d["direction_deg"] = self.direction_deg
        else:
            d["alpha_theta"] = self.alpha_theta
        d["objective"] = self.objective
        d["predicted"] = {
            "mean": [float(v) for v in self.mean],
            "cov": [[float(v) for v in row] for row in self.cov],
            "linear": [float(v) for v in self.linear],
        }
        d["label"] = self.label  # R, T1..TN or ""
        return d

    @property
    def period(self) -> float:
        """Q = states x the robot's time per state (s)."""
        return len(self.states) * self.state_time

    def to_gait(self) -> Gait:
        """The library entry: predicted motion per cycle, period = states x time per state."""
        return Gait(
            name=self.label or self.name,
            role=self.kind,
            states=tuple(self.states),
            period=self.period,
            mean=np.array(self.mean, dtype=float),
            cov=np.array(self.cov, dtype=float),
            label=self.label,
            note=f"synthesized ({self.source}); motion predicted from {self.prediction}",
        )


@dataclass
class Synthesis:
    """Everything solved: every direction and sense, and the library's R, T1..TN."""

    gaits: list[SynthesizedGait]
    weights: Weights
    provenance: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    robot: str = DEFAULT_ROBOT  # the robot's shipped name or description file
    limbs: int = 4
    surface: str = ""
    broken_limb: int | None = None

    def by_label(self, label: str) -> SynthesizedGait:
        for g in self.gaits:
            if g.label == label:
                return g
        raise KeyError(label)

    @property
    def labels(self) -> list[str]:
        """The library's labels: R, T1..TN."""
        return ["R"] + [f"T{k + 1}" for k in range(self.limbs)]

    def library(self, name: str = "synthesized") -> GaitLibrary:
        """The gait library R, T1..TN of the robot and surface (loadable once saved)."""
        gaits = {}
        for label in self.labels:
            g = self.by_label(label).to_gait()
            gaits[g.name] = g
        src = self.provenance.get("source", "primitives")
        desc = f"synthesized by terresoro gaits synthesize from {src}"
        if self.surface:
            desc += f" (surface {self.surface})"
        if self.broken_limb:
            desc += f", limb {self.broken_limb} broken (kept relaxed)"
        return GaitLibrary(name, gaits, desc, robot=self.robot, surface=self.surface)

    def to_json(self) -> dict:
        """``{"gaits": [...]}`` as ``terresoro gaits synthesize --json`` prints it."""
        return {"gaits": [g.to_json() for g in self.gaits]}


def cycle_edges(states, n_states: int = N_STATES) -> list[int]:
    """Edge indices (label - 1) one cycle traverses, as the firmware runs it: the edge into
    the first state from the last, then each following one."""
    s = [int(v) for v in states]
    return [edge_label(s[k - 1], s[k], n_states) - 1 for k in range(len(s))]


def predict_cycle(mean, cov, edges) -> tuple[np.ndarray, np.ndarray]:
    """SE(2) product of the edges' mean poses in order, and its first-order covariance.

    With ``g = a * b`` and additive errors on (x, y, theta) of ``a`` and ``b``:
    ``Sigma_g = J_a Sigma_a J_a^T + J_b Sigma_b J_b^T``, the Jacobians of the composition.
    """
    g = se2.identity()
    sig = np.zeros((3, 3))
    for e in edges:
        b, sb = np.asarray(mean[e], dtype=float), np.asarray(cov[e], dtype=float)
        c, s = math.cos(g[2]), math.sin(g[2])
        ja = np.array(
            [[1.0, 0.0, -s * b[0] - c * b[1]], [0.0, 1.0, c * b[0] - s * b[1]], [0, 0, 1]]
        )
        jb = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        sig = ja @ sig @ ja.T + jb @ sb @ jb.T
        g = se2.compose(g, b)
    return g, 0.5 * (sig + sig.T)


def rotate_limbs(states, places: int, limbs: int = 4) -> list[int]:
    """States with their limb bits rotated right by ``places`` (limb 1 the leftmost bit)."""
    return _rotate_limbs(states, places, limbs)


def relaxed_states(limb: int, limbs: int) -> list[int]:
    """The state numbers (1..2^N) in which limb ``limb`` (1..N) is relaxed (its bit 0)."""
    if isinstance(limb, bool) or not isinstance(limb, int) or not 1 <= limb <= limbs:
        raise SynthesisError(f"broken limb {limb!r}: the robot's limbs are 1..{limbs}")
    return [s for s in range(1, (1 << limbs) + 1) if not ((s - 1) >> (limbs - limb)) & 1]


def edge_matrices(prims: Primitives) -> dict[str, np.ndarray]:
    """P (2, m) cm, Theta (m,) rad, S_p (m,) cm^2, S_theta (m,) rad^2 and the edges that
    can be used (measured at least twice, so they have a variance)."""
    if not isinstance(prims, Primitives):
        raise SynthesisError(f"primitives must be a Primitives table, got {type(prims).__name__}")
    usable = prims.n >= 2
    var = np.diagonal(prims.cov, axis1=1, axis2=2)  # (m, 3)
    bad = usable & ~np.all(np.isfinite(var), axis=1)
    if bad.any():
        i, j = prims.edge(int(np.flatnonzero(bad)[0]) + 1)
        raise SynthesisError(
            f"edge {i} -> {j}: measured {prims.n[bad][0]} times but its variance is not finite"
        )
    mean = np.where(usable[:, None], prims.mean, 0.0)
    var = np.where(usable[:, None], var, 0.0)
    if np.any(var < 0):
        i, j = prims.edge(int(np.flatnonzero((var < 0).any(1))[0]) + 1)
        raise SynthesisError(f"edge {i} -> {j}: negative variance")
    return {
        "P": mean[:, :2].T * 100.0,
        "Theta": mean[:, 2].copy(),
        "S_p": (var[:, 0] + var[:, 1]) * 1e4,
        "S_theta": var[:, 2].copy(),
        "usable": usable,
    }


def _check_weights(w: Weights) -> None:
    for k, v in asdict(w).items():
        vals = v if isinstance(v, list) else [v]
        for x in vals:
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise SynthesisError(f"synthesis.{k} must be finite numbers, got {v!r}")
    if w.eps_theta_deg < 0 or w.eps_p_cm < 0:
        raise SynthesisError(
            f"synthesis tolerances must be >= 0, got eps_theta_deg {w.eps_theta_deg}, "
            f"eps_p_cm {w.eps_p_cm}"
        )
    if not w.directions_deg:
        raise SynthesisError("synthesis.directions_deg is empty: give at least one direction")
    if w.alpha_theta == 0:
        raise SynthesisError("synthesis.alpha_theta is 0: the rotation objective has no rotation")


@dataclass
class _Problem:
    """What every solve of one synthesis shares: the table, its matrices, the robot."""

    prims: Primitives
    em: dict
    robot: Robot
    allowed: np.ndarray  # edges the BILP may use
    what: str = ""  # appended to every problem's name (the broken limb)

    def solve(self, cost, A, lo, hi, what):
        tails, heads = edge_lists(self.prims.n_states)
        try:
            return solve_cycle(cost, tails, heads, self.prims.n_states, A=A, lo=lo, hi=hi,
                               allowed=self.allowed, what=what + self.what)  # fmt: skip
        except BilpError as e:
            raise SynthesisError(str(e)) from None

    def solution(self, kind, name, states0, objective, sol=None, **kw) -> SynthesizedGait:
        # End the cycle at its lowest state (G = 3 15 1 ends at rest), unless derived by symmetry.
        states = [s + 1 for s in states0]
        if sol is not None:
            k = states.index(min(states))
            states = states[k + 1 :] + states[: k + 1]
        em, prims = self.em, self.prims
        edges = cycle_edges(states, prims.n_states)
        lin = np.array(
            [em["P"][0, edges].sum() / 100, em["P"][1, edges].sum() / 100, em["Theta"][edges].sum()]
        )
        mean, cov = predict_cycle(prims.mean, prims.cov, edges)
        return SynthesizedGait(
            name=name,
            kind=kind,
            states=states,
            objective=float(objective),
            linear=lin,
            mean=mean,
            cov=cov,
            cuts=sol.cuts if sol else 0,
            solves=sol.solves if sol else 0,
            seconds=sol.seconds if sol else 0.0,
            state_time=self.robot.transition_time,
            **kw,
        )

    def translation(self, w: Weights, phi_deg: float, name: str, say, **kw) -> SynthesizedGait:
        """The BILP's translation gait for direction ``phi_deg``."""
        eps_t = math.radians(w.eps_theta_deg)
        what = f"translation gait for direction {phi_deg:g} deg"
        cost = _translation_cost(w, self.em, phi_deg)
        sol = self.solve(cost, self.em["Theta"][None, :], [-eps_t], [eps_t], what)
        g = self.solution("translation", name, sol.states, sol.objective, sol,
                          direction_deg=float(phi_deg), **kw)  # fmt: skip
        say(
            f"{what}: states {g.states}, objective {g.objective:.3f}, {sol.cuts} cuts, {sol.seconds:.3f} s"
        )
        return g

    def rotations(self, w: Weights, say) -> list[SynthesizedGait]:
        """The BILP's rotation gait for each sense (counter-clockwise, clockwise)."""
        out = []
        for sense, a in (("ccw", -abs(w.alpha_theta)), ("cw", abs(w.alpha_theta))):
            cost = a * self.em["Theta"] + w.beta_theta * self.em["S_theta"] + w.gamma_theta
            what = f"rotation gait ({sense}, alpha_theta {a:g})"
            eps = w.eps_p_cm
            sol = self.solve(cost, self.em["P"], [-eps, -eps], [eps, eps], what)
            g = self.solution("rotation", f"rot_{sense}", sol.states, sol.objective, sol,
                              alpha_theta=a)  # fmt: skip
            say(
                f"{what}: states {g.states}, objective {g.objective:.3f}, {sol.cuts} cuts, {sol.seconds:.3f} s"
            )
            out.append(g)
        return out

    def rotated(self, w: Weights, t1: SynthesizedGait, k: int) -> SynthesizedGait:
        """T_k+1: T1 with its limb bits rotated right by ``k`` (no solve)."""
        n = self.robot.limbs
        P = self.em["P"]
        states = rotate_limbs(t1.states, k, n)
        edges = cycle_edges(states, self.prims.n_states)
        lin_xy = np.array([P[0, edges].sum(), P[1, edges].sum()])
        d = math.degrees(math.atan2(lin_xy[1], lin_xy[0]))
        cost = _translation_cost(w, self.em, d)
        if not self.em["usable"][edges].all():
            raise SynthesisError(f"T{k + 1} = T1 rotated by {k}: uses an edge without a variance")
        t1_dir = math.degrees(math.atan2(t1.linear[1], t1.linear[0]))
        return self.solution(
            "translation",
            f"T{k + 1}",
            [s - 1 for s in states],
            cost[edges].sum(),
            direction_deg=round(d, 1),
            label=f"T{k + 1}",
            source=f"T1 ({t1.name}) with limb bits rotated right by {k}",
            expected_direction_deg=round((t1_dir + k * self.robot.direction_turn_deg) % 360, 1),
        )


def _translation_cost(w: Weights, em: dict, phi_deg: float) -> np.ndarray:
    """-alpha_t (cos phi, sin phi) P + beta_t S_p + gamma_t, per edge."""
    phi = math.radians(phi_deg)
    along = math.cos(phi) * em["P"][0] + math.sin(phi) * em["P"][1]
    return -w.alpha_t * along + w.beta_t * em["S_p"] + w.gamma_t


def _robot_of(prims: Primitives, robot) -> tuple[Robot, str]:
    """The robot description (and the name a library keeps) for ``prims``; refuses a robot
    whose state count is not the table's."""
    kind = robot if isinstance(robot, str) else prims.robot
    if isinstance(robot, Robot):
        # A library names its robot so that it loads again: the shipped name, else the file.
        kind = robot.name if (ROBOTS_DIR / f"{robot.name}.toml").is_file() else robot.source
    try:
        desc = robot if isinstance(robot, Robot) else load_robot(kind)
    except RobotError as e:
        raise SynthesisError(f"robot {kind!r}: {e}") from None
    if desc.n_states != prims.n_states:
        raise SynthesisError(
            f"robot {desc.name!r} has {desc.n_states} states ({desc.limbs} limbs) but the "
            f"primitives have {prims.n_states} ({prims.n_edges} edges): another robot's table"
        )
    return desc, kind


def synthesize(
    prims: Primitives,
    weights: Weights | None = None,
    log=None,
    *,
    robot: Robot | str | None = None,
    surface: str | None = None,
    broken_limb: int | None = None,
) -> Synthesis:
    """Solve every direction and both rotation senses; label T1..TN and R (module doc).

    ``robot`` (default: the table's) must have the table's state count; ``surface``
    (default: the table's) names the library's surface; ``broken_limb`` (1..N) keeps that
    limb relaxed in every gait. ``log(text)`` receives progress and warnings (default:
    nothing). Raises :class:`SynthesisError` on bad input or an infeasible problem.
    """
    w = weights or Weights()
    _check_weights(w)
    say = log or (lambda text: None)
    desc, kind = _robot_of(prims, robot)
    surface = prims.surface if surface is None else surface
    em = edge_matrices(prims)
    warnings: list[str] = []
    if not em["usable"].all():
        msg = f"{int((~em['usable']).sum())} edges measured fewer than 2 times are not used"
        warnings.append(msg)
        say(f"warning: {msg}")
    problem = _Problem(prims, em, desc, em["usable"].copy())
    if broken_limb is not None:
        keep = np.zeros(desc.n_states, dtype=bool)
        keep[[s - 1 for s in relaxed_states(broken_limb, desc.limbs)]] = True
        tails, heads = edge_lists(prims.n_states)
        problem.allowed &= keep[tails] & keep[heads]
        problem.what = f", limb {broken_limb} kept relaxed"
    gaits = [problem.translation(w, phi, f"trans{phi:03.0f}", say) for phi in w.directions_deg]
    rot = problem.rotations(w, say)
    gaits += rot
    t1 = min((g for g in gaits if g.kind == "translation"), key=lambda g: g.objective)
    t1.label = "T1"
    max(rot, key=lambda g: abs(g.mean[2])).label = "R"
    for k in range(1, desc.limbs):
        if broken_limb is None:
            gaits.append(problem.rotated(w, t1, k))
            continue
        # Rotating the limb bits would curl the broken limb: solve the turned direction.
        phi = (t1.direction_deg + k * desc.direction_turn_deg) % 360
        gaits.append(problem.translation(w, phi, f"T{k + 1}", say, label=f"T{k + 1}",
                                         expected_direction_deg=phi))  # fmt: skip
    warnings += _prediction_warnings(gaits, say)
    prov = {**prims.provenance, "trials": list(prims.trials), "edges_used": int(em["usable"].sum())}
    # Only where they differ from the paper's robot, so its records stay as they were.
    if kind != DEFAULT_ROBOT:
        prov["robot"] = kind
    if surface:
        prov["surface"] = surface
    if broken_limb is not None:
        prov["broken_limb"] = int(broken_limb)
        prov["edges_allowed"] = int(problem.allowed.sum())
    return Synthesis(gaits, w, prov, warnings, kind, desc.limbs, surface, broken_limb)


def _prediction_warnings(gaits, say) -> list[str]:
    """A warning per gait whose SE(2) prediction is far from the BILP's linear sum."""
    out = []
    for g in gaits:
        gap = float(np.hypot(*(g.mean[:2] - g.linear[:2])))
        if gap > WARN_ABS + WARN_REL * float(np.hypot(*g.linear[:2])):
            msg = (
                f"{g.label or g.name} {g.states}: SE(2) prediction ({g.mean[0] * 100:.2f}, "
                f"{g.mean[1] * 100:.2f}) cm differs from the BILP's linear sum "
                f"({g.linear[0] * 100:.2f}, {g.linear[1] * 100:.2f}) cm per cycle"
            )
            out.append(msg)
            say(f"warning: {msg}")
    return out
