"""``terresoro topics`` and ``echo --rate`` on a live bus: a router, two publishers."""

import json
import signal
import subprocess
import threading

import pytest
from support import ROOT, RouterProcess, terresoro_cmd, wait_until

from common.bus import Bus, BusConfig
from common.messages import Event, Pose


@pytest.fixture
def live_bus():
    """A router, poses at ~20 Hz and events from two agents, until the test ends."""
    router = RouterProcess().start()
    stop = threading.Event()

    def publish():
        with Bus(BusConfig(connect=[router.endpoint])) as bus:
            pose, events = bus.publisher("pose"), bus.publisher("events")
            i = 0
            while not stop.wait(0.05):
                pose.put(Pose(x=0.1, y=0.2, theta=0.0))
                events.put(Event(kind="tick", source=("planner", "sim")[i % 2]))
                i += 1

    t = threading.Thread(target=publish, daemon=True)
    t.start()
    try:
        yield router.endpoint
    finally:
        stop.set()
        t.join(10)
        router.stop()


def test_topics_lists_types_publishers_and_rates(live_bus):
    out = subprocess.run(
        terresoro_cmd("topics", "--connect", live_bus, "--duration", "2", "--json"),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    rows = {r["key"]: r for r in map(json.loads, out.stdout.splitlines())}
    pose, events = rows["terresoro/r1/pose"], rows["terresoro/r1/events"]
    assert pose["type"] == "Pose" and pose["publishers"] == 1
    assert 8 < pose["rate"] < 25 and pose["bandwidth"] > 8 * 40
    assert events["type"] == "Event" and events["publishers"] == 2
    table = subprocess.run(
        terresoro_cmd("topics", "--connect", live_bus, "--duration", "1"),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert "terresoro/r1/pose" in table.stdout and "Pose" in table.stdout


@pytest.mark.parametrize("flag, word", [("--hz", "average rate"), ("--bw", "B/s")])
def test_hz_and_bw_follow_one_key_until_interrupted(live_bus, flag, word):
    p = subprocess.Popen(
        terresoro_cmd("topics", flag, "pose", "--connect", live_bus),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        lines = []
        wait_until(
            lambda: lines.append(p.stdout.readline()) or word in lines[-1],
            timeout=30,
            what=f"a {flag} line",
        )
        assert lines[-1].startswith("terresoro/r1/pose: ")
        p.send_signal(signal.SIGINT)
        assert p.wait(timeout=10) == 0
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()


def test_echo_shows_the_rate_on_stderr(live_bus):
    out = subprocess.run(
        terresoro_cmd("echo", "pose", "--rate", "--duration", "2.5", "--connect", live_bus),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    assert all(json.loads(x)["key"] == "terresoro/r1/pose" for x in out.stdout.splitlines())
    assert "terresoro echo: terresoro/r1/pose: " in out.stderr and "msg/s" in out.stderr
