"""``terresoro topics`` (what ``ros2 topic list/hz/bw`` give a ROS user), ``echo --rate``
and ``terresoro --version``: the counting, in-process."""

from __future__ import annotations

import importlib.metadata
import subprocess

import msgpack
import pytest
from support import ROOT

from agents.cli import main
from agents.cli.topic_stats import TopicStats
from common.messages import Event, Pose


def _pose(seq):
    return Pose(x=0, y=0, theta=0, seq=seq, stamp=1.0).encode()


def test_rates_bandwidth_types_and_publishers():
    st = TopicStats()
    for i in range(31):  # 30 Hz for 1 s, two publishers numbering their own poses
        t = 100 + i / 30
        st.add("terresoro/r1/pose", _pose(i), t)
        st.add("terresoro/r1/pose", _pose(1000 + i), t + 0.001)
    for i in range(11):  # 10 Hz, events from two agents (told apart by source)
        ev = Event(kind="info", message="x", source=("planner", "sim")[i % 2], seq=i // 2)
        st.add("terresoro/r1/events", ev.encode(), 100 + i / 10)
    st.add("other/raw", b"\x01\x02\x03", 100.5)
    rows = {r["key"]: r for r in st.rows()}
    pose = rows["terresoro/r1/pose"]
    assert pose["type"] == "Pose" and pose["publishers"] == 2 and pose["messages"] == 62
    assert pose["rate"] == pytest.approx(61 / (1 + 0.001), rel=1e-6)
    size = len(_pose(5))
    assert pose["bandwidth"] == pytest.approx(62 * size / (1 + 0.001), rel=0.05)
    assert rows["terresoro/r1/events"]["publishers"] == 2
    assert rows["terresoro/r1/events"]["type"] == "Event"
    assert rows["other/raw"]["type"] == "raw" and rows["other/raw"]["rate"] == 0.0
    assert list(rows) == sorted(rows)


def test_hz_statistics_of_one_key():
    st = TopicStats()
    for i in range(21):
        st.add("terresoro/r1/pose", _pose(i), 10 + i * 0.05)
    hz = st.hz("terresoro/r1/pose")
    assert hz["rate"] == pytest.approx(20.0) and hz["min"] == pytest.approx(0.05)
    assert hz["max"] == pytest.approx(0.05) and hz["std"] == pytest.approx(0.0, abs=1e-9)
    assert st.hz("terresoro/r1/none") is None


def test_unnumbered_messages_are_one_publisher():
    st = TopicStats()
    for i in range(3):
        st.add("terresoro/r1/goal", msgpack.packb({"x": 1, "y": 2}), float(i))
    assert st.rows()[0]["publishers"] == 1


def test_version_names_zenoh_and_the_commit(capsys):
    with pytest.raises(SystemExit):
        main(["--version"])
    out = capsys.readouterr().out
    assert f"zenoh {importlib.metadata.version('eclipse-zenoh')}" in out
    commit = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    if commit:
        assert commit in out
