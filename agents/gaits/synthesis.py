"""Gait synthesis: from a learned primitives table and weights to a gait library.

Paper, Sec. "Gait Synthesis" and "Gait Library"; the formulation is written out in
``docs/gaits.md`` ("Synthesis"). With ``z in {0,1}^240`` over the edges of the state
digraph, ``P`` (2 x 240) the mean translations and ``Theta`` (1 x 240) the mean rotations
of the edges (cm and rad, y up), ``S_p = var_x + var_y`` and ``S_theta = var_theta``
(sample variances, ddof 1, cm^2 and rad^2):

- translation gait for a direction phi: minimise
  ``(-alpha_t (cos phi, sin phi) P + beta_t S_p + gamma_t 1^T) z`` s.t.
  ``|Theta z| <= eps_theta``, for every phi of ``directions``; T1 is the best of the sweep
  (lowest objective), T2..T4 are T1 with the limb bits rotated right by 1, 2, 3 places;
- rotation gait: minimise ``(alpha_theta Theta + beta_theta S_theta + gamma_theta 1^T) z``
  s.t. ``|P_x z| <= eps_p`` and ``|P_y z| <= eps_p``, for ``alpha_theta = +|alpha|`` and
  ``-|alpha|``; R is the one that turns more per cycle;

each subject to the cycle constraints of :mod:`agents.gaits.bilp`. The objective is linear
(small-angle sums); each gait's predicted motion is then the SE(2) product of its mean edge
poses in traversal order, with the covariance propagated to first order
(:func:`predict_cycle`), and a warning when the two differ much.

:func:`synthesize` is the in-process entry point (``terresoro gaits discover`` chains it);
``terresoro gaits synthesize`` is its command.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from agents.gaits.bilp import BilpError, solve_cycle
from common import se2
from common.config import SynthesisSection
from common.gaits import STATE_DURATION, Gait, GaitLibrary, state_bits, state_number
from common.primitives import N_EDGES, N_STATES, Primitives, edge_label, edge_of

__all__ = [
    "SynthesisError",
    "Weights",
    "SynthesizedGait",
    "Synthesis",
    "synthesize",
    "predict_cycle",
    "cycle_edges",
    "rotate_limbs",
    "edge_matrices",
]

Weights = SynthesisSection  # alpha_t ... directions_deg, defaults in common.config
# Warn when the SE(2) prediction's translation is further from the linear sum than this
# (m, plus a fraction of the sum's length).
WARN_ABS = 0.002
WARN_REL = 0.25

# 0-based tail and head state of every edge (index = label - 1)
TAILS = np.array([edge_of(e + 1)[0] - 1 for e in range(N_EDGES)])
HEADS = np.array([edge_of(e + 1)[1] - 1 for e in range(N_EDGES)])


class SynthesisError(ValueError):
    """Synthesis that cannot be done: bad primitives or weights, or an infeasible BILP."""


@dataclass
class SynthesizedGait:
    """One solved (or symmetry-derived) gait with its linear and SE(2) predictions (SI)."""

    name: str
    kind: str  # "translation" | "rotation"
    states: list[int]  # state numbers 1..16, one cycle; the cycle starts from the last one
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
        d["label"] = self.label  # R, T1..T4 or ""
        return d

    def to_gait(self) -> Gait:
        """The library entry: predicted motion per cycle, period = states x 0.45 s."""
        return Gait(
            name=self.label or self.name,
            role=self.kind,
            states=tuple(self.states),
            period=len(self.states) * STATE_DURATION,
            mean=np.array(self.mean, dtype=float),
            cov=np.array(self.cov, dtype=float),
            label=self.label,
            note=f"synthesized ({self.source}); motion predicted from the primitives' means",
        )


@dataclass
class Synthesis:
    """Everything solved: every direction and sense, and the library's R, T1..T4."""

    gaits: list[SynthesizedGait]
    weights: Weights
    provenance: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    def by_label(self, label: str) -> SynthesizedGait:
        for g in self.gaits:
            if g.label == label:
                return g
        raise KeyError(label)

    def library(self, name: str = "synthesized") -> GaitLibrary:
        """The gait library R, T1..T4 (loadable by the planner once saved)."""
        gaits = {}
        for label in ("R", "T1", "T2", "T3", "T4"):
            g = self.by_label(label).to_gait()
            gaits[g.name] = g
        src = self.provenance.get("source", "primitives")
        return GaitLibrary(
            name=name,
            gaits=gaits,
            description=f"synthesized by terresoro gaits synthesize from {src}",
        )

    def to_json(self) -> dict:
        """``{"gaits": [...]}`` as ``terresoro gaits synthesize --json`` prints it."""
        return {"gaits": [g.to_json() for g in self.gaits]}


def cycle_edges(states) -> list[int]:
    """Edge indices (label - 1) one cycle traverses, as the firmware runs it: the edge into
    the first state from the last, then each following one."""
    s = [int(v) for v in states]
    return [edge_label(s[k - 1], s[k]) - 1 for k in range(len(s))]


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


def rotate_limbs(states, places: int) -> list[int]:
    """States with their limb bits rotated right by ``places`` (limb 1 the leftmost bit)."""
    out = []
    for s in states:
        b = state_bits(s)
        k = places % 4
        out.append(state_number(b[-k:] + b[:-k] if k else b))
    return out


def edge_matrices(prims: Primitives) -> dict[str, np.ndarray]:
    """P (2, 240) cm, Theta (240,) rad, S_p (240,) cm^2, S_theta (240,) rad^2 and the
    edges that can be used (measured at least twice, so they have a variance)."""
    if not isinstance(prims, Primitives):
        raise SynthesisError(f"primitives must be a Primitives table, got {type(prims).__name__}")
    usable = prims.n >= 2
    var = np.diagonal(prims.cov, axis1=1, axis2=2)  # (240, 3)
    bad = usable & ~np.all(np.isfinite(var), axis=1)
    if bad.any():
        i, j = edge_of(int(np.flatnonzero(bad)[0]) + 1)
        raise SynthesisError(
            f"edge {i} -> {j}: measured {prims.n[bad][0]} times but its variance is not finite"
        )
    mean = np.where(usable[:, None], prims.mean, 0.0)
    var = np.where(usable[:, None], var, 0.0)
    if np.any(var < 0):
        i, j = edge_of(int(np.flatnonzero((var < 0).any(1))[0]) + 1)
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


def _solution(kind, name, states0, objective, em, prims, sol=None, **kw) -> SynthesizedGait:
    # End the cycle at its lowest state (G = 3 15 1 ends at rest), unless derived by symmetry.
    states = [s + 1 for s in states0]
    if sol is not None:
        k = states.index(min(states))
        states = states[k + 1 :] + states[: k + 1]
    edges = cycle_edges(states)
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
        **kw,
    )


def _translation_cost(w: Weights, em: dict, phi_deg: float) -> np.ndarray:
    """-alpha_t (cos phi, sin phi) P + beta_t S_p + gamma_t, per edge."""
    phi = math.radians(phi_deg)
    along = math.cos(phi) * em["P"][0] + math.sin(phi) * em["P"][1]
    return -w.alpha_t * along + w.beta_t * em["S_p"] + w.gamma_t


def synthesize(prims: Primitives, weights: Weights | None = None, log=None) -> Synthesis:
    """Solve every direction and both rotation senses; label T1..T4 and R (module doc).

    ``log(text)`` receives progress and warnings (default: nothing). Raises
    :class:`SynthesisError` on bad input or an infeasible problem, naming which.
    """
    w = weights or Weights()
    _check_weights(w)
    say = log or (lambda text: None)
    em = edge_matrices(prims)
    warnings: list[str] = []
    if not em["usable"].all():
        msg = f"{int((~em['usable']).sum())} edges measured fewer than 2 times are not used"
        warnings.append(msg)
        say(f"warning: {msg}")
    P, Th = em["P"], em["Theta"]
    gaits: list[SynthesizedGait] = []

    def solve(cost, A, lo, hi, what):
        try:
            return solve_cycle(cost, TAILS, HEADS, N_STATES, A=A, lo=lo, hi=hi,
                               allowed=em["usable"], what=what)  # fmt: skip
        except BilpError as e:
            raise SynthesisError(str(e)) from None

    eps_t = math.radians(w.eps_theta_deg)
    for phi_deg in w.directions_deg:
        cost = _translation_cost(w, em, phi_deg)
        what = f"translation gait for direction {phi_deg:g} deg"
        sol = solve(cost, Th[None, :], [-eps_t], [eps_t], what)
        g = _solution("translation", f"trans{phi_deg:03.0f}", sol.states, sol.objective, em, prims,
                      sol, direction_deg=float(phi_deg))  # fmt: skip
        say(
            f"{what}: states {g.states}, objective {g.objective:.3f}, {sol.cuts} cuts, {sol.seconds:.3f} s"
        )
        gaits.append(g)
    rot = []
    for sense, a in (("ccw", -abs(w.alpha_theta)), ("cw", abs(w.alpha_theta))):
        cost = a * Th + w.beta_theta * em["S_theta"] + w.gamma_theta
        what = f"rotation gait ({sense}, alpha_theta {a:g})"
        eps = w.eps_p_cm
        sol = solve(cost, P, [-eps, -eps], [eps, eps], what)
        g = _solution(
            "rotation", f"rot_{sense}", sol.states, sol.objective, em, prims, sol, alpha_theta=a
        )
        say(
            f"{what}: states {g.states}, objective {g.objective:.3f}, {sol.cuts} cuts, {sol.seconds:.3f} s"
        )
        rot.append(g)
    gaits += rot
    t1 = min((g for g in gaits if g.kind == "translation"), key=lambda g: g.objective)
    t1.label = "T1"
    max(rot, key=lambda g: abs(g.mean[2])).label = "R"
    for k in (1, 2, 3):
        states = rotate_limbs(t1.states, k)
        edges = cycle_edges(states)
        lin_xy = np.array([P[0, edges].sum(), P[1, edges].sum()])
        d = math.degrees(math.atan2(lin_xy[1], lin_xy[0]))
        cost = _translation_cost(w, em, d)
        if not em["usable"][edges].all():
            raise SynthesisError(f"T{k + 1} = T1 rotated by {k}: uses an edge without a variance")
        gaits.append(
            _solution(
                "translation",
                f"T{k + 1}",
                [s - 1 for s in states],
                cost[edges].sum(),
                em,
                prims,
                direction_deg=round(d, 1),
                label=f"T{k + 1}",
                source=f"T1 ({t1.name}) with limb bits rotated right by {k}",
            )  # fmt: skip
        )
    for g in gaits:
        gap = float(np.hypot(*(g.mean[:2] - g.linear[:2])))
        if gap > WARN_ABS + WARN_REL * float(np.hypot(*g.linear[:2])):
            msg = (
                f"{g.label or g.name} {g.states}: SE(2) prediction ({g.mean[0] * 100:.2f}, "
                f"{g.mean[1] * 100:.2f}) cm differs from the BILP's linear sum "
                f"({g.linear[0] * 100:.2f}, {g.linear[1] * 100:.2f}) cm per cycle"
            )
            warnings.append(msg)
            say(f"warning: {msg}")
    prov = {**prims.provenance, "trials": list(prims.trials), "edges_used": int(em["usable"].sum())}
    return Synthesis(gaits, w, prov, warnings)
