"""Synthetic Euler-tour data with known edge weights, for tests and benchmarks.

- :func:`random_edges`: a (240, 3) table of edge means of the size the real robot shows
  (a few mm, a few hundredths of a radian).
- :func:`random_table`: a primitives table of any robot (N limbs, 2^N states), random.
- :func:`symmetric_table`: a table whose edges obey the limb symmetry exactly: the edge
  between the limb-rotated states moves as the edge turned by 360/N degrees.
- :func:`table_with_best_cycle`: a table whose best translation gait along +x is known.
- :func:`stamped_tour`: the pose stream and state stamps a recorded tour would give (the
  robot rests, then each transition moves it by its edge's motion in the body frame).
- :func:`tour_messages`: the bus messages a recorded tour holds (the tour's sequence
  command, the bridge's statuses, poses), to write to a real MCAP file.
- :func:`raw_tracking`: the published raw format (n x 48 at 30 frames/s, image axes, pixels)
  of a run, with optional extra held slots and skipped transitions.
"""

from __future__ import annotations

import numpy as np

from common import se2
from common.primitives import Primitives, edge_label, edge_of
from common.robot import rotate_limbs

__all__ = [
    "random_edges",
    "random_table",
    "symmetric_table",
    "table_with_best_cycle",
    "stamped_tour",
    "tour_messages",
    "raw_tracking",
]

# Per-edge spread of a table (m, m, rad): about what the real robots show between tours.
TABLE_SPREAD = np.array([0.0008, 0.0008, 0.01])


def random_edges(seed: int = 0) -> np.ndarray:
    """(240, 3) edge means (m, m, rad), SI and world frame."""
    rng = np.random.default_rng(seed)
    return rng.normal(0.0, [0.003, 0.003, 0.05], size=(240, 3))


def _table(mean, trials: int, robot: str, surface: str) -> Primitives:
    """A table of exact means ``mean`` (m, 3), ``trials`` samples each, spread TABLE_SPREAD."""
    m = len(mean)
    cov = np.broadcast_to(np.diag(TABLE_SPREAD**2), (m, 3, 3)).copy()
    return Primitives(mean, cov, np.full(m, trials), robot=robot, surface=surface)


def random_table(limbs: int = 3, seed: int = 0, *, trials: int = 5, robot: str = "",
                 surface: str = "") -> Primitives:  # fmt: skip
    """A random table of a robot of ``limbs`` limbs (``2^N (2^N - 1)`` edges): translations
    of a few mm, rotations of a few degrees, every edge measured ``trials`` times."""
    n = 1 << limbs
    rng = np.random.default_rng(seed)
    mean = rng.normal(0.0, [0.004, 0.004, 0.05], size=(n * (n - 1), 3))
    return _table(mean, trials, robot or f"terresoro{limbs}", surface)


def symmetric_table(limbs: int = 3, seed: int = 0, *, trials: int = 5, robot: str = "",
                    surface: str = "") -> Primitives:  # fmt: skip
    """A random table in which the edge ``rot_k(i) -> rot_k(j)`` (limb bits rotated right by
    k, :func:`common.robot.rotate_limbs`) moves exactly as ``i -> j`` with its translation
    turned by ``k 360/N`` degrees counter-clockwise (the same rotation); an edge that its own
    rotation maps onto itself then cannot translate, and does not."""
    base = random_table(limbs, seed, trials=trials, robot=robot, surface=surface)
    n = 1 << limbs
    mean = np.full_like(base.mean, np.nan)
    for e in range(len(mean)):
        if np.isfinite(mean[e, 0]):
            continue
        i, j = edge_of(e + 1, n)
        orbit = []
        for k in range(limbs):
            a, b = rotate_limbs([i, j], k, limbs)
            orbit.append(edge_label(a, b, n) - 1)
        fixed = len(set(orbit)) < limbs  # the edge's orbit is shorter than N
        for k, f in enumerate(orbit):
            if np.isfinite(mean[f, 0]):
                continue
            phi = 2 * np.pi * k / limbs
            c, s = np.cos(phi), np.sin(phi)
            dx, dy, dth = base.mean[e]
            mean[f] = (0.0, 0.0, dth) if fixed else (c * dx - s * dy, s * dx + c * dy, dth)
    return _table(mean, trials, base.robot, surface)


def table_with_best_cycle(cycle, limbs: int = 3, seed: int = 0, *, step: float = 0.012,
                          trials: int = 5, robot: str = "", surface: str = "") -> Primitives:  # fmt: skip
    """A table whose best translation gait along +x (default weights) is ``cycle``: its
    edges move ``step`` m along +x each without turning, every other edge at most 3 mm (so
    it costs more than the weight gamma_t = 1 an edge gains, -alpha_t |p| + gamma_t > 0)."""
    t = random_table(limbs, seed, trials=trials, robot=robot, surface=surface)
    mean = t.mean.copy()
    mean[:, :2] = np.clip(mean[:, :2], -0.003, 0.003)
    s = [int(v) for v in cycle]
    for k in range(len(s)):
        mean[edge_label(s[k - 1], s[k], 1 << limbs) - 1] = (step, 0.0, 0.0)
    return _table(mean, trials, t.robot, surface)


def _draw(edges, i, j, rng, noise) -> np.ndarray:
    return edges[edge_label(i, j) - 1] + rng.normal(0.0, noise)


def stamped_tour(
    states,
    edges: np.ndarray,
    *,
    t0: float = 1_760_000_000.0,
    state_time: float = 0.45,
    rate: float = 30.0,
    noise=(0.0003, 0.0003, 0.005),
    seed: int = 0,
    start=(0.5, 0.5, 0.0),
):
    """(pose stamps, poses (n, 3), state-change stamps, the drawn samples (len-1, 3)).

    State k begins at ``t0 + k * state_time``; its transition moves the robot during the
    first 60% of the state (on the geodesic), then it rests. Poses are sampled at ``rate``.
    """
    rng = np.random.default_rng(seed)
    s = list(states)
    change = t0 + state_time * np.arange(len(s))
    rest = [np.asarray(start, dtype=float)]
    drawn = []
    for i, j in zip(s, s[1:], strict=False):
        w = _draw(edges, i, j, rng, noise)
        drawn.append(w)
        rest.append(se2.compose(rest[-1], w))
    t = np.arange(t0 - 1.0, change[-1] + state_time + 1.0, 1.0 / rate)
    rest_a, drawn_a = np.array(rest), np.array(drawn)
    k = np.searchsorted(change, t, side="right") - 1  # the state running at t
    moving = k >= 1
    kk = np.maximum(k, 1) - 1  # its transition's index
    frac = np.clip((t - change[np.maximum(k, 0)]) / (0.6 * state_time), 0.0, 1.0)
    poses = se2.compose(rest_a[kk], se2.exp(se2.log(drawn_a[kk]) * frac[:, None]))
    poses[~moving] = rest_a[0]
    return t, poses, change, np.array(drawn)


def tour_messages(tours, edges, *, topic: str = "pose", seed: int = 0, prefix: str = "",
                  noise=(0.0003, 0.0003, 0.005), t0: float = 1_760_000_000.0):  # fmt: skip
    """(messages, drawn samples per tour): ``(key, message, log time)`` in time order as
    ``terresoro gaits tour`` records them (one sequence command per tour, a ``state``
    status per state with its position, ``done``, and poses on ``topic``: ``pose`` or
    ``sim/truth``), tours one after another."""
    from common.messages import GaitCommand, GaitStatus, GaitStatusKind, Pose, SimTruth

    out, drawn = [], []
    for r, states in enumerate(tours):
        name, cid = f"{prefix}tour{r + 1}", 100 + r
        t, g, change, d = stamped_tour(states, edges, t0=t0, seed=seed + r, noise=noise)
        drawn.append(d)
        msgs = [("gait/command", t0 - 0.5, GaitCommand(gait=name, states=list(states), cycles=1,
                 command_id=cid, sequence=True))]  # fmt: skip
        for k, (tt, (x, y, th)) in enumerate(zip(t, g, strict=True)):
            pose = (Pose(x=x, y=y, theta=th, stamp=tt, seq=k) if topic == "pose"
                    else SimTruth(x=x, y=y, theta=th, state=1, stamp=tt, seq=k))  # fmt: skip
            msgs.append((topic, tt, pose))
        for k, (tc, st) in enumerate(zip(change, states, strict=True)):
            msgs.append(("gait/status", tc, GaitStatus(gait=name, cycle=0, state=st, done=False,
                         kind=GaitStatusKind.STATE, command_id=cid, index=k, stamp=tc, seq=k)))  # fmt: skip
        end = change[-1] + 0.45
        msgs.append(("gait/status", end, GaitStatus(gait=name, cycle=1, state=states[-1],
                     done=True, kind=GaitStatusKind.DONE, command_id=cid, index=len(states) - 1, stamp=end)))  # fmt: skip
        msgs.sort(key=lambda m: m[1])
        out += [(f"terresoro/r1/{k}", m, when) for k, when, m in msgs]
        t0 = end + 5.0
    return out, drawn


def raw_tracking(
    states,
    edges: np.ndarray,
    mm_per_px: float,
    *,
    lead_slots: int = 12,
    tail_slots: int = 12,
    holds=(),
    skips=(),
    noise=(0.0003, 0.0003, 0.005),
    pixel_noise: float = 0.05,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """(all_pt n x 48, the drawn sample of each tour edge (240, 3), NaN where not executed).

    The board changes state every 13.5 frames. ``holds``: tour positions k (1-based edge
    numbers) after whose transition the state is held one extra slot; ``skips``: tour
    positions k whose state s_k is skipped (the board goes s_k-1 -> s_k+1 in one slot, so
    edges k and k+1 are never executed). The hub (8 markers on a circle of 11 px) wiggles
    during each transition, as the real robot's does.
    """
    rng = np.random.default_rng(seed)
    s = list(states)
    slots: list[tuple[int, int] | None] = [None] * lead_slots  # (from, to) or rest
    drawn = np.full((len(s) - 1, 3), np.nan)
    k = 1
    while k < len(s):
        if k in skips and k + 1 < len(s):
            slots.append((s[k - 1], s[k + 1]))
            k += 2
            continue
        slots.append((s[k - 1], s[k]))
        if k in holds:
            slots.append(None)
        k += 1
    slots += [None] * tail_slots
    period = 13.5
    n = int(len(slots) * period) + 1
    world = np.empty((n, 3))
    # The body frame these files define is the camera axes at frame 1: start at heading 0.
    g = np.array([0.4, 0.3, 0.0])
    wiggle = np.zeros((n, 2))
    hi = 0
    position = 1  # tour edge number of the next planned transition
    for m, tr in enumerate(slots):
        lo, hi = int(round(m * period)), int(round((m + 1) * period))
        if tr is None:
            world[lo:hi] = g
            continue
        i, j = tr
        w = edges[edge_label(i, j) - 1] + rng.normal(0.0, noise)
        planned = position <= len(s) - 1 and (s[position - 1], s[position]) == (i, j)
        if planned:
            drawn[position - 1] = w
            position += 1
        else:
            position += 2  # the skip's two edges
        steps = 6
        for f in range(lo, hi):
            frac = min((f - lo + 1) / steps, 1.0)
            world[f] = se2.compose(g, se2.exp(se2.log(w) * frac))
            if f - lo < steps:
                wiggle[f] = rng.normal(0.0, 1.0, 2)
        g = se2.compose(g, w)
    world[hi:] = g
    px = 1000.0 / mm_per_px
    cx, cy = world[:, 0] * px, -world[:, 1] * px  # image axes: y down
    th = -world[:, 2]
    ang = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    ring = 11.0 * np.stack([np.cos(ang), np.sin(ang)], axis=1)  # (8, 2)
    c, sn = np.cos(th), np.sin(th)
    mx = cx[:, None] + wiggle[:, :1] + c[:, None] * ring[:, 0] - sn[:, None] * ring[:, 1]
    my = cy[:, None] + wiggle[:, 1:] + sn[:, None] * ring[:, 0] + c[:, None] * ring[:, 1]
    mx = mx + rng.normal(0.0, pixel_noise, mx.shape)
    my = my + rng.normal(0.0, pixel_noise, my.shape)
    out = np.zeros((n, 48))
    out[:, 0:24:3], out[:, 1:24:3] = mx, my
    # Rotation and translation relative to frame 1 (column-major 3x3, then x, y, z).
    dth = th - th[0]
    rel = np.zeros((n, 3, 3))
    rel[:, 0, 0], rel[:, 0, 1], rel[:, 1, 0], rel[:, 1, 1] = (
        np.cos(dth),
        -np.sin(dth),
        np.sin(dth),
        np.cos(dth),
    )
    rel[:, 2, 2] = 1.0
    c1 = np.array([mx[0].mean(), my[0].mean()])
    cent = np.stack([mx.mean(axis=1), my.mean(axis=1)], axis=1)
    trans = cent - np.einsum("nij,j->ni", rel[:, :2, :2], c1)
    out[:, 36:45] = rel.transpose(0, 2, 1).reshape(n, 9)
    out[:, 45:47] = trans
    out[0, 24:48] = 0.0  # frame 1 relative to itself is stored as zeros
    return out, drawn
