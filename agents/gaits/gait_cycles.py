"""Per-cycle motion of a raw three-limb gait run (``three_limb/gait_runs/<surface>/*.npz``).

Pure numpy, no bus. A run executes its gait's states (``meta.states``, L of them) for
``meta.cycles`` (60) cycles, one state every ~0.55 s. The board's clock is not the
nominal one (the README: 0.549-0.562 s a state), so it is fitted to the motion:

1. The hub's track (:func:`agents.gaits.marker_tracks.read_track`): pose per frame, the
   file's time stamps, the start of motion.
2. The state grid ``b_k = t0 + k P``: the board changes state at ``b_k`` and the limbs
   move right after it, so ``P`` and ``t0`` maximise the marker travel in the ``WINDOW``
   s after the boundaries minus that in the ``WINDOW`` s before, summed over the run;
   ``P`` within 3% of the robot's transition time (coarse, then fine), ``t0`` within
   ``T0_SPAN`` s before the start of motion (the first transition is the first motion:
   none of the shipped gaits begins in state 1, whose slot shows no motion).
3. The pose at each cycle boundary ``b_{cL}``: the hub at rest just before it, the mean of
   the frames in the ``REST`` s before the boundary. Cycle c moves the hub by
   ``D_c = g(b_{cL})^-1 g(b_{(c+1)L})``: in the body frame (the camera's axes at the run's
   first frame carried along by the tracked heading) and SI units (m, m, rad).

:func:`gait_cycles` returns a :class:`GaitCycles` with the per-cycle motions, their mean and
covariance, and the fitted clock.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agents.gaits.marker_tracks import MarkerTrack, TrackError, read_track
from common import se2
from common.robot import Robot, load_robot

__all__ = ["CyclesError", "GaitCycles", "gait_cycles", "cycles_of_track", "fit_clock"]

WINDOW = 0.2  # s after and before each state boundary compared
T0_SPAN = 0.4  # s before the start of motion searched for the first boundary
REST = 0.12  # s before a boundary averaged for the pose at rest


class CyclesError(TrackError):
    """A gait run that cannot be cut into cycles; the text names the file and why."""


@dataclass
class GaitCycles:
    """The cycles of one gait run: ``per_cycle`` (cycles, 3) dx m, dy m, dtheta rad in the
    body frame of each cycle's start; ``mean`` (3,) and ``cov`` (3, 3, ddof 1) over them;
    the fitted clock ``period`` (s a state) and ``t0`` (s, the first boundary, file time)."""

    source: str
    surface: str
    gait: str
    states: tuple[int, ...]
    per_cycle: np.ndarray
    period: float
    t0: float

    @property
    def cycles(self) -> int:
        """Cycles measured."""
        return len(self.per_cycle)

    @property
    def mean(self) -> np.ndarray:
        """Mean per-cycle motion (dx m, dy m, dtheta rad)."""
        return self.per_cycle.mean(axis=0)

    @property
    def cov(self) -> np.ndarray:
        """Sample covariance of the per-cycle motion (ddof 1)."""
        return np.cov(self.per_cycle, rowvar=False, ddof=1)

    def to_json(self) -> dict:
        """The run as the issue's ``characterize --json`` entry (SI units)."""
        return {
            "source": self.source,
            "states": list(self.states),
            "cycles": self.cycles,
            "mean": [float(v) for v in self.mean],
            "cov": [[float(v) for v in row] for row in self.cov],
            "per_cycle": [[float(v) for v in row] for row in self.per_cycle],
            "period": self.period,
            "t0": self.t0,
        }


def _travel(track: MarkerTrack) -> np.ndarray:
    """Cumulative marker travel (m, mean over markers) at each frame."""
    step = np.linalg.norm(np.diff(track.markers, axis=0), axis=2).mean(axis=1)
    return np.concatenate([[0.0], np.cumsum(step)])


def fit_clock(track: MarkerTrack, slots: int, nominal: float) -> tuple[float, float]:
    """``(P, t0)`` of the state grid of ``slots`` states (module docstring, step 2)."""
    t, travel = track.t, _travel(track)
    start = float(track.t[track.start])

    def scores(p: float, t0s: np.ndarray) -> np.ndarray:
        b = t0s[:, None] + np.arange(slots)[None, :] * p
        at = np.interp(b, t, travel)
        after = np.interp(b + WINDOW, t, travel) - at
        before = at - np.interp(b - WINDOW, t, travel)
        inside = b + WINDOW <= t[-1]
        return np.where(inside, after - before, 0.0).sum(axis=1)

    t0s = np.arange(start - T0_SPAN, start + 0.05, 0.004)
    best = (-np.inf, nominal, start)
    for periods in (np.arange(0.97, 1.03, 0.002) * nominal, None):
        if periods is None:  # fine, around the coarse optimum
            periods = np.arange(best[1] - 0.002, best[1] + 0.00201, 0.0002)
        for p in periods:
            sc = scores(float(p), t0s)
            k = int(np.argmax(sc))
            if sc[k] > best[0]:
                best = (float(sc[k]), float(p), float(t0s[k]))
    return best[1], best[2]


def _rest_pose(track: MarkerTrack, b: float) -> np.ndarray:
    lo, hi = np.searchsorted(track.t, [b - REST, b])
    if hi == 0:
        raise CyclesError(f"{track.source}: no frame before {b:.2f} s")
    g = track.pose[max(min(lo, hi - 1), 0) : hi]
    return g.mean(axis=0)  # theta is continuous (unwrapped): a plain mean is right


def cycles_of_track(track: MarkerTrack, robot: Robot | str = "terresoro3") -> GaitCycles:
    """Cut a gait run's :class:`MarkerTrack` into its cycles (module docstring)."""
    r = robot if isinstance(robot, Robot) else load_robot(robot)
    meta = track.meta
    try:
        states = tuple(int(s) for s in meta["states"])
        cycles = int(meta["cycles"])
    except (KeyError, TypeError, ValueError):
        raise CyclesError(f"{track.source}: meta needs the gait's 'states' and 'cycles'") from None
    if not states or cycles < 1 or any(not 1 <= s <= r.n_states for s in states):
        raise CyclesError(f"{track.source}: states {list(states)} / cycles {cycles} do not fit")
    slots = len(states) * cycles
    period, t0 = fit_clock(track, slots, r.transition_time)
    bounds = t0 + np.arange(0, slots + 1, len(states)) * period
    bounds = bounds[bounds <= track.t[-1]]
    if len(bounds) < 3:
        raise CyclesError(f"{track.source}: fewer than two whole cycles in the recording")
    rest = np.stack([_rest_pose(track, b) for b in bounds])
    per_cycle = se2.between(rest[:-1], rest[1:])
    per_cycle[:, 2] = rest[1:, 2] - rest[:-1, 2]  # continuous, not wrapped: a fast turn is kept
    return GaitCycles(
        track.source,
        str(meta.get("surface", "")),
        str(meta.get("gait", "")),
        states,
        per_cycle,
        period,
        t0,
    )


def gait_cycles(path: str | Path, robot: Robot | str = "terresoro3") -> GaitCycles:
    """The per-cycle motion of the gait run in ``path`` (module docstring)."""
    r = robot if isinstance(robot, Robot) else load_robot(robot)
    return cycles_of_track(read_track(path, r), r)
