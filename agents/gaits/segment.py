"""Edge motions from a recording that has the board's state changes (``gait/status``).

Paper, Sec. "Gait Synthesis": the weight of edge e = (i -> j) is the motion the transition
causes, measured in the body frame of the start state. With state stamps this is direct:
for the change into state j at time t_k (from state i, the one before it in the same
command), the robot rests in i up to t_k and rests in j at the end of j's hold, t_{k+1}
(the next state change, or the command's ``done``), so the sample is

    w_e = g(t_k)^-1 g(t_{k+1})        (SE(2), body frame of the start state)

with g(t) the last tracked pose at or before t (the robot still rests at t). A command with ``sequence``
(an Euler tour) takes its edges from the status ``index`` (``states[index-1] -> states[index]``),
and its first state, entered from wherever the board was, is no edge of the tour. A state
that did not complete (the command failed or was stopped during it) gives no sample.
No I/O here: the caller reads the recording (:mod:`agents.gaits.learn_command`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from common import se2
from common.messages import GaitStatusKind

__all__ = ["SegmentError", "StateChange", "Sample", "poses_before", "edge_samples"]


class SegmentError(ValueError):
    """Inputs that cannot be segmented; the text names what is wrong."""


@dataclass(frozen=True)
class StateChange:
    """One status of a command: a state began (``kind`` "state") or the command ended
    (``kind`` "done", "stopped" or "error"). ``trial`` groups the changes of one run (the
    command's gait name for a tour); ``index`` is the status index (-1: unknown)."""

    stamp: float
    trial: str
    command: int
    kind: str
    state: int = 0
    index: int = -1
    sequence: bool = False


@dataclass(frozen=True)
class Sample:
    """One measured transition ``i -> j`` of ``trial``: motion (dx, dy, dtheta) in the body
    frame of ``i``, between the stamps ``t0`` (rest in i) and ``t1`` (rest in j)."""

    trial: str
    i: int
    j: int
    motion: tuple[float, float, float]
    t0: float
    t1: float
    index: int = -1


def _check_poses(stamps, poses) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(stamps, dtype=float)
    p = np.asarray(poses, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or t.shape != (len(p),):
        raise SegmentError(
            f"poses must be (n, 3) with n stamps, got poses {p.shape} and stamps {t.shape}"
        )
    if len(t) < 2:
        raise SegmentError(f"need at least 2 poses, got {len(t)}")
    bad = ~(np.isfinite(t) & np.isfinite(p).all(axis=1))
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise SegmentError(f"pose {k} (stamp {t[k]}) is not finite: {p[k].tolist()}")
    order = np.argsort(t, kind="stable")
    return t[order], p[order]


def poses_before(stamps, poses, at, max_gap: float = 1.0) -> np.ndarray:
    """The last pose at or before each time of ``at`` ((m, 3); a NaN row where there is
    none within ``max_gap`` s before it, or no pose after it: the stream does not cover it).

    The last sample, not an interpolation: the robot rests until the state changes, and a
    pose interpolated towards the next sample would already hold some of the motion."""
    t, p = _check_poses(stamps, poses)
    q = np.atleast_1d(np.asarray(at, dtype=float))
    k = np.searchsorted(t, q, side="right") - 1
    ok = (k >= 0) & (q <= t[-1])
    kk = np.maximum(k, 0)
    ok &= q - t[kk] <= max_gap
    out = np.full((len(q), 3), np.nan)
    out[ok] = p[kk[ok]]
    return out


def _rest_poses_from_states(stamps, poses, pose_states, when, states, skew: float):
    """Rest poses from a pose stream that knows the body's state (the sim's truth, which
    is published at every limb change with the pose at that instant, the motion not yet
    begun): for each time ``when[k]`` at which state ``states[k]`` began, the pose of the
    stream's own change into that state nearest in time (within ``skew`` s), else NaN."""
    t, p = _check_poses(stamps, poses)
    st = np.asarray(pose_states)[np.argsort(np.asarray(stamps, dtype=float), kind="stable")]
    ch = np.flatnonzero(np.concatenate([[True], st[1:] != st[:-1]]))
    out = np.full((len(when), 3), np.nan)
    for k, (tq, s) in enumerate(zip(when, states, strict=True)):
        cand = ch[st[ch] == s]
        if not len(cand):
            continue
        m = cand[np.argmin(np.abs(t[cand] - tq))]
        if abs(t[m] - tq) <= skew:
            out[k] = p[m]
    return out


def edge_samples(
    stamps,
    poses,
    changes: list[StateChange],
    max_gap: float = 1.0,
    pose_states=None,
    skew: float = 0.2,
) -> list[Sample]:
    """Every completed transition of ``changes`` with its body-frame motion (module doc).

    ``pose_states`` (the body's state of each pose, the sim's truth has it): the rest poses
    are then the stream's own poses at the state changes (:func:`_rest_poses_from_states`),
    exact however few poses a sped-up sim publishes per state; the end of a command, where
    no state begins, still takes the last pose before it.

    Raises :class:`SegmentError` when there is no state change to segment by, or when a
    transition's stamps fall outside the pose stream (the recording has no poses there).
    """
    if not any(c.kind == GaitStatusKind.STATE for c in changes):
        raise SegmentError(
            "the recording has no state changes (no gait/status of kind 'state'): nothing "
            "to segment by; was the bridge running and recorded?"
        )
    by_cmd: dict[tuple[str, int], list[StateChange]] = {}
    for c in sorted(changes, key=lambda c: c.stamp):
        by_cmd.setdefault((c.trial, c.command), []).append(c)
    pairs = []  # (trial, i, j, t0, t1, index, the state that begins at t1 or 0)
    for cs in by_cmd.values():
        for k, c in enumerate(cs):
            if c.kind != GaitStatusKind.STATE or k == 0 or k + 1 >= len(cs):
                continue
            prev, nxt = cs[k - 1], cs[k + 1]
            if prev.kind != GaitStatusKind.STATE or prev.state == c.state:
                continue
            # The transition completed when the next state began or the command was done.
            if nxt.kind not in (GaitStatusKind.STATE, GaitStatusKind.DONE):
                continue
            if c.sequence and not (c.index > 0 and prev.index == c.index - 1):
                continue  # a tour's first state, or a gap in the statuses (lost line)
            after = nxt.state if nxt.kind == GaitStatusKind.STATE else 0
            pairs.append((c.trial, prev.state, c.state, c.stamp, nxt.stamp, c.index, after))
    if not pairs:
        return []
    when = np.array([[a[3], a[4]] for a in pairs])
    g = poses_before(stamps, poses, when.ravel(), max_gap).reshape(-1, 2, 3)
    if pose_states is not None:
        began = np.array([[a[2], a[6]] for a in pairs]).ravel()
        exact = _rest_poses_from_states(
            stamps, poses, pose_states, when.ravel(), began, skew
        ).reshape(-1, 2, 3)
        use = np.isfinite(exact).all(axis=2) & (began.reshape(-1, 2) > 0)
        g = np.where(use[:, :, None], exact, g)
    out = []
    missing = 0
    for (trial, i, j, t0, t1, idx, _), (a, b) in zip(pairs, g, strict=True):
        if not (np.isfinite(a).all() and np.isfinite(b).all()):
            missing += 1
            continue
        m = se2.between(a, b)
        out.append(Sample(trial, i, j, (float(m[0]), float(m[1]), float(m[2])), t0, t1, idx))
    if missing and not out:
        raise SegmentError(
            f"none of the {len(pairs)} transitions has poses around it (within {max_gap} s): "
            f"the recording's poses do not cover its state changes"
        )
    return out
