"""The sim agent through a real router: limb states in, truth, frames and collisions out."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
from support import ROOT, terresoro_cmd, wait_until

from agents.sim.model import load_model
from agents.sim.simulation import FramePacer
from common.bus import Bus
from common.messages import Event, Frame, LimbState, SimTruth


def test_frame_pacer_bounds_wall_rate():
    p = FramePacer(fps=30, speed=20, max_wall_fps=15)
    assert p.target_wall_fps == pytest.approx(15)
    assert p.sim_fps == pytest.approx(0.75)
    slow = FramePacer(fps=30, speed=0.5, max_wall_fps=15)
    assert slow.target_wall_fps == pytest.approx(15)
    assert FramePacer(fps=30, speed=1.0, max_wall_fps=15).target_wall_fps == pytest.approx(30)
    real = FramePacer(fps=30, speed=1.0, max_wall_fps=60)
    assert real.target_wall_fps == pytest.approx(30)
    t = 100.0
    n = sum(real.due(t + k * 0.001) for k in range(1000))  # one second in 1 ms ticks
    assert 29 <= n <= 31
    with pytest.raises(ValueError, match="speed"):
        FramePacer(speed=0)


def _start_sim(router, *extra):
    return subprocess.Popen(
        terresoro_cmd("sim", "--connect", router.endpoint, *extra),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def _stop(proc):
    proc.terminate()
    try:
        out, _ = proc.communicate(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate(timeout=5)
    return out


def test_sim_agent_moves_on_limb_states_and_renders(router, bus_config):
    bus = Bus(bus_config, agent=None)
    truths = bus.subscribe("sim/truth", queue=10000)
    frames = bus.subscribe("camera/frame", queue=4)
    events = bus.subscribe("events", queue=1000)
    proc = _start_sim(router, "--world", "world1", "--speed", "10", "--seed", "3")
    try:
        first = wait_until(lambda: truths.get(timeout=0.2), timeout=30, what="first truth")
        assert isinstance(first, SimTruth)
        np.testing.assert_allclose([first.x, first.y, first.theta], [0.2, 0.3, 0.0])
        alive = wait_until(lambda: any(a["agent"] == "sim" for a in bus.alive_agents()), 10)
        assert alive
        limbs = bus.publisher("sim/limbs")
        limbs.put_bytes(b"\x93not-a-map")  # malformed: counted and dropped
        for s in [3, 15, 1] * 4:  # four cycles of gait G
            limbs.put(LimbState(state=s, source="test"))

        def moved():
            for t in truths.drain():
                if t.state == 1 and t.x > 0.215:
                    return t
            return None

        t = wait_until(moved, timeout=20, what="the body to move forward")
        assert abs(t.y - 0.3) < 0.02 and t.collisions == 0
        f = wait_until(lambda: frames.get(timeout=0.2), timeout=20, what="a frame")
        assert isinstance(f, Frame) and (f.width, f.height, f.encoding) == (640, 480, "bgr8")
        img = np.frombuffer(f.data, np.uint8).reshape(480, 640, 3)
        assert img.std() > 5  # a scene, not a blank image
        started = [e for e in events.drain() if isinstance(e, Event) and e.kind == "sim_started"]
        assert started and started[0].data["target_wall_fps"] > 0
    finally:
        out = _stop(proc)
        bus.close()
    assert proc.returncode == 0, out
    assert "stopped after" in out
    assert "1 malformed limb states dropped" in out


def test_sim_agent_reports_collisions(router, bus_config, tmp_path):
    wall = tmp_path / "wall.toml"
    wall.write_text(
        'name = "wall"\nwidth = 1.0\nheight = 1.0\nstart = [0.2, 0.5, 0.0]\n'
        "goal = [0.8, 0.5]\n\n[[obstacle]]\ncx = 0.27\ncy = 0.5\nhalf_w = 0.01\n"
        "half_h = 0.3\n"
    )
    bus = Bus(bus_config, agent=None)
    events = bus.subscribe("events", queue=1000)
    truths = bus.subscribe("sim/truth", queue=100000)
    proc = _start_sim(router, "--world", str(wall), "--speed", "50", "--no-frames")
    try:
        wait_until(lambda: truths.get(timeout=0.2), timeout=30, what="first truth")
        limbs = bus.publisher("sim/limbs")
        for s in [3, 15, 1] * 20:  # gait G (T1) drives +x into the wall 4.5 cm ahead
            limbs.put(LimbState(state=s))
        hit = wait_until(
            lambda: next((e for e in events.drain() if e.kind == "collision"), None),
            timeout=30,
            what="a collision event",
        )
        assert hit.data["collisions"] >= 1
        r = load_model().body_radius
        assert 0.26 - r - 0.01 < hit.data["pose"][0] <= 0.26 - r + 1e-6  # against the wall
    finally:
        _stop(proc)
        bus.close()
