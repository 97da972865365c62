"""The completed cycles of a run, for ``terresoro gaits identify``: ``(gait, states,
motion)`` per cycle, motion ``[dx, dy, dtheta]`` (m, m, rad) in the body frame of the
cycle's start.

- A raw three-limb gait run ``.npz`` (``three_limb/gait_runs/<surface>/gait_X_L.npz``): cut
  by :func:`agents.gaits.gait_cycles.gait_cycles` (the clock fitted to the motion); or
  runs joined end to end in that layout (:mod:`agents.gaits.identify_join`), each part cut
  on its own clock.
- ``gaits characterize --gait-npz ... --json`` output: its runs' ``per_cycle`` taken end to
  end, in the order given (a run that joins several surfaces' runs; the motion per cycle is
  in the body frame, so moving the second part to continue from the first's last pose
  changes none of it).
- A recorded MCAP run: the gait commands (``gait/command``: a command's states by
  ``command_id``), the bridge's ``gait/status`` of kind ``cycle`` (a cycle's end) and the
  poses (``pose``): the pose at each cycle end interpolated at the status' stamp, a cycle's
  motion ``g_{k-1}^-1 g_k`` between two ends of the same command (the first cycle of a
  command only when the command before ran the same states: else it holds the change of
  gait).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from agents.gaits.characterize import PoseBuffer
from agents.gaits.gait_cycles import gait_cycles
from agents.gaits.identify import IdentifyError
from agents.gaits.identify_join import is_joined, joined_cycles
from agents.gaits.marker_tracks import TrackError
from common import se2

__all__ = ["read_cycles"]


def _npz_cycles(path: Path, robot) -> list:
    if robot.limbs == 4:
        raise IdentifyError(
            f"{path}: a raw gait run .npz is the three-limb robot's layout: pass --limbs 3"
        )
    try:
        with np.load(path) as data:
            meta = json.loads(str(data["meta"])) if "meta" in data.files else None
        if is_joined(meta):  # runs joined end to end (agents.gaits.identify_join)
            return [(g, st, m) for g, st, per in joined_cycles(path, robot) for m in per]
        g = gait_cycles(path, robot)
    except (TrackError, KeyError, ValueError, OSError) as e:
        raise IdentifyError(f"{path}: not a raw gait run ({e})") from None
    return [(g.gait, g.states, m) for m in g.per_cycle]


def _json_cycles(path: Path) -> list:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        runs = data["runs"]
        out = []
        for k, r in enumerate(runs):
            stem = Path(str(r.get("source", f"run{k + 1}"))).stem
            got = re.fullmatch(r"gait_([A-Za-z0-9]+)_.*", stem)
            name = str(r.get("gait") or (got.group(1) if got else stem))
            out += [
                (name, tuple(int(s) for s in r["states"]), np.asarray(m, float))
                for m in r["per_cycle"]
            ]
    except (json.JSONDecodeError, KeyError, TypeError, AttributeError, ValueError) as e:
        raise IdentifyError(
            f"{path}: as RUN a JSON file must be `gaits characterize --gait-npz ... --json` "
            f"output (runs with states and per_cycle): {type(e).__name__}: {e}"
        ) from None
    return out


def _mcap_cycles(path: Path, robot_id: str, say) -> list:
    from agents.recorder.log_reader import LogError, read_messages
    from common.codec import decode_for_key
    from common.keys import topic_of

    poses, commands, ends = PoseBuffer(maxlen=10**9), {}, []
    try:
        for n, m in enumerate(read_messages(path)):
            if n and n % 50000 == 0:
                say(f"{path}: {n} messages read")
            topic = topic_of(m.key)
            if topic not in ("pose", "gait/command", "gait/status"):
                continue
            msg = decode_for_key(m.key, m.payload)
            if topic == "pose":
                poses.add(float(msg.stamp), (msg.x, msg.y, msg.theta))
            elif topic == "gait/command":
                commands[int(msg.command_id)] = (str(msg.gait), tuple(int(s) for s in msg.states))
            elif str(getattr(msg.kind, "value", msg.kind)) in ("cycle", "accepted"):
                ends.append(
                    (
                        int(msg.command_id),
                        str(getattr(msg.kind, "value", msg.kind)),
                        float(msg.stamp),
                    )
                )
    except LogError as e:
        raise IdentifyError(str(e)) from None
    out, prev, last_states = [], None, None
    for cid, kind, stamp in ends:
        gait, states = commands.get(cid, ("", ()))
        pose = poses.at(stamp)
        if kind == "accepted":
            same = last_states == states
            last_states = states
            prev = (cid, pose) if same and pose is not None else None
            continue
        if pose is None:
            prev = None
            continue
        if prev is not None and prev[0] == cid and states:
            out.append((gait, states, se2.between(prev[1], pose)))
        prev = (cid, pose)
    if not out:
        raise IdentifyError(
            f"{path}: no completed cycle with poses around it (needs the topics pose, "
            f"gait/command and gait/status of robot {robot_id!r})"
        )
    return out


def read_cycles(path: str | Path, robot, robot_id: str = "r1", say=lambda _t: None) -> list:
    """The completed cycles of the run in ``path`` (module docstring)."""
    p = Path(path)
    if not p.is_file():
        raise IdentifyError(f"RUN {p}: no such file")
    head = p.read_bytes()[:8]
    if head.startswith(b"\x89MCAP"):
        return _mcap_cycles(p, robot_id, say)
    if head.startswith(b"PK"):
        return _npz_cycles(p, robot)
    if head.lstrip().startswith(b"{"):
        return _json_cycles(p)
    raise IdentifyError(
        f"RUN {p}: neither a recorded MCAP run, a raw gait run .npz, nor `gaits characterize "
        "--json` output (a gait library is given with --models SURFACE=FILE)"
    )
