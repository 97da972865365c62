"""Euler circuits of the complete state digraph (Hierholzer's algorithm).

Paper, Sec. "Gait Synthesis": the motion primitives are the m = N_s(N_s - 1) directed edges
e = (i -> j) of the complete digraph on the N_s = 2^N robot states (240 on the paper's 16,
56 on the three-limb robot's 8); an Euler tour traverses every edge exactly once, so one
tour measures every primitive once. Every vertex of the complete digraph has in-degree =
out-degree = N_s - 1, so a circuit exists from any start.
"""

from __future__ import annotations

import random

from common.primitives import N_STATES

__all__ = ["euler_circuit", "tours", "is_euler_circuit", "tour_edges"]


def euler_circuit(seed: int | None = None, n_states: int = N_STATES) -> list[int]:
    """An Euler circuit of the complete digraph on states 1..``n_states`` (no self-loops):
    ``n*(n-1) + 1`` states, first == last. Hierholzer's algorithm, with the start state and
    every vertex's edge order drawn from ``random.Random(seed)``."""
    if n_states < 2:
        raise ValueError(f"an Euler tour needs at least 2 states, got {n_states}")
    rng = random.Random(seed)
    out = {i: [j for j in range(1, n_states + 1) if j != i] for i in range(1, n_states + 1)}
    for edges in out.values():
        rng.shuffle(edges)  # the edges still to traverse, taken from the end
    start = rng.randint(1, n_states)
    stack, circuit = [start], []
    while stack:
        v = stack[-1]
        if out[v]:
            stack.append(out[v].pop())
        else:
            circuit.append(stack.pop())
    circuit.reverse()
    return circuit


def tours(repeats: int = 5, seed: int = 0, n_states: int = N_STATES) -> list[list[int]]:
    """``repeats`` circuits (the paper runs five), circuit r seeded by ``(seed, r)``."""
    if repeats < 1:
        raise ValueError(f"--repeats must be at least 1, got {repeats}")
    return [euler_circuit(seed * 1000 + r, n_states) for r in range(repeats)]


def tour_edges(states) -> list[tuple[int, int]]:
    """The edges ``(s_k, s_k+1)`` a state sequence traverses, in order."""
    s = list(states)
    return list(zip(s, s[1:], strict=False))


def is_euler_circuit(states, n_states: int = N_STATES) -> bool:
    """True when ``states`` is closed and traverses every edge of the complete digraph on
    1..``n_states`` exactly once."""
    s = list(states)
    if len(s) != n_states * (n_states - 1) + 1 or s[0] != s[-1]:
        return False
    edges = tour_edges(s)
    want = {(i, j) for i in range(1, n_states + 1) for j in range(1, n_states + 1) if i != j}
    return len(set(edges)) == len(edges) and set(edges) == want
