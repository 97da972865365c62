"""Learning from the published raw Euler-tour tracking (``euler_tours/euler_N.npz``).

These files have no state stamps: an n x 48 array at 30 frames/s per run (8 hub markers'
pixel x, y, z; the rotation and translation relative to the previous frame and to frame 1),
and a separate file of candidate state orders (arrays of shape (rows, 241)) with no record
of which row each run executed. So, per run:

1. Poses: the hub is the markers' centroid, its heading the tracked rotation relative to
   frame 1 (the only body frame these files define: the camera's axes at the run's first
   frame, carried along by the tracked rotation). Image axes (y down) become the world
   frame's y up: (x, y, theta) -> (x, -y, -theta), pixels -> metres by ``mm_per_px``.
2. State timing from the motion: the board changes state every 0.45 s (13.5 frames), so the
   slot boundaries are a regular grid ``b_k = t0 + k P``; P and t0 maximise the marker
   activity just after the boundaries against just before. Each slot gives its activity
   and its motion ``D_k = g(b_k)^-1 g(b_k+1)`` (rest before its transition to rest before
   the next one, in the body frame of the start state).
3. Alignment (dynamic programming) of the slots to a candidate order's 240 edges: a slot
   is idle (before or after the tour), the edge into the first state, the next edge
   (``match``), an extra slot held in the same state (``hold``), or a transition that
   skipped a state (``skip``: s_e -> s_e+2 in one slot, so edges e+1 and e+2 were never
   executed). Costs: activity that does not fit the slot's kind, a penalty per hold and
   skip, and the distance of a matched motion to the edge's template (the other runs'
   median). A skip or a hold thus costs only the edges it damaged (left out, reported as
   untrusted), not every edge after it, as a fixed time grid would.
4. Which order and row each run executed: the assignment of rows to runs under which the
   runs' edge motions agree best (correlation over edges), then refined by the alignment
   cost against each candidate given the other runs' templates.

Everything is returned in SI units and the world frame's conventions. Steps 3 and 4 work on
any number of states (a :class:`Candidate` knows its N_s: the three-limb robot's tours have
56 edges, :mod:`agents.gaits.marker_tours` builds their slots); a run whose file names its
row (``learn_raw(..., known=)``) is aligned to that row from its first state only.
"""

from __future__ import annotations

import functools
import itertools
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from agents.gaits.learn import LearnError, Trial
from common import se2
from common.primitives import edge_label, n_edges

__all__ = [
    "FPS",
    "STATE_TIME",
    "RawRun",
    "Candidate",
    "Alignment",
    "load_tracking",
    "load_state_orders",
    "run_from_tracking",
    "align",
    "learn_raw",
    "rotated",
]

FPS = 30.0
STATE_TIME = 0.45
# Alignment costs (activity costs are on a 0..1 scale per slot; motion costs per axis in
# units of the template spread, capped so that one bad sample cannot dominate).
# A skip must cost more than two matched edges at their worst, so that it is chosen only
# where it fixes the alignment of the edges after it, never to drop a poor sample.
W_ACTIVITY = 3.0
W_MOTION = 0.5
MOTION_CAP = 4.0  # per axis, (z-score)^2 cap
HOLD_COST = 8.0
SKIP_COST = 20.0
MISSING_COST = 20.0  # per tour edge never reached (the recording ends early)
UNTRUSTED_Z2 = 200.0  # a matched sample this far (sum of z^2) from its edge median: untrusted


@dataclass
class RawRun:
    """One tracking file cut into state slots: ``activity`` (K,) and ``motion`` (K, 3)
    (SI, world frame, body frame of the slot's start), ``start_frame`` (K,) the frame of
    each slot boundary, the grid's ``period`` (frames) and the run's ``source``."""

    source: str
    activity: np.ndarray
    motion: np.ndarray
    start_frame: np.ndarray
    period: float
    frames: int


@dataclass(frozen=True)
class Candidate:
    """A candidate state order: ``name`` (array name and row), ``states`` (m + 1: 241 for
    the paper's 16 states, 57 for the three-limb robot's 8) over ``n_states`` states."""

    name: str
    states: tuple[int, ...]
    n_states: int = 16

    @property
    def n_edges(self) -> int:
        """m = N_s (N_s - 1), the edges of the tour."""
        return n_edges(self.n_states)

    @functools.cached_property
    def labels(self) -> np.ndarray:
        """0-based edge labels of its m transitions, in order."""
        s, n = self.states, self.n_states
        return np.array([edge_label(a, b, n) - 1 for a, b in zip(s, s[1:], strict=False)])


@dataclass
class Alignment:
    """The slots' roles for one run against one candidate: ``slot_of_edge`` (240,) the
    slot that executed each edge (-1: none), ``trusted`` (240,) whether its sample is
    used, counts of ``holds``, ``skips`` and ``missing`` edges, the ``cost``, the first
    tour slot's frame ``start_frame`` and ``damaged`` (1-based tour positions)."""

    candidate: Candidate
    cost: float
    slot_of_edge: np.ndarray
    trusted: np.ndarray
    holds: int
    skips: int
    missing: int
    entry: bool
    start_frame: int
    damaged: list[int] = field(default_factory=list)
    held_after: list[int] = field(default_factory=list)  # tour positions held one more slot


# -- files ------------------------------------------------------------------------------------


def load_tracking(path: str | Path) -> np.ndarray:
    """The ``all_pt`` array (n x 48) of a raw tracking file, checked."""
    p = Path(path)
    try:
        with np.load(p) as data:
            if "all_pt" not in data.files:
                raise LearnError(f"{p}: no 'all_pt' array (has {data.files})")
            a = np.asarray(data["all_pt"], dtype=float)
    except (OSError, ValueError) as exc:
        raise LearnError(f"{p}: not a raw tracking .npz ({exc})") from None
    if a.ndim != 2 or a.shape[1] != 48:
        raise LearnError(f"{p}: 'all_pt' must be (frames, 48), got {a.shape}")
    if len(a) < 30 * FPS * STATE_TIME:
        raise LearnError(f"{p}: only {len(a)} frames, far too short for an Euler tour")
    if not np.isfinite(a[:, :24]).all():
        k = int(np.flatnonzero(~np.isfinite(a[:, :24]).all(axis=1))[0])
        raise LearnError(f"{p}: frame {k} has NaN or infinite marker coordinates")
    return a


def load_state_orders(path: str | Path, n_states: int = 16) -> list[Candidate]:
    """Every distinct row of every (rows, m + 1) array in a state-orders .npz (m = 240 for
    16 states, 56 for 8); a row found in several arrays is named by all of them
    (``state_order[0] = stateOrder[0]``)."""
    m = n_edges(n_states)
    p = Path(path)
    try:
        with np.load(p) as data:
            arrays = {k: np.asarray(data[k]) for k in data.files}
    except (OSError, ValueError) as exc:
        raise LearnError(f"{p}: not a state-orders .npz ({exc})") from None
    names: dict[tuple[int, ...], list[str]] = {}
    for k, arr in arrays.items():
        if arr.ndim != 2 or arr.shape[1] != m + 1:
            raise LearnError(
                f"{p}: array {k!r} must be (rows, {m + 1}) for {n_states} states (tours of "
                f"{m} edges), got {arr.shape}"
            )
        for r, row in enumerate(arr):
            states = tuple(int(v) for v in row)
            if any(not 1 <= v <= n_states for v in states):
                raise LearnError(f"{p}: {k}[{r}] holds a state outside 1..{n_states}")
            edges = set(zip(states, states[1:], strict=False))
            if len(edges) != m or any(a == b for a, b in edges):
                raise LearnError(f"{p}: {k}[{r}] is not an Euler tour (each edge once)")
            names.setdefault(states, []).append(f"{k}[{r}]")
    if not names:
        raise LearnError(f"{p}: no state orders in the file")
    return [Candidate(" = ".join(n), s, n_states) for s, n in names.items()]


# -- slots ------------------------------------------------------------------------------------


def _hub_poses(a: np.ndarray, mm_per_px: float) -> np.ndarray:
    """(n, 3) hub poses, world frame (y up), metres."""
    markers = a[:, :24].reshape(-1, 8, 3)[:, :, :2]
    c = markers.mean(axis=1) * (mm_per_px / 1000.0)
    rot = a[:, 36:45].reshape(-1, 3, 3).transpose(0, 2, 1)  # stored column-major
    theta = np.arctan2(rot[:, 1, 0], rot[:, 0, 0])
    theta[0] = 0.0  # frame 1 relative to itself (stored as zeros)
    return np.stack([c[:, 0], -c[:, 1], -theta], axis=1)


def _activity(a: np.ndarray) -> np.ndarray:
    """Per-frame marker speed (sum over the 8 markers, pixels per frame)."""
    m = a[:, :24].reshape(-1, 8, 3)[:, :, :2]
    v = np.linalg.norm(np.diff(m, axis=0), axis=2).sum(axis=1)
    return np.concatenate([[0.0], v])


def _fit_grid(act: np.ndarray, period: float) -> tuple[float, float]:
    """(P, t0) of the slot grid: activity in the 4 frames after each boundary minus the 4
    before, summed over the run, maximised over P within 3% of ``period`` (coarse, then
    fine) and t0 in [0, P) by quarter frames."""
    n = len(act)
    cs = np.concatenate([[0.0], np.cumsum(act)])

    def scores(p: float) -> np.ndarray:
        t0 = np.arange(0.0, p, 0.25)[:, None]
        b = np.round(t0 + np.arange(0, n / p)[None, :] * p).astype(int)
        inside = b < n
        after = cs[np.clip(b + 4, 0, n)] - cs[np.clip(b, 0, n)]
        before = cs[np.clip(b, 0, n)] - cs[np.clip(b - 4, 0, n)]
        return np.where(inside, after - before, 0.0).sum(axis=1)

    def best_of(periods) -> tuple[float, float, float]:
        top = (-np.inf, period, 0.0)
        for p in periods:
            sc = scores(float(p))
            k = int(np.argmax(sc))
            if sc[k] > top[0]:
                top = (float(sc[k]), float(p), 0.25 * k)
        return top

    _, p, _ = best_of(np.arange(period * 0.97, period * 1.03, 0.01))
    _, p, t0 = best_of(np.arange(p - 0.01, p + 0.0101, 0.001))
    return p, t0


def run_from_tracking(a: np.ndarray, mm_per_px: float, source: str = "") -> RawRun:
    """Slots of one run (module doc, steps 1 and 2)."""
    if not mm_per_px > 0:
        raise LearnError(f"--mm-per-px must be > 0, got {mm_per_px}")
    g = _hub_poses(a, mm_per_px)
    act = _activity(a)
    p, t0 = _fit_grid(act, FPS * STATE_TIME)
    b = np.round(t0 + np.arange(0, len(a) / p) * p).astype(int)
    b = b[(b >= 3) & (b < len(a))]
    # Rest before a boundary: the mean of the two frames before the one before it (less
    # pixel noise; a boundary found one frame late must not catch the next motion).
    rest = np.stack([_mean_pose(g[k - 3 : k - 1]) for k in b])
    motion = se2.between(rest[:-1], rest[1:])
    cs = np.concatenate([[0.0], np.cumsum(act)])
    hi = np.minimum(b[:-1] + 7, len(a))
    activity = cs[hi] - cs[b[:-1]]
    return RawRun(source, activity, motion, b[:-1], p, len(a))


def _mean_pose(g: np.ndarray) -> np.ndarray:
    th = np.arctan2(np.sin(g[:, 2]).mean(), np.cos(g[:, 2]).mean())
    return np.array([g[:, 0].mean(), g[:, 1].mean(), th])


# -- alignment --------------------------------------------------------------------------------


def _activity_levels(act: np.ndarray) -> np.ndarray:
    """Activity on a 0..1 scale: 0 = the run's idle level, 1 = its typical transition."""
    lo = np.percentile(act, 5)
    hi = np.percentile(act, 60)
    return np.clip((act - lo) / max(hi - lo, 1e-9), 0.0, 1.0)


def align(
    run: RawRun,
    cand: Candidate,
    template: np.ndarray | None = None,
    spread: np.ndarray | None = None,
) -> Alignment:
    """Dynamic-programming alignment of ``run``'s slots to ``cand``'s edges (module doc,
    step 3). ``template`` (240, 3) by edge label (NaN: unknown) and ``spread`` (3,) the
    per-axis scale of the motion cost; without them only the activity counts."""
    idle, active, mcost = _slot_costs(run, cand, template, spread)
    E = cand.n_edges
    cost, back = _forward(idle, active, mcost, E)
    end = cost[1:] + MISSING_COST * (E - np.arange(E + 1))
    col = 1 + int(np.argmin(end))
    total = float(end[col - 1])
    slot_of_edge, holds, skips, entry, first_slot, damaged, hold_after = _trace(back, col, E)
    missing = int(E - (slot_of_edge >= 0).sum() - len(damaged))
    trusted = slot_of_edge >= 0
    start = int(run.start_frame[first_slot]) if first_slot is not None else -1
    return Alignment(
        cand,
        total,
        slot_of_edge,
        trusted,
        holds,
        skips,
        missing,
        entry,
        start,
        sorted(e + 1 for e in set(damaged)),
        sorted(e + 1 for e in hold_after),
    )


def _slot_costs(run: RawRun, cand: Candidate, template, spread):
    """Per slot k: the cost of calling it idle (or a hold), of calling it a transition, and
    (K, E) of matching it to each of ``cand``'s edges by motion (zero without a template)."""
    z = _activity_levels(run.activity)
    idle = W_ACTIVITY * z**2  # cost of calling slot k idle or a hold
    active = W_ACTIVITY * (1.0 - z) ** 2  # cost of calling it a transition
    K, E = len(z), cand.n_edges
    labels = cand.labels
    mcost = np.zeros((K, E))
    if template is not None:
        tm = template[labels]  # (E, 3) in tour order
        d = (run.motion[:, None, :] - tm[None, :, :]) / spread
        d2 = np.minimum(d**2, MOTION_CAP)
        d2 = np.where(np.isfinite(d2), d2, 1.0)
        mcost = W_MOTION * d2.sum(axis=2)
    return idle, active, mcost


def _forward(idle, active, mcost, E: int) -> tuple[np.ndarray, np.ndarray]:
    """The DP's forward pass over the slots: the least cost of each column after the last
    slot and, per slot and column, how it was reached."""
    K = len(idle)
    # DP over columns c: 0 = before the tour, 1 + e = e edges done (e = 0..E).
    INF = np.inf
    n = E + 2
    cost = np.full(n, INF)
    cost[0] = 0.0
    back = np.zeros(
        (K, n), dtype=np.int8
    )  # 0 idle, 1 entry, 2 match, 3 hold, 4 skip, 5 first match from idle
    for k in range(K):
        new = np.full(n, INF)
        how = np.zeros(n, dtype=np.int8)
        # before the tour: idle
        new[0] = cost[0] + idle[k]
        # the entry into the first state (from the resting state)
        c = cost[0] + active[k]
        if c < new[1]:
            new[1], how[1] = c, 1
        # hold (or idle after the tour, at no hold penalty)
        hold = cost[1:] + idle[k] + HOLD_COST
        hold[-1] -= HOLD_COST
        better = hold < new[1:]
        new[1:] = np.where(better, hold, new[1:])
        how[1:] = np.where(better, 3, how[1:])
        # match edge e+1 from column 1+e; the first edge also straight from idle (the
        # board rested in the first state already: no entry transition)
        m = cost[1 : n - 1] + active[k] + mcost[k]
        better = m < new[2:]
        new[2:] = np.where(better, m, new[2:])
        how[2:] = np.where(better, 2, how[2:])
        m0 = cost[0] + active[k] + mcost[k, 0]
        if m0 < new[2]:
            new[2], how[2] = m0, 5
        # skip: edges e+1 and e+2 replaced by one transition s_e -> s_e+2
        s = cost[1 : n - 2] + active[k] + SKIP_COST
        better = s < new[3:]
        new[3:] = np.where(better, s, new[3:])
        how[3:] = np.where(better, 4, how[3:])
        cost, back[k] = new, how
    return cost, back


def _trace(back: np.ndarray, col: int, E: int):
    """The DP's backward pass from column ``col`` after the last slot: the slot of each
    edge (-1: none), holds, skips, whether an entry transition was seen, the first slot of
    the tour, the 0-based tour positions a skip damaged and those a hold followed."""
    slot_of_edge = np.full(E, -1)
    holds = skips = 0
    entry = False
    first_slot = None
    damaged: list[int] = []
    hold_after: set[int] = set()
    for k in range(len(back) - 1, -1, -1):
        h = back[k, col]
        if col == 0:
            continue
        if h == 2:
            slot_of_edge[col - 2] = k
            first_slot = k
            col -= 1
        elif h == 5:
            slot_of_edge[0] = k
            first_slot = k
            col = 0
        elif h == 3:
            if 1 < col < E + 1:
                holds += 1
                hold_after.add(col - 2)
        elif h == 4:
            skips += 1
            damaged += [col - 2, col - 3]  # 0-based tour positions never executed
            first_slot = k
            col -= 2
        elif h == 1:
            entry = True
            col = 0
        else:
            break
    return slot_of_edge, holds, skips, entry, first_slot, damaged, hold_after


def _edge_samples(run: RawRun, al: Alignment) -> np.ndarray:
    """(m, 3) by edge label: the trusted samples, NaN elsewhere."""
    out = np.full((al.candidate.n_edges, 3), np.nan)
    labels = al.candidate.labels
    ok = al.trusted
    out[labels[ok]] = run.motion[al.slot_of_edge[ok]]
    return out


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    """Mean over the three axes of the correlation of two (240, 3) sample tables."""
    return float(_corr_matrix(a[None], b[None])[0, 0])


def _corr_matrix(A: np.ndarray, B: np.ndarray, min_common: int = 20) -> np.ndarray:
    """Mean over axes of the Pearson correlation of every table in ``A`` (m, 240, 3) with
    every table in ``B`` (k, 240, 3), each pair over the edges both have (0 with fewer than
    ``min_common``): all pairs at once from sums of products."""
    ma = np.isfinite(A).all(axis=2).astype(float)  # (m, 240)
    mb = np.isfinite(B).all(axis=2).astype(float)
    n = ma @ mb.T
    out = np.zeros(n.shape)
    for ax in range(3):
        a = np.where(ma > 0, A[:, :, ax], 0.0)
        b = np.where(mb > 0, B[:, :, ax], 0.0)
        sa, sb = a @ mb.T, ma @ b.T
        saa, sbb, sab = (a * a) @ mb.T, ma @ (b * b).T, a @ b.T
        with np.errstate(invalid="ignore", divide="ignore"):
            cov = sab - sa * sb / n
            va, vb = saa - sa**2 / n, sbb - sb**2 / n
            r = cov / np.sqrt(va * vb)
        out += np.where(np.isfinite(r), r, 0.0)
    out /= 3.0
    out[n < min_common] = 0.0
    return out


def _template(samples: list[np.ndarray]) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # edges no run has yet
        return np.nanmedian(np.stack(samples), axis=0)


def _spread(samples: list[np.ndarray], template: np.ndarray) -> np.ndarray:
    dev = np.concatenate([s - template for s in samples])
    dev = dev[np.isfinite(dev).all(axis=1)]
    if len(dev) < 10:
        return np.nanstd(np.concatenate(samples), axis=0) + 1e-9
    return 1.4826 * np.median(np.abs(dev), axis=0) + 1e-9  # robust sd


def _shifted(run: RawRun, al: Alignment, cand: Candidate, shift: int) -> np.ndarray:
    """Edge samples of ``al``'s slot roles moved by ``shift`` slots, read as ``cand``."""
    slots = np.where(al.slot_of_edge >= 0, al.slot_of_edge + shift, -1)
    slots[(slots < 0) | (slots >= len(run.activity))] = -1
    moved = Alignment(cand, al.cost, slots, slots >= 0, 0, 0, 0, False, 0)
    return _edge_samples(run, moved)


SHIFTS = range(-3, 4)  # slots by which the activity-only alignment may be off


def learn_raw(
    runs: list[RawRun],
    candidates: list[Candidate],
    passes: int = 3,
    known: list[int | None] | None = None,
) -> tuple[list[Trial], list[Alignment]]:
    """Decide each run's candidate, align it, and return one trial per run (trusted edges
    only) with its alignment (module doc, steps 3 and 4). ``known[r]``, when given and not
    None, is the index of the candidate run ``r`` executed (a file that records its tour's
    row): only its start and alignment are then searched."""
    if not runs:
        raise LearnError("no raw tracking files given")
    if not candidates:
        raise LearnError("no candidate state orders")
    known = list(known) if known is not None else [None] * len(runs)
    allowed = [range(len(candidates)) if k is None else [k] for k in known]
    # Pass 0: activity only (the slot roles do not depend on the candidate), then the
    # candidate and a small slot shift per run under which the runs agree best.
    base = [align(r, candidates[allowed[k][0]]) for k, r in enumerate(runs)]
    options = [[(c, d) for c in allowed[r] for d in SHIFTS] for r in range(len(runs))]
    X = [
        [_shifted(run, al, candidates[c], d) for c, d in options[r]]
        for r, (run, al) in enumerate(zip(runs, base, strict=True))
    ]
    choice = _best_assignment(X)
    samples = [X[r][choice[r]] for r in range(len(runs))]
    als = base
    for n in range(passes):
        new_als = []
        for r, run in enumerate(runs):
            others = [s for k, s in enumerate(samples) if k != r] or samples
            tmpl = _template(others)
            spread = _spread(others, tmpl) if len(others) > 1 else np.nanstd(tmpl, axis=0)
            # The first pass decides the order (the lowest cost against the other runs);
            # the later ones refine the alignment to it as the templates improve.
            if n == 0:  # each candidate, begun where the run's motions read best
                if known[r] is not None:  # the file says which tour: its start too
                    cands = [candidates[known[r]]]
                else:
                    cands = [_best_start(run, als[r], candidates[c], tmpl) for c in allowed[r]]
            else:
                cands = [als[r].candidate]
            new_als.append(min((align(run, c, tmpl, spread) for c in cands), key=lambda a: a.cost))
        als = new_als
        samples = [_edge_samples(run, al) for run, al in zip(runs, als, strict=True)]
    _flag_outliers(als, samples)
    trials = []
    for run, al, s in zip(runs, als, samples, strict=True):
        notes = []
        if al.holds:
            notes.append(f"{al.holds} extra slot(s) held")
        if al.skips:
            notes.append(f"{al.skips} skipped transition(s)")
        if al.missing:
            notes.append(f"{al.missing} edge(s) after the end of the recording")
        info = {
            "order": al.candidate.name,
            "start_frame": al.start_frame,
            "trusted": int(al.trusted.sum()),
            "untrusted": al.candidate.n_edges - int(al.trusted.sum()),
            "untrusted_positions": al.damaged,
            "holds": al.holds,
            "held_after": al.held_after,
            "skips": al.skips,
        }
        trials.append(Trial(run.source, s, notes, info))
    return trials, als


def rotated(cand: Candidate, start: int) -> Candidate:
    """The same circuit begun at its position ``start`` (the same edges, another order)."""
    s = list(cand.states[:-1])
    k = start % len(s)
    return Candidate(f"{cand.name} from position {k}", tuple(s[k:] + s[:k] + [s[k]]), cand.n_states)


def _best_start(run: RawRun, al: Alignment, cand: Candidate, tmpl: np.ndarray) -> Candidate:
    """``cand``, or ``cand`` begun at another position when the run's slots (the roles of
    ``al``) read that way agree clearly better (by 0.2 in correlation) with the other runs'
    template: a run that began the circuit elsewhere than at the row's first state."""
    base = cand.labels
    slots = al.slot_of_edge
    ok = slots >= 0
    tables = np.full((len(base), cand.n_edges, 3), np.nan)
    for r in range(len(base)):
        tables[r, np.roll(base, -r)[ok]] = run.motion[slots[ok]]
    corr = _corr_matrix(tables, tmpl[None])[:, 0]
    # Starts within SHIFTS of the row's first state are the alignment's business (a slot
    # more or less at the start: the entry transition, an early hold), not another start.
    far = np.ones(len(base), dtype=bool)
    far[[d % len(base) for d in SHIFTS]] = False
    r = int(np.flatnonzero(far)[np.argmax(corr[far])])
    return rotated(cand, r) if corr[r] >= corr[0] + 0.2 else cand


def _flag_outliers(als: list[Alignment], samples: list[np.ndarray]) -> None:
    """Untrust a matched sample far (sum of z^2 > UNTRUSTED_Z2) from its edge's median over
    the runs, in units of its run's typical deviation; only edges with 3 or more samples
    (with two, which one is wrong cannot be told)."""
    stack = np.stack(samples)  # (R, 240, 3) by label
    have = np.isfinite(stack).all(axis=2)
    enough = have.sum(axis=0) >= 3
    if not enough.any():
        return
    med = _template(list(stack))
    for al, s in zip(als, samples, strict=True):
        dev = s - med
        ok = np.isfinite(dev).all(axis=1) & enough
        if ok.sum() < 10:
            continue
        scale = 1.4826 * np.median(np.abs(dev[ok]), axis=0) + 1e-9
        far = ok & (((dev / scale) ** 2).sum(axis=1) > UNTRUSTED_Z2)
        if not far.any():
            continue
        labels = al.candidate.labels
        pos = np.flatnonzero(far[labels] & al.trusted)
        al.trusted[pos] = False
        al.damaged = sorted(set(al.damaged) | {int(p) + 1 for p in pos})
        s[labels[pos]] = np.nan


def _best_assignment(X: list[list[np.ndarray]], rounds: int = 4) -> list[int]:
    """The option per run (``X[run][option]``: edge samples; runs may have different
    numbers of options) maximising the summed pairwise agreement of the runs: start from
    the best agreeing pair, then coordinate ascent."""
    R = len(X)
    if R == 1:
        return [0]
    S: dict[tuple[int, int], np.ndarray] = {}  # (r1, r2) -> (options of r1, options of r2)
    stacks = [np.stack(x) for x in X]
    for r1, r2 in itertools.combinations(range(R), 2):
        S[r1, r2] = _corr_matrix(stacks[r1], stacks[r2])
        S[r2, r1] = S[r1, r2].T
    # Each run's option that agrees best with the best option of every other run.
    choice = [
        int(np.argmax(sum(S[r, k].max(axis=1) for k in range(R) if k != r))) for r in range(R)
    ]
    for _ in range(rounds):
        changed = False
        for r in range(R):
            score = sum(S[r, k][:, choice[k]] for k in range(R) if k != r)
            best = int(np.argmax(score))
            if best != choice[r]:
                choice[r], changed = best, True
        if not changed:
            break
    return choice
