"""The scripts in ``examples/`` run for real, as a user would run them: against a real
``terresoro router``, poses published by the project's own bus, the real planner agent
answering a goal, and the shipped log for the plot.

The examples themselves import nothing of the project (``tests/unit/test_architecture.py``
checks that); here they run as their own processes with this interpreter.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import threading

import numpy as np
import pytest
from support import ROOT, stop_processes, terresoro_cmd, wait_until

from common.bus import Bus
from common.messages import Pose
from common.world import load_world

EXAMPLES = ROOT / "examples"
LOG = ROOT / "tests/data/supervisor_run.mcap"


def example(name: str, *args: str, cwd=ROOT) -> subprocess.Popen:
    """Start ``examples/NAME`` with ``args``, its output (both streams) in a pipe."""
    return subprocess.Popen(
        [sys.executable, str(EXAMPLES / name), *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def finish(proc: subprocess.Popen, timeout: float, what: str) -> str:
    """Wait for ``proc`` to exit by itself within ``timeout`` s; return its output."""
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        stop_processes([proc])
        pytest.fail(f"{what} did not finish in {timeout} s: {proc.stdout.read()}")
    return out


class PosePublisher:
    """Publishes a pose at ``rate`` Hz on the project's bus until stopped; pose k is
    ``(x0 + step k, y0, theta0)``, so that a printed x can name the pose it came from."""

    def __init__(self, bus: Bus, start, rate: float = 50.0, step: float = 0.0):
        self.pub = bus.publisher("pose")
        self.start = start
        self.step = step
        self.period = 1.0 / rate
        self.sent = 0
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        x0, y0, t0 = self.start
        while not self.stop.is_set():
            self.pub.put(Pose(x=x0 + self.step * self.sent, y=y0, theta=t0, source="test"))
            self.sent += 1
            self.stop.wait(self.period)  # the publishing rate, not a wait for anything

    def __enter__(self) -> PosePublisher:
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop.set()
        self.thread.join(timeout=5)


@pytest.mark.parametrize("name", ["follow_pose.py", "send_goal.py", "plot_error.py"])
def test_example_help(name, tmp_path):
    out = finish(example(name, "--help", cwd=tmp_path), 30, f"{name} --help")
    assert out.startswith("usage: "), out
    assert "python examples/" in out  # the docstring's how-to-run is the help text
    if name != "plot_error.py":
        assert "--connect" in out


def test_follow_pose_prints_poses_and_rate(router, bus_config):
    with (
        Bus(bus_config) as bus,
        PosePublisher(bus, (0.2, 0.3, 0.5), rate=50.0, step=0.001) as poses,
    ):
        proc = example("follow_pose.py", "--connect", router.endpoint, "--count", "40")
        out = finish(proc, 60, "follow_pose.py --count 40")
        assert poses.sent >= 40
    assert proc.returncode == 0, out
    lines = [line.split() for line in out.splitlines() if line.startswith("x ")]
    assert len(lines) == 40, out
    # "x 0.213 m   y 0.300 m   theta +0.500 rad   49.8 Hz"
    xs = [float(f[1]) for f in lines]
    assert all(0.2 - 1e-9 <= x <= 0.2 + 0.001 * poses.sent + 5e-4 for x in xs), out
    # Poses are sent reliable: every one arrives, in order, once (x grows by 1 mm a pose).
    assert np.allclose(np.diff(xs), 0.001, atol=2e-4), out
    assert all(f[4] == "0.300" and f[7] == "+0.500" for f in lines), out
    rate = float(lines[-1][9])  # over the last 30 arrivals
    assert 15.0 < rate < 150.0, out  # 50 Hz sent; wide for a loaded machine


def test_follow_pose_stops_on_ctrl_c(router, bus_config, tmp_path):
    log = tmp_path / "follow_pose.out"
    with Bus(bus_config) as bus, PosePublisher(bus, (0.2, 0.3, 0.5), rate=20.0):
        with log.open("w") as out:
            # As from a terminal: SIGINT delivered (a background job of a shell ignores it).
            proc = subprocess.Popen(
                [sys.executable, str(EXAMPLES / "follow_pose.py"), "--connect", router.endpoint],
                stdout=out,
                stderr=subprocess.STDOUT,
                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
            )
            try:
                wait_until(lambda: "theta" in log.read_text(), timeout=30, what="a pose line")
                proc.send_signal(signal.SIGINT)
                assert proc.wait(timeout=10) == 0, log.read_text()
            finally:
                stop_processes([proc])
    assert "Traceback" not in log.read_text()


def test_send_goal_reports_the_supervisor_mode(router, bus_config):
    world = load_world("world1")
    planner = subprocess.Popen(
        terresoro_cmd("planner", "--connect", router.endpoint, "--world", "world1"),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        with Bus(bus_config) as bus, PosePublisher(bus, world.start, rate=10.0):
            statuses = bus.subscribe("supervisor/status")
            wait_until(
                lambda: statuses.get(timeout=0.1) is not None or planner.poll() is not None,
                timeout=60,
                what="the planner agent's first status",
            )
            assert planner.poll() is None, "the planner exited"
            gx, gy = (float(v) for v in world.goal)
            proc = example(
                "send_goal.py", f"{gx}", f"{gy}", "--radius", "0.05",
                "--connect", router.endpoint, "--timeout", "30",
            )  # fmt: skip
            out = finish(proc, 60, "send_goal.py")
    finally:
        codes = stop_processes([planner])
    assert proc.returncode == 0, out + planner.stdout.read()
    assert f"goal sent on terresoro/r1/goal: {{'x': {gx}, 'y': {gy}, 'radius': 0.05}}" in out
    reply = [line for line in out.splitlines() if line.startswith("supervisor: ")]
    assert len(reply) == 1, out
    mode = reply[0].split()[1].rstrip(",")
    assert mode in ("planning", "executing"), out
    if mode == "executing":  # planned from the start pose, so it has that pose
        d = float(np.hypot(world.start[0] - gx, world.start[1] - gy))
        assert f"{d:.3f} m from the goal" in reply[0], out
    assert codes == [0]


def test_plot_error_draws_the_shipped_run(tmp_path):
    import matplotlib.image

    png = tmp_path / "error.png"
    out = finish(example("plot_error.py", str(LOG), "-o", str(png)), 60, "plot_error.py")
    assert "178 statuses" in out and "last mode reached" in out, out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rgb = matplotlib.image.imread(png)[..., :3]
    assert rgb.shape[0] >= 300 and rgb.shape[1] >= 600
    ink = np.any(rgb < 0.9, axis=-1)  # anything not white: axes, text, lines
    assert 0.01 < ink.mean() < 0.5
    # Both curves are drawn: pixels in matplotlib's first two colours (C0 blue, C1 orange).
    for colour in ((0x1F, 0x77, 0xB4), (0xFF, 0x7F, 0x0E)):
        near = np.all(np.abs(rgb - np.array(colour) / 255.0) < 0.08, axis=-1)
        assert near.sum() > 200, colour
