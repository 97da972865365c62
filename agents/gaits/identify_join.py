"""Raw gait runs joined end to end into one file of the shipped layout, and their cycles:
a run that crosses surfaces, for ``terresoro gaits identify``.

    python -m agents.gaits.identify_join OUT.npz RUN.npz:FIRST-LAST RUN.npz:FIRST-LAST ...

:func:`join_runs` cuts each run at cycle boundaries (cycles FIRST..LAST, 1-based, on the
run's own clock fitted to its motion, :func:`agents.gaits.gait_cycles.gait_cycles`) and
appends it to the previous part **moved to continue from its last pose**: the markers
turned and shifted (in metres, then in the first part's pixels) so that the hub's first
pose of the part is the previous part's last, and its time stamps following on. The file
is the shipped layout (``tracking`` n x 42, ``t``, ``meta``): the 6 markers' pixels in
columns 1-18, columns 19-42 (the authors' per-frame fits) NaN, as they are not recomputed.
``meta`` holds ``joined = true``, the first part's ``mm_per_px`` and per part its
``source``, ``surface``, ``gait``, ``states``, ``first_cycle``, ``cycles``, ``frames``
``[lo, hi)``, the clock (``t0`` of its first cycle in the file's time, ``period``) and
``heading``: the turn from the part's tracked heading to the body frame of its run.

:func:`joined_cycles` reads such a file back: each part tracked on its own frames, its
cycles cut on its stored clock, the motion per cycle in the body frame of its run (as
``gait_cycles`` has it for the whole run: the camera's axes at the run's first frame
carried along by the tracked heading), so the cycles are the runs' own.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from agents.gaits.gait_cycles import REST, CyclesError, cycles_of_track
from agents.gaits.marker_tracks import COLUMNS, load_marker_file, track_pixels
from common import se2
from common.robot import load_robot

__all__ = ["join_runs", "joined_cycles", "is_joined"]

LEAD = 0.05  # s before a part's first rest window kept


def _rot(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s], [s, c]])


def _absolute(track, k: int) -> np.ndarray:
    """Hub pose at frame ``k`` with the layout's heading in the camera's axes."""
    p = track.pose[k].copy()
    p[2] += track.layout_heading
    return p


def join_runs(parts, robot="terresoro3") -> tuple[np.ndarray, np.ndarray, dict]:
    """``(tracking, t, meta)`` of the runs ``[(path, first, last), ...]`` joined (module
    docstring); write them with ``np.savez(out, tracking=..., t=..., meta=json.dumps(meta))``."""
    r = load_robot(robot) if isinstance(robot, str) else robot
    rows, times, metas = [], [], []
    mm0, last_pose, t_end = None, None, None
    for path, first, last in parts:
        px, t, meta = load_marker_file(path, r.marker_count)
        track = track_pixels(px, t, meta, r, str(path))
        g = cycles_of_track(track, r)
        if not 1 <= first <= last <= g.cycles:
            raise CyclesError(f"{path}: cycles {first}-{last} not within 1-{g.cycles}")
        step = len(g.states) * g.period
        b0, b1 = g.t0 + (first - 1) * step, g.t0 + last * step
        lo = int(np.searchsorted(t, b0 - REST - LEAD))
        hi = int(np.searchsorted(t, b1, side="right")) + 1
        hi = min(hi, len(t))
        mm = float(meta["mm_per_px"]) / 1000.0
        xy = px[lo:hi] * mm  # metres, camera axes of this run
        here = _absolute(track, lo)
        if last_pose is None:
            mm0, beta, shift = mm, 0.0, np.zeros(2)
            dt0 = -t[lo]
        else:
            beta = float(last_pose[2] - here[2])
            shift = last_pose[:2] - _rot(beta) @ here[:2]
            dt0 = t_end + float(np.median(np.diff(t))) - t[lo]
        moved = xy @ _rot(beta).T + shift
        out = np.full((hi - lo, COLUMNS), np.nan)
        m3 = np.zeros((hi - lo, r.marker_count, 3))
        m3[:, :, :2] = moved / mm0
        out[:, : 3 * r.marker_count] = m3.reshape(hi - lo, -1)
        n0 = sum(len(x) for x in rows)
        rows.append(out)
        times.append(t[lo:hi] + dt0)
        metas.append(
            {
                "source": str(path),
                "surface": str(meta.get("surface", "")),
                "gait": str(meta.get("gait", "")),
                "states": [int(s) for s in g.states],
                "first_cycle": int(first),
                "cycles": int(last - first + 1),
                "frames": [n0, n0 + hi - lo],
                "t0": float(b0 + dt0),
                "period": float(g.period),
                # the part's own tracking starts its heading at 0 on its first frame: the
                # run's heading there, less the turn of the move, gives the run's body frame
                "heading": float(track.pose[lo, 2]),
                "moved": [float(shift[0]), float(shift[1]), beta],
            }
        )
        moved_track_end = _absolute(track, hi - 1)
        last_pose = np.array(
            [*(_rot(beta) @ moved_track_end[:2] + shift), moved_track_end[2] + beta]
        )
        t_end = float(times[-1][-1])
    meta = {"joined": True, "mm_per_px": mm0 * 1000.0, "parts": metas}
    return np.concatenate(rows), np.concatenate(times), meta


def is_joined(meta) -> bool:
    """Whether a tracking file's ``meta`` is a joined run's."""
    return isinstance(meta, dict) and bool(meta.get("joined")) and "parts" in meta


def joined_cycles(path, robot="terresoro3") -> list:
    """``[(gait, states, per_cycle (n, 3)), ...]`` per part of the joined file ``path``."""
    r = load_robot(robot) if isinstance(robot, str) else robot
    px, t, meta = load_marker_file(path, r.marker_count)
    out = []
    for k, part in enumerate(meta["parts"]):
        try:
            lo, hi = (int(v) for v in part["frames"])
            states = tuple(int(s) for s in part["states"])
            n, t0, period = int(part["cycles"]), float(part["t0"]), float(part["period"])
            heading, beta = float(part["heading"]), float(part["moved"][2])
        except (KeyError, TypeError, ValueError) as e:
            raise CyclesError(f"{path}: meta.parts[{k}] is incomplete ({e})") from None
        track = track_pixels(px[lo:hi], t[lo:hi], meta, r, f"{path} part {k + 1}")
        bounds = t0 + np.arange(n + 1) * len(states) * period
        rest = []
        for b in bounds:
            a, z = np.searchsorted(track.t, [b - REST, b])
            if z == 0:
                raise CyclesError(f"{path}: part {k + 1} has no frame before {b:.2f} s")
            rest.append(track.pose[max(min(a, z - 1), 0) : z].mean(axis=0))
        rest = np.array(rest)
        rest[:, 2] += heading + beta  # the body frame of the part's own run
        per = se2.between(rest[:-1], rest[1:])
        per[:, 2] = rest[1:, 2] - rest[:-1, 2]
        out.append((str(part.get("gait", "")), states, per))
    return out


def _parse(spec: str):
    path, _, rng = spec.rpartition(":")
    first, _, last = rng.partition("-")
    try:
        return Path(path), int(first), int(last)
    except ValueError:
        raise SystemExit(f"{spec!r}: give RUN.npz:FIRST-LAST (1-based cycles)") from None


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) < 3:
        print(__doc__.split("\n\n")[1], file=sys.stderr)
        return 2
    tracking, t, meta = join_runs([_parse(a) for a in args[1:]])
    np.savez_compressed(args[0], tracking=tracking, t=t, meta=json.dumps(meta))
    print(f"wrote {args[0]}: {len(t)} frames, {len(meta['parts'])} parts")
    return 0


if __name__ == "__main__":
    sys.exit(main())
