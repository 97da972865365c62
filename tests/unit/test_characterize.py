"""Gait characterization: pose interpolation, per-cycle motions, and a run through the bus
(sim + firmware emulator + actuator bridge as real processes)."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
from support import ROOT, free_port, stop_processes, terresoro_cmd, wait_until

from agents.gaits.characterize import CycleMeter, PoseBuffer, measured_gait
from common import se2
from common.bus import Bus
from common.gaits import load_library


def test_pose_buffer_interpolates_on_the_geodesic():
    buf = PoseBuffer()
    buf.add(1.0, (0.0, 0.0, 0.0))
    buf.add(2.0, (0.1, 0.0, 0.2))
    buf.add(1.5, (9.0, 9.0, 0.0))  # out of order: ignored
    mid = buf.at(1.5)
    np.testing.assert_allclose(mid, se2.exp(se2.log([0.1, 0.0, 0.2]) * 0.5))
    assert buf.at(0.5) is None and buf.at(2.5) is None
    np.testing.assert_allclose(buf.at(2.0), [0.1, 0.0, 0.2], atol=1e-12)


def test_cycle_meter_skips_chunk_boundaries_and_measures_period():
    g = load_library()["G"]
    m = CycleMeter()
    pose, clock = np.zeros(3), 0.0
    for chunk in range(3):
        if chunk:
            clock += 0.7  # the bridge's turnaround between chunks
            m.add(chunk, "start", clock, pose)
        for _ in range(5):
            pose = se2.compose(pose, g.mean)
            clock += 1.35
            m.add(chunk, "end", clock, pose)
    mot = m.motions()
    assert len(mot) == 4 + 5 + 5
    np.testing.assert_allclose(mot, np.tile(g.mean, (14, 1)), atol=1e-12)
    assert m.period() == pytest.approx(1.35)
    with pytest.raises(ValueError, match="at least 2"):
        measured_gait(g, mot[:1], 1.35, "x")


@pytest.mark.system
def test_characterize_through_the_bus(router, bus_config, tmp_path):
    ep = router.endpoint
    board = free_port()
    lib = tmp_path / "lib.toml"
    lib.write_text((ROOT / "gaits/published.toml").read_text())
    procs = []

    def start(*args):
        p = subprocess.Popen(
            terresoro_cmd(*args, "--connect", ep), cwd=ROOT,
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        )  # fmt: skip
        procs.append(p)
        return p

    bus = Bus(bus_config, agent=None)
    try:
        start("sim", "--world", "world1", "--speed", "20", "--no-frames")
        start(
            "actuator", "emulate", "--dialect", "legacy", "--listen", f"127.0.0.1:{board}",
            "--speed", "20", "--publish-limbs",
        )  # fmt: skip
        wait_until(lambda: any(a["agent"] == "emulator" for a in bus.alive_agents()), 30)
        start("actuator", "--port", f"socket://127.0.0.1:{board}", "--dialect", "legacy")
        out = tmp_path / "measured.toml"
        res = subprocess.run(
            terresoro_cmd(
                "gaits", "characterize", "--connect", ep, "--gait", "T1", "--cycles", "24",
                "--chunk", "8", "--library", str(lib), "--out", str(out), "--poses", "truth",
                "--speed", "20", "--timeout", "90", "--record", str(tmp_path / "char.mcap"),
            ),
            cwd=ROOT, capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        assert res.returncode == 0, res.stdout + res.stderr
        assert "24/24 cycles" in res.stdout
        g = load_library(out)["G"]
        pub = load_library()["G"]
        assert g.cycles_measured == 23  # 24 cycles minus the first chunk's first
        sd = np.sqrt(np.diag(pub.cov))
        assert np.all(np.abs(g.mean - pub.mean) < 2 * sd)  # the sim runs the library's gait
        assert 1.0 < g.period < 2.0
        assert load_library(out)["B"].cycles_measured == 0  # the others are untouched
        # The run was recorded: the commands, the statuses and the poses.
        from mcap.reader import make_reader

        with open(tmp_path / "char.mcap", "rb") as f:
            summ = make_reader(f).get_summary()
        topics = {c.topic for c in summ.channels.values()}
        for t in ("gait/command", "gait/status", "sim/truth"):
            assert f"terresoro/r1/{t}" in topics
    finally:
        stop_processes(procs)
        bus.close()
