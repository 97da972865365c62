"""Which robot (description) a log is of, for the figures and the Foxglove export.

A log names no robot kind in its metadata; the simulator's ``sim_started`` event does (its
``data["robot"]``: ``terresoro4``, ``terresoro3``, or a description file's name). So:

- ``--robot-kind`` / an explicit kind wins (a log of the real robot has no sim event);
- else the kind of the first ``sim_started`` event of that Zenoh robot name;
- else the paper's four-limb robot (every log before other robots existed).
"""

from __future__ import annotations

import os
from collections.abc import Iterable

from common.robot import DEFAULT_ROBOT, RobotError, load_robot

__all__ = ["robot_kinds_of_log", "kind_of_events", "description_of"]


def kind_of_events(events: Iterable) -> str | None:
    """The robot kind of the first ``sim_started`` event among ``events`` (None: none)."""
    for e in events:
        if getattr(e, "kind", "") == "sim_started":
            kind = (getattr(e, "data", None) or {}).get("robot")
            if kind:
                return str(kind)
    return None


def robot_kinds_of_log(path: str | os.PathLike) -> dict[str, str]:
    """``{robot name: kind}`` of the ``sim_started`` events of the log (only the events'
    channels are read, so a log of frames is not decoded)."""
    from agents.recorder.log_reader import open_summary, read_messages
    from common.codec import decode_for_key
    from common.keys import base_topic
    from common.messages import MessageError

    keys = [c.topic for c in open_summary(path).channels.values()]
    keys = [k for k in keys if k.count("/") >= 2 and base_topic(k.split("/", 2)[2]) == "events"]
    out: dict[str, str] = {}
    if not keys:
        return out
    for m in read_messages(path, topics=keys):
        robot = m.key.split("/")[1]
        if robot in out:
            continue
        try:
            kind = kind_of_events([decode_for_key(m.key, m.payload)])
        except (MessageError, ValueError):
            continue
        if kind:
            out[robot] = kind
    return out


def description_of(kind: str | None, where: str = "the log"):
    """The :class:`common.robot.Robot` of ``kind`` (None: the paper's robot); a kind that
    is not a shipped robot nor a file here (a log recorded elsewhere) is refused with a
    ValueError saying to pass ``--robot-kind``."""
    try:
        return load_robot(kind or DEFAULT_ROBOT)
    except RobotError as e:
        raise ValueError(
            f"{where} is of robot {kind!r}, which is not known here ({e}); pass --robot-kind "
            "NAME|FILE"
        ) from None
