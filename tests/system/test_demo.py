"""`terresoro demo` end to end: every agent a real process on a real router, on an easy
world; the run reaches the goal and leaves a readable MCAP log."""

from __future__ import annotations

import subprocess

from mcap.reader import make_reader
from support import ROOT, terresoro_cmd

EASY = """name = "easy"
description = "open floor, the goal 12 cm ahead"
width = 1.0
height = 1.0
start = [0.3, 0.5, 0.0]
goal = [0.42, 0.5]
goal_radius = 0.05

[[obstacle]]
cx = 0.8
cy = 0.85
half_w = 0.05
half_h = 0.05
"""


def test_demo_reaches_goal_of_easy_world_and_records(tmp_path):
    world = tmp_path / "easy.toml"
    world.write_text(EASY)
    out = tmp_path / "runs"
    res = subprocess.run(
        terresoro_cmd(
            "demo", "--world", str(world), "--speed", "20", "--seed", "1",
            "--out", str(out), "--timeout", "90",
        ),
        cwd=ROOT, capture_output=True, text=True, timeout=150,
    )  # fmt: skip
    text = res.stdout + res.stderr
    assert res.returncode == 0, text
    assert "outcome:           reached the goal" in text
    assert "collisions:        0" in text
    assert "distance" in text and "re-plans" in text  # live progress lines
    # Every agent was stopped by us (no orphans, exit codes reported).
    stopped = next(line for line in text.splitlines() if line.startswith("terresoro demo: stopped"))
    for agent in ("actuator", "planner", "camera", "emulator", "sim", "recorder", "router"):
        assert agent in stopped
    mcap = out / "easy-seed1" / "run.mcap"
    with open(mcap, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topics = {ch.topic for ch in summary.channels.values()}
        counts = {
            summary.channels[k].topic: v
            for k, v in summary.statistics.channel_message_counts.items()
        }
    for t in ("pose", "plan", "gait/command", "gait/status", "supervisor/status", "sim/truth"):
        key = f"terresoro/r1/{t}"
        assert key in topics, (key, sorted(topics))
        assert counts[key] > 0
    assert counts["terresoro/r1/pose"] > 10
    import cv2

    figure = cv2.imread(str(out / "easy-seed1" / "run.png"))
    assert figure is not None and figure.shape == (672, 1920, 3)
    # The same run with Foxglove's schemas: every pose shown, the scene drawn.
    with open(out / "easy-seed1" / "run.foxglove.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
        shown = {
            summary.channels[k].topic: v
            for k, v in summary.statistics.channel_message_counts.items()
        }
        schemas = {s.name for s in summary.schemas.values()}
    assert shown["/r1/pose"] == counts["terresoro/r1/pose"]
    assert shown["/r1/scene/world"] >= 1 and shown["/r1/scene/plan"] >= 1
    assert {"foxglove.SceneUpdate", "foxglove.PoseInFrame", "foxglove.FrameTransforms"} <= schemas


def _processes_mentioning(text: str) -> list[str]:
    import os

    found = []
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as f:
                cmd = f.read().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if text in cmd:
            found.append(f"{pid}: {cmd}")
    return found


def test_demo_ctrl_c_stops_every_agent(tmp_path):
    import re
    import signal

    from support import wait_until

    out = tmp_path / "runs"
    proc = subprocess.Popen(
        terresoro_cmd("demo", "--world", "world1", "--out", str(out), "--timeout", "120"),
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    lines = []
    try:
        # Wait until the loop runs (a progress line), then press Ctrl-C.
        for line in proc.stdout:
            lines.append(line)
            if line.startswith("[") and "executing" in line:
                break
        text = "".join(lines)
        endpoint = re.search(r"router (tcp/127\.0\.0\.1:\d+)", text).group(1)
        assert len(_processes_mentioning(endpoint)) >= 6, text
        proc.send_signal(signal.SIGINT)
        rest, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    text += rest
    assert "interrupted (Ctrl-C)" in text, text
    wait_until(lambda: not _processes_mentioning(endpoint), timeout=20, what="no agent left")
    assert (out / "world1-seed0" / "run.mcap").stat().st_size > 0
