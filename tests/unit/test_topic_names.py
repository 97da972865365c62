"""One way to name a topic (issue 24): every command takes the short name (``pose``,
``supervisor/status``; the robot from ``--robot``) and the full key expression, alike."""

from __future__ import annotations

import json

import pytest

from agents.cli import build_parser, bus_commands, main
from agents.recorder.log_writer import LogWriter
from common.keys import resolve_topic
from common.messages import Pose, SupervisorStatus


def test_short_names_get_the_robot_and_full_keys_stay():
    assert resolve_topic("supervisor/status", "r3") == "terresoro/r3/supervisor/status"
    assert resolve_topic("gait/*") == "terresoro/r1/gait/*"
    assert resolve_topic("/pose", "r2") == "terresoro/r2/pose"
    assert resolve_topic("pose", "*") == "terresoro/*/pose"
    for full in ("terresoro/r9/pose", "terresoro/**", "**", "*/r1/pose"):
        assert resolve_topic(full, "r3") == full
    with pytest.raises(ValueError, match="robot id"):
        resolve_topic("pose", "bad robot")
    with pytest.raises(ValueError, match="empty"):
        resolve_topic(" ")


class _FakeBus:
    def __init__(self):
        self.keys = []

    def subscribe_any(self, key, on_item, on_error=None):
        self.keys.append(key)

    def close(self):
        pass


@pytest.mark.parametrize(
    "argv, key",
    [
        (["supervisor/status"], "terresoro/r1/supervisor/status"),
        (["supervisor/status", "--robot", "r4"], "terresoro/r4/supervisor/status"),
        (["terresoro/r4/supervisor/status"], "terresoro/r4/supervisor/status"),
    ],
)
def test_echo_takes_the_short_name(monkeypatch, argv, key):
    bus = _FakeBus()
    monkeypatch.setattr(bus_commands, "_bus", lambda args, agent: bus)
    assert main(["echo", *argv, "--duration", "0.01"]) == 0
    assert bus.keys == [key]


@pytest.fixture
def small_log(tmp_path):
    path = tmp_path / "a.mcap"
    log = LogWriter(path)
    for i in range(3):
        log.write("terresoro/r1/pose", Pose(x=i, y=0, theta=0, stamp=1.0 + i).encode(), 1.0 + i)
        st = SupervisorStatus(mode="idle", stamp=1.0 + i).encode()
        log.write("terresoro/r1/supervisor/status", st, 1.0 + i)
    log.close()
    return path


def test_replay_takes_the_short_name(small_log, capsys):
    # The filters pass (the log has the key); it then fails only for want of a router.
    code = main(
        ["replay", str(small_log), "--topics", "supervisor/status", "--connect", "tcp/127.0.0.1:1"]
    )
    err = capsys.readouterr().err
    assert code == 2 and "no recorded key passes" not in err and "router" in err


def test_log_cat_takes_both_names_alike(small_log, capsys):
    outs = []
    for name in ("supervisor/status", "terresoro/r1/supervisor/status"):
        assert main(["log", "cat", str(small_log), "--topics", name, "--robot", "r1"]) == 0
        outs.append([json.loads(x)["key"] for x in capsys.readouterr().out.splitlines()])
    assert outs[0] == outs[1] == ["terresoro/r1/supervisor/status"] * 3
    assert main(["log", "cat", str(small_log), "--topics", "pose", "--robot", "r2"]) == 0
    assert capsys.readouterr().out == ""  # --robot r2: robot r1's pose is not asked for


def test_record_takes_the_short_name():
    from agents.recorder.cli import _recorder_settings

    args = build_parser().parse_args(["record", "pose", "--robot", "r2", "--exclude", "events"])
    _, s = _recorder_settings(args)
    assert s.topics == ["terresoro/r2/pose"] and "terresoro/r2/events" in s.exclude
