"""The gait BILP: the cheapest simple cycle of a digraph, solved to proven optimality.

Paper, Sec. "Gait Synthesis": a gait is a cycle in the digraph of robot states, encoded by
a binary vector ``z in {0,1}^m`` over the m edges. Every gait satisfies

- ``B z = 0`` (``B`` the incidence matrix, head minus tail: as many edges enter a state as
  leave it),
- in-degree ``<= 1`` at every state (so ``z`` is a union of vertex-disjoint simple cycles),
- ``1^T z >= 2`` (a cycle has at least two edges),
- and it is **one** simple cycle. That last condition has exponentially many linear forms,
  so it is enforced lazily: solve, split the solution into its cycles, and while there are
  two or more, add for each cycle ``C`` (vertex set ``S``, lowest state ``u``) and the
  lowest state ``w`` of every other cycle the generalized subtour elimination cut

      sum_{e in delta+(S)} z_e  >=  x_u + x_w - 1,      x_v = sum_{e into v} z_e,

  then solve again. A single simple cycle through ``u`` (inside S) and ``w`` (outside S)
  must leave S at least once, and one that misses ``u`` or ``w`` makes the right side
  <= 0: the cut never removes a single cycle, but removes every solution in which ``u`` and
  ``w`` lie on different cycles. The last solution, a single cycle, is therefore optimal
  over all single cycles.

Side constraints ``lo <= A z <= hi`` (the rotation or translation bounds) and the linear
objective ``c^T z`` are the caller's. The solver is HiGHS through ``scipy.optimize.milp``.
Nothing here knows about robots: :mod:`agents.gaits.synthesis` builds the costs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import Bounds, LinearConstraint, milp
from scipy.sparse import csr_array

__all__ = ["BilpError", "CycleSolution", "solve_cycle", "subtour_cuts", "cycles_of"]

MAX_ROUNDS = 200  # subtour rounds before giving up (the reference needs well under 20)


class BilpError(ValueError):
    """A BILP that cannot be built or solved; the text says which input or why."""


@dataclass
class CycleSolution:
    """The optimal single cycle: edge indices in traversal order and its states."""

    edges: list[int]
    states: list[int]  # states[k] is the tail of edges[k]
    objective: float
    cuts: int = 0  # subtour cuts added
    solves: int = 1  # MILP solves (1 + subtour rounds)
    seconds: float = 0.0
    rounds: list[int] = field(default_factory=list)  # cycles in each rejected solution


def _check_vector(name: str, v, m: int) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != (m,):
        raise BilpError(f"{name} must have one value per edge, shape ({m},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        k = int(np.flatnonzero(~np.isfinite(a))[0])
        raise BilpError(f"{name}[{k}] is {a[k]}: every value must be finite")
    return a


def cycles_of(edges, tails, heads) -> list[list[int]]:
    """Split a set of edges with in- and out-degree <= 1 into cycles (edge lists in order)."""
    succ = {int(tails[e]): int(e) for e in edges}
    left = set(int(e) for e in edges)
    out = []
    while left:
        start = min(left)
        cyc, e = [], start
        while e in left:
            left.discard(e)
            cyc.append(e)
            nxt = succ.get(int(heads[e]))
            if nxt is None:
                raise BilpError("solution is not a union of cycles (an edge leads nowhere)")
            e = nxt
        out.append(cyc)
    return out


def subtour_cuts(cycles, tails, heads, n_states: int) -> list[np.ndarray]:
    """Cut rows ``a`` with ``a^T z >= -1`` removing the multi-cycle solution ``cycles``.

    Row: +1 on every edge leaving S, -1 on every edge into u and into w (module doc)."""
    tails = np.asarray(tails)
    heads = np.asarray(heads)
    vsets = [{int(tails[e]) for e in c} for c in cycles]
    rows = []
    for k, s in enumerate(vsets):
        leave = np.isin(tails, list(s)) & ~np.isin(heads, list(s))
        # One cut per ordered pair of cycles (u, w their lowest states): on the reference at
        # gamma 0.1 as few rounds as a cut for every u of S, with a fifth of the cuts.
        u = min(s)
        for w in (min(vsets[j]) for j in range(len(vsets)) if j != k):
            a = leave.astype(float)
            a[heads == u] -= 1.0
            a[heads == w] -= 1.0
            rows.append(a)
    return rows


def solve_cycle(
    cost,
    tails,
    heads,
    n_states: int,
    *,
    A=None,
    lo=None,
    hi=None,
    allowed=None,
    what: str = "gait",
    time_limit: float = 60.0,
) -> CycleSolution:
    """The simple cycle minimising ``cost^T z`` subject to ``lo <= A z <= hi``.

    ``tails``/``heads`` give each edge's states (0-based), ``allowed`` (bool per edge)
    fixes the others to 0. Raises :class:`BilpError` naming ``what`` when no cycle meets
    the bounds, when the inputs are malformed, or when the solver fails.
    """
    t0 = time.perf_counter()
    tails, heads = _edge_lists(tails, heads, n_states)
    m = len(tails)
    c = _check_vector(f"{what}: cost", cost, m)
    upper = np.ones(m)
    if allowed is not None:
        allowed = np.asarray(allowed, dtype=bool)
        if allowed.shape != (m,):
            raise BilpError(f"allowed must have shape ({m},), got {allowed.shape}")
        upper[~allowed] = 0.0
    base = _cycle_constraints(tails, heads, n_states)
    if A is not None:
        base.append(_bound_constraint(A, lo, hi, m, what))
    cuts: list[np.ndarray] = []
    rounds: list[int] = []
    for solves in range(1, MAX_ROUNDS + 1):
        cons = list(base)
        if cuts:
            cons.append(LinearConstraint(np.array(cuts), -1.0, np.inf))
        x = _solve(c, cons, upper, time_limit, what, len(cuts))
        chosen = [int(e) for e in np.flatnonzero(x > 0.5)]
        cyc = cycles_of(chosen, tails, heads)
        if len(cyc) == 1:
            edges = cyc[0]
            return CycleSolution(
                edges=edges,
                states=[int(tails[e]) for e in edges],
                objective=float(c[edges].sum()),
                cuts=len(cuts),
                solves=solves,
                seconds=time.perf_counter() - t0,
                rounds=rounds,
            )
        rounds.append(len(cyc))
        cuts += subtour_cuts(cyc, tails, heads, n_states)
    raise BilpError(f"{what}: still several cycles after {MAX_ROUNDS} rounds of subtour cuts")


def _edge_lists(tails, heads, n_states: int) -> tuple[np.ndarray, np.ndarray]:
    """``tails`` and ``heads`` as integer arrays, refused unless they are transitions between
    states ``0 .. n_states - 1``."""
    tails = np.asarray(tails, dtype=int)
    heads = np.asarray(heads, dtype=int)
    m = len(tails)
    if heads.shape != (m,) or m == 0:
        raise BilpError(f"tails and heads must be equal-length edge lists, got {m}, {heads.shape}")
    if np.any((tails < 0) | (tails >= n_states) | (heads < 0) | (heads >= n_states)):
        raise BilpError(f"edge states must be in 0..{n_states - 1}")
    if np.any(tails == heads):
        raise BilpError("a self-loop is not a transition between states")
    return tails, heads


def _cycle_constraints(tails, heads, n_states: int) -> list[LinearConstraint]:
    """The rows that make the chosen edges one or more disjoint cycles of at least two
    edges: flow conservation, in-degree at most 1, at least two edges."""
    m = len(tails)
    inc = np.zeros((n_states, m))
    inc[heads, np.arange(m)] += 1.0
    inc[tails, np.arange(m)] -= 1.0
    indeg = np.zeros((n_states, m))
    indeg[heads, np.arange(m)] = 1.0
    return [
        LinearConstraint(csr_array(inc), 0.0, 0.0),  # B z = 0
        LinearConstraint(csr_array(indeg), -np.inf, 1.0),  # in-degree <= 1
        LinearConstraint(np.ones((1, m)), 2.0, np.inf),  # 1^T z >= 2
    ]


def _bound_constraint(A, lo, hi, m: int, what: str) -> LinearConstraint:
    """``lo <= A z <= hi``, checked, each row scaled to bounds of +-1."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    if A.shape[1] != m:
        raise BilpError(f"{what}: constraint matrix must have {m} columns, got {A.shape}")
    if not np.all(np.isfinite(A)):
        raise BilpError(f"{what}: constraint matrix holds NaN or infinite values")
    lo = np.full(len(A), -np.inf) if lo is None else np.asarray(lo, dtype=float)
    hi = np.full(len(A), np.inf) if hi is None else np.asarray(hi, dtype=float)
    if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
        raise BilpError(f"{what}: constraint bounds {lo.tolist()}..{hi.tolist()} are invalid")
    # Scale each row to bounds of +-1: over the ten default problems on the reference HiGHS
    # then takes 1.7x less time in all (5x less on the slowest one).
    scale = np.maximum(
        np.abs(np.where(np.isfinite(lo), lo, 0)), np.abs(np.where(np.isfinite(hi), hi, 0))
    )
    scale = np.where(scale > 0, scale, np.maximum(np.abs(A).max(axis=1), 1e-12))
    return LinearConstraint(A / scale[:, None], lo / scale, hi / scale)


def _solve(c, cons, upper, time_limit: float, what: str, n_cuts: int) -> np.ndarray:
    """One binary solve of ``min c^T z`` under ``cons`` (``0 <= z <= upper``); its ``z``, or a
    :class:`BilpError` saying why there is none."""
    m = len(c)
    res = milp(
        c,
        constraints=cons,
        integrality=np.ones(m),
        bounds=Bounds(np.zeros(m), upper),
        options={"time_limit": time_limit},
    )
    if res.status == 2:
        raise BilpError(
            f"{what}: no single cycle satisfies the bounds (infeasible"
            + (f" after {n_cuts} subtour cuts" if n_cuts else "")
            + "): loosen the tolerance or check the primitives"
        )
    if res.status == 3:
        raise BilpError(f"{what}: the problem is unbounded")
    if res.status != 0 or res.x is None:
        raise BilpError(f"{what}: the solver stopped without a proven optimum: {res.message}")
    return res.x
