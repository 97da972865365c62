"""``terresoro gaits characterize --gait-npz FILE...``: the per-cycle motion of raw gait runs.

Offline (no bus): each three-limb gait run (``three_limb/gait_runs/<surface>/gait_X_L.npz``)
is cut into its cycles by :func:`agents.gaits.gait_cycles.gait_cycles` (the clock fitted to
the motion; per-cycle twist in the body frame, the camera's axes at the run's first frame
carried along by the tracked heading; SI units, as ``gaits learn``). ``--json`` prints
exactly ``{"runs": [{"source", "states", "cycles", "mean": [dx, dy, dtheta], "cov",
"per_cycle": [[dx, dy, dtheta], ...]}]}``; without it, a table.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from agents.gaits.gait_cycles import gait_cycles
from agents.gaits.learn import LearnError
from agents.gaits.marker_tours import check_robot_file
from agents.gaits.marker_tracks import TrackError

__all__ = ["RUN_KEYS", "characterize_runs", "characterize_runs_main"]

RUN_KEYS = ("source", "states", "cycles", "mean", "cov", "per_cycle")


def characterize_runs(files, robot, say=lambda _t: None) -> list:
    """The :class:`agents.gaits.gait_cycles.GaitCycles` of every file, checked to be
    ``robot``'s (a clear error naming the file otherwise)."""
    if not files:
        raise LearnError("no --gait-npz files given")
    out = []
    for k, f in enumerate(files):
        check_robot_file(f, robot)
        if robot.limbs == 4:
            raise LearnError(
                f"{f}: --gait-npz reads the marker files with time stamps (three_limb/"
                "gait_runs); the four-limb raw gait runs carry no states to cut by"
            )
        try:
            g = gait_cycles(f, robot)
        except TrackError as e:
            raise LearnError(str(e)) from None
        say(
            f"[{k + 1}/{len(files)}] {f}: gait {g.gait} ({' '.join(map(str, g.states))}) on "
            f"{g.surface}: {g.cycles} cycles, clock {g.period:.4f} s a state"
        )
        out.append(g)
    return out


def to_json(runs) -> dict:
    """The ``--json`` document: exactly the keys of ``RUN_KEYS`` per run."""
    return {"runs": [{k: g.to_json()[k] for k in RUN_KEYS} for g in runs]}


def format_runs(runs) -> str:
    """A table: per run the mean and standard deviation per cycle (cm, deg)."""
    head = f"{'run':<28} {'states':<10} {'cycles':>6} {'dx cm':>12} {'dy cm':>12} {'dth deg':>13}"
    lines = [head, "-" * len(head)]
    for g in runs:
        m, sd = g.mean, g.per_cycle.std(axis=0, ddof=1)
        name = Path(g.source).parent.name + "/" + Path(g.source).name
        lines.append(
            f"{name:<28} {' '.join(map(str, g.states)):<10} {g.cycles:>6} "
            f"{m[0] * 100:>6.2f} ±{sd[0] * 100:<4.2f} {m[1] * 100:>6.2f} ±{sd[1] * 100:<4.2f} "
            f"{math.degrees(m[2]):>6.2f} ±{math.degrees(sd[2]):<5.2f}"
        )
    lines.append("per cycle, body frame of the cycle's start (y up); ± one standard deviation")
    return "\n".join(lines)


def characterize_runs_main(args, robot) -> int:
    """The command's ``--gait-npz`` branch."""

    def say(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    try:
        runs = characterize_runs(args.gait_npz, robot, say)
    except LearnError as e:
        print(f"terresoro gaits characterize: error: {e}", file=sys.stderr)
        return 2
    if args.json:
        sys.stdout.write(json.dumps(to_json(runs)) + "\n")
    else:
        print(format_runs(runs))
    return 0
