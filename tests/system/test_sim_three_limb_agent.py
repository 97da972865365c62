"""`terresoro sim --robot-kind terresoro3` on a real router: the body follows three-limb
limb states on its 8-state model, a state the robot does not have is dropped and counted,
and the frames show six markers."""

from __future__ import annotations

import subprocess

import numpy as np
from support import ROOT, terresoro_cmd, wait_until
from support.three_limb import synthetic_table

from agents.camera.markers import find_blobs
from common.bus import Bus
from common.config import CameraSection
from common.messages import Frame, LimbState, SimTruth


def test_three_limb_sim_agent_moves_and_renders_six_markers(router, bus_config, tmp_path):
    model = tmp_path / "t3.json"
    synthetic_table().save(model)
    bus = Bus(bus_config, agent=None)
    truths = bus.subscribe("sim/truth", queue=10000)
    frames = bus.subscribe("camera/frame", queue=4)
    proc = subprocess.Popen(
        terresoro_cmd("sim", "--connect", router.endpoint, "--robot-kind", "terresoro3",
                      "--model", str(model), "--world", "world1", "--speed", "10"),
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        first = wait_until(lambda: truths.get(timeout=0.2), timeout=30, what="first truth")
        assert isinstance(first, SimTruth)
        wait_until(lambda: any(a["agent"] == "sim" for a in bus.alive_agents()), 10)
        limbs = bus.publisher("sim/limbs")
        limbs.put(LimbState(state=12, source="test"))  # a four-limb state: dropped
        for s in [5, 1] * 6:  # T1 of the synthetic robot: about 4 mm along +x a cycle
            limbs.put(LimbState(state=s, source="test"))

        def moved():
            for t in truths.drain():
                if t.state == 1 and t.x > 0.215:
                    return t
            return None

        t = wait_until(moved, timeout=20, what="the body to move forward")
        assert abs(t.y - 0.3) < 0.02
        f = wait_until(lambda: frames.get(timeout=0.2), timeout=20, what="a frame")
        assert isinstance(f, Frame)
        img = np.frombuffer(f.data, np.uint8).reshape(f.height, f.width, 3)
        cam = CameraSection()
        blobs = find_blobs(img, cam.marker_hsv_low, cam.marker_hsv_high)
        assert len(blobs) in (5, 6)  # six markers, one may lie under the tether
    finally:
        proc.terminate()
        out, _ = proc.communicate(timeout=15)
        bus.close()
    assert proc.returncode == 0, out
    assert "robot terresoro3, model t3" in out
    assert "1 malformed limb states dropped" in out
