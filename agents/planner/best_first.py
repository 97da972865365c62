"""The complete fallback of the lattice search: best-first over the same gait lattice.

When the paper's greedy search stops making progress (no candidate lowers ``C_go``: a dead
end, or the start of a cycle), :func:`best_first` orders the lattice's poses by ``C_go``
with a closed set on the pose discretised to ``closed_cell`` metres and ``theta_bins``
headings, and so finds a plan whenever the discretised lattice admits one. The plan is
read back from the search tree as one list of gait steps per expansion.
"""

from __future__ import annotations

import heapq
import math
from typing import TYPE_CHECKING

import numpy as np

from agents.planner.costmap import CostMap
from agents.planner.expansion import Expansion, expand

if TYPE_CHECKING:
    from agents.planner.lattice import Primitives

__all__ = ["best_first"]


def best_first(start, goal, radius, costmap, prim, grid, record, explored, chain, chance):
    """Best-first over the lattice by C_go; returns (steps | None, expansions). ``grid``:
    the search's blocked cells and C_go (:class:`agents.planner.expansion.SearchGrid`).

    The closed set is a flat boolean table over the discretised pose (``closed_cell`` m,
    ``theta_bins`` headings): a pose whose bin was already expanded is not expanded again.
    Successors enter the open list lazily: only each expansion's next-best candidate sits
    in the heap (found by an argmin when the one before it is popped, not by a sort), so
    the heap grows by O(1) per pop. A candidate
    whose bin is closed when it comes out is dropped, so of the candidates of one expansion
    that share a bin only the lowest-C_go one can be expanded (the one that comes out first
    closes the bin). A candidate's bin is computed when it is popped: of the ~200-400
    candidates of an expansion about one is ever popped on the shipped worlds (issue 25:
    computing every bin, and keeping the lowest per bin, was most of a best-first
    expansion's time). The search ends at the first generated pose within
    ``radius`` of the goal.

    ``chain`` holds the greedy search's expansions (and the action it took from each): they
    become the first closed nodes, so the fallback starts where the greedy search left off
    (still from the start: every successor of those nodes is in the open list).
    """
    opts = prim.options
    budget = opts.max_expansions
    closed = _ClosedSet(costmap, opts.closed_cell, opts.theta_bins)
    tree = _Tree(start)
    frontier = _OpenList()

    def grow(n: int, e: Expansion | None = None):
        if e is None:
            g = tree.poses[n]
            here = prim.at(g[0], g[1])  # the table of the surface where the step starts
            e = expand(g, here, grid, record, None if chance is None else chance(here))
            if record:
                explored.append(e)
        tree.tables[n] = e.prim
        return _successors(e, n, goal, radius, tree, closed, frontier)

    closed.close(start)
    found = None
    count = 0
    n = 0
    for e, act in chain:  # the greedy path's nodes, already expanded
        found = grow(n, e)
        if found is not None or act is None:
            break
        end = e.ends[act]
        closed.close(end)
        n = tree.add(end, n, int(np.ravel_multi_index(act, e.valid.shape)))
    if not chain:
        found = grow(0)
        count = 1
    # The open list is popped here, not in a method: most pops find their bin closed
    # already (about 70 per expansion on a long search), and a call for each costs ~15%.
    heap, succ, closed_table, key_of = frontier.heap, frontier.succ, closed.table, closed.key_of
    while found is None and heap and count < budget:
        _, x, r = heapq.heappop(heap)
        rest, order, ends, act, parent = succ[x]
        if order is None:  # r is the candidate itself; the next is the least left
            c = r
            rest[c] = math.inf
            nxt = int(rest.argmin())
            if rest[nxt] < math.inf:  # every value is finite: inf is a popped one
                heapq.heappush(heap, (float(rest[nxt]), x, nxt))
        else:  # a list with an infinite value: sorted once, r its rank
            if r + 1 < len(order):
                heapq.heappush(heap, (float(rest[order[r + 1]]), x, r + 1))
            c = order[r]
        end = ends[act[c]]
        k = key_of(*end.tolist())  # Python's floats, as float() of each
        if closed_table[k]:
            continue
        closed_table[k] = True
        n = tree.add(end, parent, int(act[c]))
        found = grow(n)
        count += 1
    if found is None:
        return None, count
    return tree.steps_to(found), count


class _ClosedSet:
    """A flat boolean table over the pose discretised to ``cell`` metres and ``bins``
    headings, over the cost map's extent (positions off it fall into its border bins)."""

    def __init__(self, costmap: CostMap, cell: float, bins: int):
        h, w = costmap.shape
        self.cell = cell
        self.bins = bins
        self.nx = int(math.ceil(w * costmap.resolution / cell)) + 1
        self.ny = int(math.ceil(h * costmap.resolution / cell)) + 1
        self.ox, self.oy = costmap.origin_x, costmap.origin_y
        self.table = np.zeros(self.nx * self.ny * bins, dtype=bool)

    def keys(self, x: np.ndarray, y: np.ndarray, t: np.ndarray) -> np.ndarray:
        """The table index of each pose (arrays x, y, theta)."""
        cell, bins, nx, ny = self.cell, self.bins, self.nx, self.ny
        # Clipped and combined in floats (integers, exact below 2**53), converted once:
        # the same indices as in integers, with half the calls.
        kx = np.floor((x - self.ox) / cell)
        np.maximum(kx, 0.0, out=kx)
        np.minimum(kx, nx - 1, out=kx)
        ky = np.floor((y - self.oy) / cell)
        np.maximum(ky, 0.0, out=ky)
        np.minimum(ky, ny - 1, out=ky)
        kb = np.mod(np.floor((t + math.pi) / (2 * math.pi) * bins), bins)
        kx *= ny
        kx += ky
        kx *= bins
        kx += kb
        return kx.astype(np.intp)

    def key_of(self, x: float, y: float, t: float) -> int:
        """:meth:`keys` of one pose, in Python's floats: the same operations, so the same
        index (a popped candidate's bin, one at a time: cheaper than a call of ``keys``)."""
        kx = min(max(math.floor((x - self.ox) / self.cell), 0), self.nx - 1)
        ky = min(max(math.floor((y - self.oy) / self.cell), 0), self.ny - 1)
        kb = math.floor((t + math.pi) / (2 * math.pi) * self.bins) % self.bins
        return (kx * self.ny + ky) * self.bins + kb

    def close(self, pose) -> None:
        # key_of, not keys: the same index without a dozen NumPy calls on one element
        # (~19 us a pose; the start and every greedy node handed over are closed so)
        self.table[self.key_of(float(pose[0]), float(pose[1]), float(pose[2]))] = True


class _Tree:
    """The search tree. Nodes: pose, parent index and the lattice action (a, i, j) that
    reached it; node 0 is the start. ``tables[n]``: the lattice table node n was expanded
    with (its surface's), which names the actions of its children."""

    def __init__(self, start):
        self.poses = [start]
        self.parents = [-1]
        # the candidate's flat index into its parent's (A, d, N_T) table
        self.acts: list[int | None] = [None]
        self.tables: dict[int, Primitives] = {}

    def add(self, pose, parent: int, act) -> int:
        self.poses.append(pose)
        self.parents.append(parent)
        self.acts.append(act)
        return len(self.poses) - 1

    def steps_to(self, n: int) -> list[tuple[str, list[tuple[str, int]]]]:
        """The gait steps from the start to node ``n``: (surface, steps) per expansion."""
        out: list[tuple[str, list[tuple[str, int]]]] = []
        while n > 0:
            table = self.tables[self.parents[n]]
            _, d, nt = table.cand_shape
            a, ij = divmod(self.acts[n], d * nt)  # np.unravel_index's, in Python's ints
            out = [(table.surface, table.actions(a, *divmod(ij, nt)))] + out
            n = self.parents[n]
        return out


class _OpenList:
    """The open list, filled lazily: per expansion its successors' values, and in the heap
    only the next-best one of each, in C_go order (popped by :func:`best_first` itself)."""

    def __init__(self):
        # Successor lists: (values left, None or their stable order, the expansion's ends
        # (all candidates), the valid candidates' flat actions, parent node); value k is
        # candidate act[k], at ends[act[k]] (nothing is gathered that is never popped).
        # Heap entries (value, list, k or rank): one per list, so the third never decides.
        self.succ: list[tuple] = []
        self.heap: list[tuple[float, int, int]] = []

    def push(self, vals, order, ends, act, parent: int, first: int | None = None):
        """A list of successors: ``vals`` (owned: its popped entries become inf), and
        ``order`` None (the heap holds the candidate, the argmin, ``first`` when known) or
        its stable sort (the heap holds the rank, 0). ``act[k]``: candidate k's flat
        index in the expansion (a ``range`` when the list is all of them)."""
        self.succ.append((vals, order, ends, act, parent))
        if first is None:
            first = int(vals.argmin()) if order is None else 0
        head = vals[first] if order is None else vals[order[0]]
        heapq.heappush(self.heap, (float(head), len(self.succ) - 1, first))


def _successors(
    e: Expansion, n: int, goal, radius, tree: _Tree, closed: _ClosedSet, frontier: _OpenList
) -> int | None:
    """Node ``n``'s expansion ``e`` into the search: the node of its best candidate within
    ``radius`` of the goal when there is one; else its candidates enter the open list,
    sorted by value, their bins to be computed as they come out (and None)."""
    score = e.cgo if e.score is None else e.score
    ends = e.ends.reshape(-1, 3)
    if score is e.cgo or e.finite:
        # Every valid candidate's value is finite and every other's inf (C_go is inf where
        # not valid): the list is all of them, in their order, the invalid ones never
        # popped (an argmin finds inf only when nothing finite is left). The same order
        # as the valid ones alone, without finding and gathering them.
        vals = score.reshape(-1).copy()  # owned: popped entries become inf
        first = int(vals.argmin())
        if vals[first] == math.inf:
            return None  # no valid candidate
        flat = None
    else:
        flat = e.valid.ravel().nonzero()[0]  # np.flatnonzero without its wrapper
        if not len(flat):
            return None
        vals = score.reshape(-1)[flat]
    # No end is further from the pose than the table's end reach: a goal beyond it and
    # the radius (with room for rounding) has no candidate within the radius.
    gx, gy = float(e.pose[0]), float(e.pose[1])
    if math.hypot(gx - goal[0], gy - goal[1]) <= radius + e.prim.end_reach + 1e-6:
        valid = e.valid.ravel().nonzero()[0] if flat is None else flat
        mine = vals[valid] if flat is None else vals
        dist = np.hypot(ends[valid, 0] - goal[0], ends[valid, 1] - goal[1])
        inside = np.flatnonzero(dist <= radius)
        if len(inside):
            s = int(inside[np.argmin(mine[inside])])
            return tree.add(ends[valid[s]], n, int(valid[s]))
    if flat is None:
        frontier.push(vals, None, ends, range(len(vals)), n, first)
        return None
    # The list comes out by value, ties in the candidates' order (a stable sort's order):
    # the least left, the first of equals, is its argmin with the popped ones set to inf.
    # About one candidate of a list is ever popped, so an argmin per pop is cheaper than
    # a sort per list. A list with an infinite value (a surface of speed 0) is sorted.
    # (C_go of a valid candidate is finite; C_go + excess is unless a surface has speed 0)
    finite = vals.max() < math.inf
    order = None if finite else np.argsort(vals, kind="stable")
    frontier.push(vals, order, ends, flat, n)
    return None
