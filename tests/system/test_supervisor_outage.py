"""A supervisor that falls silent and comes back, on one host under `terresoro up` (loopback).

The planner is frozen with SIGSTOP (a hung process, or its host's network gone for a few
seconds: either way the bridge hears no status) while a v1 board runs a gait: the bridge's
watchdog stops the board at once and reports the command ``stopped`` with ``stop_cause``
``supervisor_lost``. After SIGCONT the supervisor hears that status, re-plans from the
measured pose (``recovery``) and the robot moves again with no agent restarted. (The same
status used to latch the supervisor until a new goal: the robot stayed stopped for good.)
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import threading
import time

import pytest
from support import ROOT, free_port, limb_changes, terresoro_cmd, wait_until

from common.bus import Bus, BusConfig
from common.messages import Event, Plan

pytestmark = pytest.mark.slow

SPEED = 6.0


def _deployment(port: int, board: int) -> str:
    return f"""
robot = "r5"
log_dir = "logs"
[hosts.lab]
router = true
port = {port}
[hosts.lab.agents.sim]
args = ["--world", "world1", "--speed", "{SPEED:g}", "--seed", "1", "--publish-world"]
[hosts.lab.agents.camera]
args = ["--source", "bus"]
[hosts.lab.agents.planner]
args = ["--world", "world1", "--goal", "0.6,0.3"]
[hosts.lab.agents.emulator]
command = ["actuator", "emulate"]
args = ["--dialect", "v1", "--listen", "127.0.0.1:{board}", "--speed", "{SPEED:g}",
        "--publish-limbs", "--log-limbs"]
[hosts.lab.agents.actuator]
args = ["--port", "socket://127.0.0.1:{board}", "--dialect", "v1"]
# The board wants a heartbeat every heartbeat_timeout s of its own clock, here 6x fast.
set = ["actuator.heartbeat_timeout={2.0 * SPEED:g}"]
"""


def _poll(pred, seconds: float) -> bool:
    """Whether ``pred`` comes true within ``seconds`` (polled; False once they are up)."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.02)
    return bool(pred())


@pytest.mark.timeout(240)
def test_a_frozen_supervisor_stops_a_v1_robot_and_resumes_it_by_re_planning(tmp_path):
    port, board = free_port(), free_port()
    path = tmp_path / "deployment.toml"
    path.write_text(_deployment(port, board))
    up = subprocess.Popen(
        terresoro_cmd("up", str(path), "--host", "lab"),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(up.stdout), daemon=True).start()
    limbs = tmp_path / "logs/lab/emulator.log"
    planner_pid = 0
    try:
        with Bus(BusConfig(connect=[f"tcp/127.0.0.1:{port}"], robot="r5", wait=True)) as bus:
            events: list[Event] = []
            plans: list[Plan] = []
            bus.subscribe("events", events.append)
            bus.subscribe("plan", plans.append)
            wait_until(lambda: len(limb_changes(limbs)) >= 3, timeout=90, what="robot moving")
            planner_pid = int(re.search(r"started planner \(pid (\d+)\)", "".join(lines))[1])
            # Freeze it while a command runs: between two commands the bridge has nothing to
            # stop (its watchdog stays quiet), so thaw and try again then.
            for _ in range(5):
                wait_until(lambda: time.time() - max(limb_changes(limbs)) < 0.05, timeout=30)
                os.kill(planner_pid, signal.SIGSTOP)
                frozen = time.time()
                try:
                    tripped = _poll(lambda: any(e.kind == "watchdog" for e in events), 3.0)
                    if tripped:
                        # v1: the board's stop at once; no limb change while we are unheard.
                        # The outage lasts this long: wall time is the point here.
                        time.sleep(max(0.0, frozen + 2.5 - time.time()))
                        rest = limb_changes(limbs)
                finally:
                    os.kill(planner_pid, signal.SIGCONT)
                resumed = time.time()
                if tripped:
                    break
            else:
                pytest.fail("the watchdog never tripped in 5 freezes of the planner")
            assert [t for t in rest if t > frozen + 1.5] == [], "the robot moved while unheard"
            ev = wait_until(
                lambda: [e for e in events if e.kind == "bridge_lost_us"],
                timeout=10,
                what="the supervisor hearing the bridge's supervisor_lost stop",
            )
            assert "re-planning from the measured pose" in ev[0].message
            wait_until(
                lambda: [p for p in plans if p.reason == "recovery" and p.stamp > resumed - 1],
                timeout=10,
                what="a recovery plan",
            )
            wait_until(
                lambda: sum(t > resumed for t in limb_changes(limbs)) >= 3,
                timeout=20,
                what="the robot moving again",
            )
    finally:
        if planner_pid:
            try:
                os.kill(planner_pid, signal.SIGCONT)
            except ProcessLookupError:
                pass
        up.send_signal(signal.SIGTERM)
        code = up.wait(timeout=30)
    text = "".join(lines)
    assert "restarting in" not in text, text
    assert code == 0
