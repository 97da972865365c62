"""The gait lattice search: the paper's greedy rotate-then-translate search, then a complete
best-first fallback over the same lattice.

Paper, Sec. "Trajectory Synthesis". From an expansion pose ``g_expand`` the rotation gait R
runs ``n_R = 1 .. N_R`` periods, ``N_R`` the largest integer with
``|xi^R_omega| * Q_R * N_R < pi/2``; here ``n_R = 0`` (no rotation) is a candidate as well
unless ``allow_no_rotation`` is off. From each ``g^R_{n_R}`` every translation gait ``T_i``
runs ``n_T = 1 .. N_T`` periods. The candidate end poses are

    g(n_R, i, n_T) = g_expand * g^R_{n_R} * g^{T_i}_{n_T},  g^X_n = exp(xi^X * n * Q_X),

with the exact SE(2) exponential. The end points and sub-sampled points along both segments
(``samples`` per gait cycle) are tested against the occupied cells; among the collision-free
ends the one with the least cost-to-go ``C_go`` is the next expansion pose, until the
selected pose lies within ``delta_goal`` of ``x_goal``.

The greedy search stops making progress when no candidate lowers C_go (a dead end, or the
start of a cycle). Then a best-first search over the same lattice, ordered by C_go with a
closed set on the pose discretised to ``closed_cell`` metres and ``theta_bins`` headings,
finds a plan whenever the discretised lattice admits one (:mod:`agents.planner.best_first`).

Every candidate's sample points relative to ``g_expand`` are the same at every expansion,
so they are computed once per gait library (:class:`Primitives`) and only transformed, one
expansion at a time (:mod:`agents.planner.expansion`).

Risk mode (``mode = "risk"``, the paper's future work): each candidate also carries its pose
uncertainty, propagated from the measured pose's covariance ``P_0`` along the rotation and
translation with every gait's per-cycle covariance (:mod:`agents.planner.uncertainty`). A
sample is free when, besides its cell, the circle around its position ellipse at confidence
``1 - risk`` (radius ``k sigma_max``, ``k^2 = -2 ln risk``) clears the occupied cells: its
distance beyond the occupied boundary is at least that radius. Each expansion starts again
from ``P_0``: every rotate-then-translate step is run from a measured pose, which the
supervisor checks with the same test before it sends the step (it re-plans when the test
fails). With ``P_0 = 0`` and zero gait covariances every radius is 0 and the search is the
paper's, exactly.

Across surfaces (issue 22): :class:`SurfacePrimitives` holds one :class:`Primitives` per
surface of the map, and every expansion uses the table of the surface of the cell where its
step starts (``g_expand``'s), so each rotate-then-translate step is predicted, mean and
covariance, with that surface's library even where it runs onto another surface (the
supervisor measures the pose, and re-plans, long before such a step is over). Gaits are
matched by name across surfaces (R, T1..TN); besides its own, a surface's table holds the
other surfaces' translation gaits that its library has a model of (role ``other``, lent by
:mod:`agents.planner.cross_surface`, so a step need not turn at every boundary); a gait
with no model on a surface offers no candidate there. Each step of the plan names
its surface (``GaitPlan.surfaces``); consecutive steps of one gait merge only on one surface.
A step predicted with its start's (fast) surface may run over a slow patch, which C_go at
its end does not see: across surfaces the candidates are ranked by C_go plus the time their
path loses on cells slower than their start's (:func:`agents.planner.expansion._excess`);
the greedy search takes the least of those that lower C_go. With one surface that is C_go.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from agents.planner import uncertainty
from agents.planner.best_first import best_first
from agents.planner.costmap import CostMap
from agents.planner.expansion import Chance, Expansion, SearchGrid, expand
from agents.planner.plan import GaitPlan, merge_surface_steps, predict
from common import se2
from common.gaits import GaitLibrary
from common.messages import PlanStatus

__all__ = ["LatticeOptions", "Primitives", "SurfacePrimitives", "rotation_limit", "search", "MODES"]

MODES = ("paper", "risk")


@dataclass
class LatticeOptions:
    """Search parameters (the ``[planner]`` configuration section supplies most)."""

    allow_no_rotation: bool = True  # n_R = 0 is a candidate (on by default; the paper starts at 1)
    max_translation_cycles: int = 12  # N_T
    samples: int = 4  # collision sub-samples per gait cycle, along both segments
    max_expansions: int = 20000  # expansion budget of each search (greedy, best-first)
    closed_cell: float = 0.01  # m, closed-set discretisation of position (best-first)
    theta_bins: int = 32  # closed-set discretisation of heading (best-first)
    record: bool = False  # keep every expansion's candidates for drawing
    mode: str = "paper"  # "paper" | "risk" (chance-constrained samples, see module doc)
    risk: float = 0.01  # risk mode: share of the position distribution outside the ellipse

    def validate(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"planner mode must be one of {MODES}, got {self.mode!r}")
        uncertainty.ellipse_scale(self.risk)  # raises naming planner risk
        if self.max_translation_cycles < 1:
            raise ValueError(
                f"planner max_translation_cycles (N_T) must be >= 1, got "
                f"{self.max_translation_cycles}"
            )
        if self.samples < 1:
            raise ValueError(f"planner collision_samples must be >= 1, got {self.samples}")
        if self.max_expansions < 1:
            raise ValueError(f"planner max_expansions must be >= 1, got {self.max_expansions}")
        if not self.closed_cell > 0 or self.theta_bins < 1:
            raise ValueError("planner closed_cell must be > 0 and theta_bins >= 1")


def rotation_limit(library: GaitLibrary) -> int:
    """N_R: the largest n with |xi^R_omega| * Q_R * n < pi/2 (at least 1)."""
    r = library.rotation
    per_cycle = abs(float(r.twist[2])) * r.period
    if per_cycle <= 1e-9:
        raise ValueError(f"rotation gait {r.name!r} does not rotate (dtheta = {r.mean[2]})")
    n = math.ceil((math.pi / 2) / per_cycle) - 1
    return max(1, n)


class Primitives:
    """Sample points and end poses of every candidate, relative to ``g_expand``.

    ``n_r``: the rotation counts (0..N_R or 1..N_R). For rotation index a, gait index i and
    sub-sample k (k = 1 .. N_T * samples, every ``samples``-th an end of a cycle):
    ``trans[a, i, k-1]`` is the pose ``g^R_{n_R} * exp(xi^Ti * (k / samples) * Q_Ti)``;
    ``rot[a]`` the sub-sampled points of the rotation segment (padded with its end).
    """

    def __init__(self, library: GaitLibrary, options: LatticeOptions, surface: str = ""):
        options.validate()
        self.library = library
        self.options = options
        self.surface = surface  # the surface the library is of ("": one library, unnamed)
        self.rotation = library.rotation
        self.translations = library.translations
        self.n_max = rotation_limit(library)
        start = 0 if options.allow_no_rotation else 1
        self.n_r = np.arange(start, self.n_max + 1)
        k = options.samples
        nt = options.max_translation_cycles
        r = self.rotation
        # Rotation segment: points at s = 1/k .. n_R cycles; padded with the end pose.
        s_rot = np.arange(1, self.n_max * k + 1) / k  # cycles
        rot_all = se2.exp(np.outer(s_rot * r.period, r.twist))  # (n_max*k, 3)
        self.rot_end = np.array(
            [se2.exp(r.twist * (n * r.period)) if n else np.zeros(3) for n in self.n_r]
        )
        rot = np.zeros((len(self.n_r), max(1, self.n_max * k), 2))
        for a, n in enumerate(self.n_r):
            m = n * k
            if m:
                rot[a, :m] = rot_all[:m, :2]
                rot[a, m:] = rot_all[m - 1, :2]
        self.rot = rot
        # Translation segments from each rotation end.
        s_tr = np.arange(1, nt * k + 1) / k
        trans = np.zeros((len(self.n_r), len(self.translations), nt * k, 3))
        for i, t in enumerate(self.translations):
            rel = se2.exp(np.outer(s_tr * t.period, t.twist))  # (nt*k, 3)
            for a in range(len(self.n_r)):
                trans[a, i] = se2.compose(self.rot_end[a], rel)
        self.trans = trans
        # Every sample point, rotation segments then translation segments, as two flat
        # arrays: an expansion transforms and looks them up in one go.
        self.points_x = np.concatenate([rot[..., 0].ravel(), trans[..., 0].ravel()])
        self.points_y = np.concatenate([rot[..., 1].ravel(), trans[..., 1].ravel()])
        self.n_rot_points = rot[..., 0].size
        # Distance between consecutive translation samples (the first from the rotation's
        # end): what a sample's path costs, for the excess time on slower surfaces.
        prev = np.concatenate(
            [np.broadcast_to(self.rot_end[:, None, None, :2], trans.shape[:2] + (1, 2)),
             trans[..., :-1, :2]],
            axis=2,
        )  # fmt: skip
        self.trans_ds = np.hypot(*(trans[..., :2] - prev).transpose(3, 0, 1, 2))
        # How far from g_expand any translation sample lies (m): beyond it no sample reads
        # a cell (the excess time's shortcut, agents.planner.expansion._excess).
        self.trans_reach = float(np.hypot(trans[..., 0], trans[..., 1]).max())
        self.end_index = np.arange(1, nt + 1) * k - 1  # sub-sample index of each cycle end
        # Each candidate's end among all the sample points (rotation points first), and its
        # heading change: an expansion reads its ends straight from the transformed points.
        self.cand_shape = trans.shape[:2] + (nt,)
        tpos = np.arange(trans[..., 0].size).reshape(trans.shape[:3])[..., self.end_index]
        self.end_points = (self.n_rot_points + tpos).ravel()
        self.end_theta = np.ascontiguousarray(trans[..., self.end_index, 2])
        # How far from g_expand any candidate's end lies (m): best-first's goal test
        # reads no end of an expansion further than this and the radius from the goal.
        ends_xy = trans[..., self.end_index, :2]
        self.end_reach = float(np.hypot(ends_xy[..., 0], ends_xy[..., 1]).max())
        self.n_t = np.arange(1, nt + 1)
        self.scale = uncertainty.ellipse_scale(options.risk)
        self._tables = None  # risk mode: (A, Q) of every sample, built on first use
        self._extents: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def _uncertainty_tables(self):
        """For every rotation and translation sample: ``A = Ad(rel^-1)`` and the covariance
        ``Q`` the motion from ``g_expand`` adds, so that ``P = A P_0 A^T + Q`` there."""
        k = self.options.samples
        nt = self.options.max_translation_cycles
        r = self.rotation
        s_rot = np.arange(1, max(1, self.n_max * k) + 1) / k
        rot_rel, rot_q = uncertainty.along_gait(r, s_rot)
        na = len(self.n_r)
        m = rot_rel.shape[0]
        rot_a = np.zeros((na, m, 3, 3))
        rq = np.zeros((na, m, 3, 3))
        end_q = np.zeros((na, 3, 3))  # Q at each rotation's end
        for a, n in enumerate(self.n_r):
            cut = max(n * k, 1)
            idx = np.minimum(np.arange(m), cut - 1)
            if n:
                rot_a[a] = uncertainty.adjoint(se2.inverse(rot_rel[idx]))
                rq[a] = rot_q[idx]
                end_q[a] = rot_q[cut - 1]
            else:
                rot_a[a] = np.eye(3)
        s_tr = np.arange(1, nt * k + 1) / k
        tr_a = np.zeros(self.trans.shape[:3] + (3, 3))
        tq = np.zeros(self.trans.shape[:3] + (3, 3))
        for i, t in enumerate(self.translations):
            rel, q = uncertainty.along_gait(t, s_tr)
            for a in range(na):
                tr_a[a, i] = uncertainty.adjoint(se2.inverse(self.trans[a, i]))
                tq[a, i] = uncertainty.propagate(end_q[a], rel, q)
        return rot_a, rq, tr_a, tq

    def covariances(self, p0) -> tuple[np.ndarray, np.ndarray]:
        """P at every rotation sample (A, n_max*k, 3, 3) and translation sample
        (A, d, N_T*k, 3, 3) of a candidate started with covariance ``p0``."""
        if self._tables is None:
            self._tables = self._uncertainty_tables()
        rot_a, rq, tr_a, tq = self._tables
        p0 = np.asarray(p0, dtype=float)
        rot = rot_a @ p0 @ np.swapaxes(rot_a, -1, -2) + rq
        tr = tr_a @ p0 @ np.swapaxes(tr_a, -1, -2) + tq
        return rot, tr

    def extents(self, p0) -> tuple[np.ndarray, np.ndarray]:
        """Radius (m) of the circle around each sample's position ellipse at confidence
        ``1 - risk``, for candidates started with covariance ``p0`` (cached per ``p0``)."""
        key = np.asarray(p0, dtype=float).tobytes()
        hit = self._extents.get(key)
        if hit is None:
            rot, tr = self.covariances(p0)
            hit = (
                self.scale * uncertainty.largest_position_std(rot),
                self.scale * uncertainty.largest_position_std(tr),
            )
            self._extents[key] = hit
        return hit

    def at(self, x: float, y: float) -> Primitives:
        """The table for a step from ``(x, y)``: this one (one surface everywhere)."""
        return self

    def library_for(self, surface: str) -> GaitLibrary:
        """The library of ``surface``'s steps: this table's (one surface everywhere)."""
        return self.library

    def actions(self, a: int, i: int, j: int) -> list[tuple[str, int]]:
        """The gait steps of candidate (rotation index a, translation i, n_T index j)."""
        steps = []
        if self.n_r[a]:
            steps.append((self.rotation.name, int(self.n_r[a])))
        steps.append((self.translations[i].name, int(self.n_t[j])))
        return steps


class SurfacePrimitives:
    """One :class:`Primitives` per surface of a map of several: ``at(x, y)`` is the table
    of the surface under ``(x, y)`` (``names[index[row, col]]`` on the cost map's grid)."""

    def __init__(self, tables: dict[str, Primitives], smap, costmap: CostMap):
        self.tables = tables
        self.names = smap.names
        self.index = smap.index
        self._by_index = [tables.get(n) for n in smap.names]
        first = tables[smap.names[smap.present[0]]]
        self.options = first.options
        self.scale = first.scale
        self.surface = first.surface
        self._floor = self._by_index[0] or first
        self._cm = costmap
        self._ox, self._oy, self._res = costmap.origin_x, costmap.origin_y, costmap.resolution
        self._h, self._w = self.index.shape
        # the index as bytes when it fits: one step's lookup without a NumPy scalar
        small = len(self._by_index) < 256
        self._flat = self.index.astype(np.uint8).tobytes() if small else self.index.ravel()

    def at(self, x: float, y: float) -> Primitives:
        # in Python's floats (a pose's NumPy scalars cost ~3x as much a step): the same
        # doubles, the same cell
        col = math.floor((float(x) - self._ox) / self._res)
        row = math.floor((float(y) - self._oy) / self._res)
        if 0 <= row < self._h and 0 <= col < self._w:
            return self._by_index[self._flat[row * self._w + col]]
        return self._floor

    def library_for(self, surface: str) -> GaitLibrary:
        return self.tables[surface].library


def _within(g, goal, radius) -> bool:
    return math.hypot(g[0] - goal[0], g[1] - goal[1]) <= radius


def _no_plan(base: dict, code: str, sentence: str, expansions: int = 0, **kw) -> GaitPlan:
    return GaitPlan(
        status=PlanStatus.NO_PLAN,
        no_plan_reason=f"{code}: {sentence}",
        expansions=expansions,
        predicted=np.asarray([base["start"]], dtype=float),
        **base,
        **kw,
    )


def search(
    start,
    goal,
    radius: float,
    costmap: CostMap,
    cgo: np.ndarray,
    prim: Primitives,
    reason: str = "initial",
    start_cov=None,
    slowness: np.ndarray | None = None,
) -> GaitPlan:
    """Plan from pose ``start`` to position ``goal`` (within ``radius``) on ``costmap`` with
    cost-to-go ``cgo``. Returns a :class:`GaitPlan` (``status`` ``ok`` or ``no_plan``).
    ``slowness``: per cell ``v_max / v_s`` of a floor of several surfaces (None: one).

    ``start_cov``: the measured pose's 3x3 covariance (body frame; zero when None). Risk mode
    tests the samples with it; either mode returns the plan's predicted covariances."""
    t0 = time.perf_counter()
    opts = prim.options
    start = np.array([float(start[0]), float(start[1]), se2.wrap(float(start[2]))])
    goal = (float(goal[0]), float(goal[1]))
    base = {
        "start": tuple(float(v) for v in start),
        "goal": goal,
        "goal_radius": float(radius),
        "reason": reason,
    }

    def finish(plan: GaitPlan) -> GaitPlan:
        plan.planning_time = time.perf_counter() - t0
        return plan

    refused = _refusal(start, goal, costmap, cgo, base)
    if refused is not None:
        return finish(refused)
    threshold = _sample_threshold(start, costmap)
    p0 = np.zeros((3, 3)) if start_cov is None else np.asarray(start_cov, dtype=float)
    if p0.shape != (3, 3) or not np.all(np.isfinite(p0)):
        raise ValueError(f"start covariance must be a finite 3x3 matrix, got {start_cov!r}")
    chance = _Chances(start, p0, costmap) if opts.mode == "risk" else None
    if _within(start, goal, radius):
        return finish(
            GaitPlan(
                status=PlanStatus.OK,
                predicted=np.asarray([start]),
                covariance_of=lambda: p0[None],
                **base,
            )
        )

    explored: list[Expansion] = []
    # 1) The paper's greedy search.
    grid = SearchGrid(costmap, cgo, threshold, opts.mode == "risk", slowness)
    steps, expansions, reached, chain = _greedy(
        start, goal, radius, costmap, cgo, prim, grid, chance, explored
    )
    search_kind = "greedy"
    if not reached:
        # 2) Complete best-first search over the same lattice from the start.
        search_kind = "best_first"
        found, count = best_first(
            start, goal, radius, costmap, prim, grid, opts.record, explored, chain, chance
        )
        expansions += count
        if found is None:
            limit = count >= opts.max_expansions
            return finish(
                _no_plan(
                    base,
                    "lattice_exhausted",
                    (
                        f"the expansion limit ({opts.max_expansions}) was reached"
                        if limit
                        else "every collision-free pose the gait lattice reaches was expanded"
                    )
                    + " without coming within the goal radius",
                    expansions=expansions,
                    explored=explored,
                    search=search_kind,
                )
            )
        steps = found
    return finish(_plan(start, steps, p0, prim, expansions, search_kind, explored, base))


def _refusal(start, goal, costmap: CostMap, cgo: np.ndarray, base: dict) -> GaitPlan | None:
    """The no-plan for a start in an obstacle, a goal in the occupied margin, or a start no
    path of free cells joins to the goal; None when the search can start."""
    if bool(costmap.obstacle_at(start[0], start[1])):
        return _no_plan(
            base,
            "start_in_collision",
            f"the start ({start[0]:.3f}, {start[1]:.3f}) is inside an obstacle or off the floor",
        )
    if bool(costmap.occupied_at(goal[0], goal[1])):
        return _no_plan(
            base,
            "goal_in_obstacle",
            f"the goal ({goal[0]:.3f}, {goal[1]:.3f}) is within {costmap.clearance * 1000:.0f}"
            " mm of an obstacle (occupied cost-map cell) or off the floor",
        )
    if float(costmap.cost_at(start[0], start[1])) <= costmap.threshold:
        r, c = costmap.cell_of(start[0], start[1])
        if not math.isfinite(cgo[int(r), int(c)]):
            return _no_plan(
                base,
                "goal_unreachable",
                "no path of free cells joins the start to the goal (cost-to-go is "
                "infinite at the start)",
            )
    return None


def _sample_threshold(start, costmap: CostMap) -> float:
    """The cost above which a sample is blocked: the cost map's threshold, or for a start
    in the occupied margin (drifted close to an obstacle, not into it) the start's own cost,
    so that the robot can move away but not closer. The cost is sampled per cell, so a path
    that truly moves away can still cross a cell one diagonal closer by the grid's
    reckoning: that much (one cell's worth of C) is allowed."""
    start_cost = float(costmap.cost_at(start[0], start[1]))
    threshold = costmap.threshold
    if start_cost > threshold:
        one_cell = math.exp(math.sqrt(2.0) * costmap.resolution / costmap.decay_length)
        threshold = start_cost * one_cell
    return threshold


class _Chances:
    """Risk mode's sample test for candidates started with covariance ``p0``, per table
    (each surface's gaits spread differently): ``chances(prim)`` (built on first use)."""

    def __init__(self, start, p0: np.ndarray, costmap: CostMap):
        self.p0 = p0
        self.costmap = costmap
        self.start = start
        self._made: dict[int, Chance] = {}

    def __call__(self, prim: Primitives) -> Chance:
        hit = self._made.get(id(prim))
        if hit is None:
            hit = self._made[id(prim)] = self._chance(prim)
        return hit

    def _chance(self, prim: Primitives) -> Chance:
        costmap, start, p0 = self.costmap, self.start, self.p0
        rot_ext, tr_ext = prim.extents(p0)
        margin = costmap.margin()
        # A start already closer than its own ellipse allows may still leave: samples may
        # not have less slack than the start has (less one cell's worth), as for the cost.
        slack0 = float(costmap.margin_at(start[0], start[1])) - prim.scale * float(
            uncertainty.largest_position_std(p0)
        )
        slack_min = min(0.0, slack0 - math.sqrt(2.0) * costmap.resolution)
        return Chance(rot_ext, tr_ext, margin, slack_min)


def _greedy(start, goal, radius, costmap, cgo, prim, grid, chance, explored):
    """The paper's greedy search: from each expansion pose the collision-free candidate of
    least C_go is the next, until one lies within ``radius`` (``delta_goal``) of the goal,
    or none lowers C_go. Returns (gait steps per expansion, expansions, reached, chain):
    the steps as (surface, [(gait, cycles)]) per expansion; ``chain`` is [expansion, action
    taken from it] for the best-first fallback."""
    opts = prim.options
    record = opts.record
    steps: list[tuple[str, list[tuple[str, int]]]] = []  # (surface, gait steps) per expansion
    g = start
    r, c = costmap.cell_of(g[0], g[1])
    current = float(cgo[int(r), int(c)]) if costmap.inside(r, c) else math.inf
    expansions = 0
    reached = False
    chain: list[list] = []  # [expansion, action taken from it], handed to the fallback
    while expansions < opts.max_expansions:
        here = prim.at(g[0], g[1])  # the table of the surface where this step starts
        e = expand(g, here, grid, record, None if chance is None else chance(here))
        expansions += 1
        chain.append([e, None])
        if record:
            explored.append(e)
        # No excess anywhere (score is C_go): the first least C_go, as with one surface, is
        # the ranked argmin below too when it lowers C_go, and no candidate does otherwise.
        if e.score is None or e.score is e.cgo:
            flat = int(np.argmin(e.cgo))
            best = float(e.cgo.flat[flat])
            if not math.isfinite(best) or best >= current - 1e-12:
                break  # dead end, or no progress (a cycle would follow)
        else:  # across surfaces: of the candidates that lower C_go, the least score
            flat = _least_lowering(e, current - 1e-12)
            if flat < 0:
                break
            best = float(e.cgo.flat[flat])
        a, i, j = (int(v) for v in np.unravel_index(flat, e.cgo.shape))
        chain[-1][1] = (a, i, j)
        steps.append((here.surface, here.actions(a, i, j)))
        g = e.ends[a, i, j]
        current = best
        if _within(g, goal, radius):
            reached = True
            break
    return steps, expansions, reached, chain


def _least_lowering(e: Expansion, below: float) -> int:
    """The flat index of the first least score among the candidates whose C_go is below
    ``below`` (-1 when none has a finite score). Usually the least score of all is below it:
    a score is never under its C_go (the excess is >= 0), so that candidate lowers C_go,
    and every other one that does scores no less, none before it equally (it is the first
    least): the same index without ranking the others."""
    score = e.score.reshape(-1)
    flat = int(score.argmin())
    if score[flat] < below:  # False for NaN: argmin finds a NaN first
        return flat
    ranked = np.where(e.cgo.reshape(-1) < below, score, np.inf)
    flat = int(ranked.argmin())
    return flat if math.isfinite(float(ranked[flat])) else -1


def _plan(start, groups, p0, prim, expansions, search_kind, explored, base):
    """The ``ok`` plan of the gait steps found ((surface, steps) per expansion)."""
    opts = prim.options
    # Where each expansion's step starts (cycles into the plan): risk mode assumed a
    # measured pose there.
    starts = np.cumsum([0] + [sum(n for _, n in group) for _, group in groups])[:-1]
    steps, surfaces = merge_surface_steps(
        [(g, n, surface) for surface, group in groups for g, n in group]
    )
    libs = [prim.library_for(s) for s in surfaces]
    p0 = p0.copy()  # the covariance is computed on first use: from this start's
    return GaitPlan(
        status=PlanStatus.OK,
        steps=steps,
        surfaces=surfaces if any(surfaces) else [],
        predicted=predict(start, steps, libs),
        covariance_of=lambda: uncertainty.predict_covariance(p0, steps, libs),
        mode=opts.mode,
        step_starts=[int(v) for v in starts],
        cost=float(sum(n * lib[gname].period for (gname, n), lib in zip(steps, libs, strict=True))),
        expansions=expansions,
        search=search_kind,
        explored=explored,
        **base,
    )
