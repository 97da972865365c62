"""``terresoro plot`` and ``log export --foxglove`` of a three-limb run draw three limbs: the
robot kind from ``--robot-kind`` or the log's ``sim_started`` event; four limbs otherwise."""

from __future__ import annotations

import pytest

import agents.recorder.export as export
from agents.recorder.log_robot import robot_kinds_of_log
from agents.recorder.log_writer import LogWriter
from agents.recorder.plot import plot_file
from common import messages as m

T0 = 1_700_000_000.0


def _log(path, robot_kind: str | None):
    log = LogWriter(path)
    msgs = []
    if robot_kind:
        data = {"robot": robot_kind, "world": "world1", "speed": 20.0}
        msgs.append(m.Event(kind="sim_started", source="sim", data=data, stamp=T0))
    for k in range(5):
        msgs.append(m.Pose(x=0.2 + 0.05 * k, y=0.3, theta=0.1 * k, stamp=T0 + 1 + k))
    for msg in msgs:
        log.write(f"terresoro/r1/{msg.TOPIC}", msg.encode(), msg.stamp + 0.001)
    log.close()
    return path


def _limbs(fig) -> set[str]:
    ax = fig.axes[0]
    return {ln.get_gid() for ln in ax.lines if (ln.get_gid() or "").count("-limb-")}


def test_the_plot_draws_the_logs_robot(tmp_path):
    three = _log(tmp_path / "t3.mcap", "terresoro3")
    assert robot_kinds_of_log(three) == {"r1": "terresoro3"}
    got = _limbs(plot_file(three))
    assert got == {f"scene-{p}-limb-{k}" for p in ("start", "end") for k in (1, 2, 3)}
    four = _log(tmp_path / "t4.mcap", None)  # a log of before: the figure as it was
    assert robot_kinds_of_log(four) == {} and _limbs(plot_file(four)) == set()
    assert len(_limbs(plot_file(four, robot_kind="terresoro3"))) == 6  # --robot-kind
    with pytest.raises(ValueError, match="pass --robot-kind"):
        plot_file(_log(tmp_path / "x.mcap", "robot-from-elsewhere"))


def test_the_foxglove_export_draws_the_logs_robot(tmp_path, monkeypatch):
    seen = {}

    class Spy(export.ViewModel):
        def __init__(self, robot, ctx, **kw):
            super().__init__(robot, ctx, **kw)
            seen[robot] = self.limbs

    monkeypatch.setattr(export, "ViewModel", Spy)
    export.export_foxglove(_log(tmp_path / "t3.mcap", "terresoro3"), tmp_path / "t3.fox.mcap")
    assert seen == {"r1": 3}
    export.export_foxglove(_log(tmp_path / "t4.mcap", None), tmp_path / "t4.fox.mcap")
    assert seen == {"r1": 4}
    out = tmp_path / "t4b.fox.mcap"
    export.export_foxglove(tmp_path / "t4.mcap", out, robot_kind="terresoro3")
    assert seen == {"r1": 3}
