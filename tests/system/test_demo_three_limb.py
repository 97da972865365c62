"""`terresoro demo --robot-kind terresoro3` end to end: the three-limb robot (the synthetic
8-state model and hand-built library of ``support.three_limb``, and the shipped carpet
model and library with no other flag) reaches the easy world's goal through every real agent; the sim's limb states and the
board's gait states are three-limb states, the poses come from its six markers."""

from __future__ import annotations

import subprocess

import msgpack
from mcap.reader import make_reader
from support import ROOT, terresoro_cmd
from support.three_limb import hand_library, synthetic_table

EASY = """name = "easy"
description = "open floor, the goal 12 cm ahead"
width = 1.0
height = 1.0
start = [0.3, 0.5, 0.0]
goal = [0.42, 0.5]
goal_radius = 0.05
"""


def test_three_limb_demo_reaches_goal_of_easy_world(tmp_path):
    world = tmp_path / "easy.toml"
    world.write_text(EASY)
    table = synthetic_table()
    model, lib = tmp_path / "t3.json", tmp_path / "lib3.toml"
    table.save(model)
    hand_library(table).save(lib)
    out = tmp_path / "runs"
    res = subprocess.run(
        terresoro_cmd(
            "demo", "--world", str(world), "--robot-kind", "terresoro3", "--robot-model",
            str(model), "--gaits", str(lib), "--out", str(out), "--timeout", "120",
        ),
        cwd=ROOT, capture_output=True, text=True, timeout=180,
    )  # fmt: skip
    text = res.stdout + res.stderr
    assert res.returncode == 0, text
    assert "outcome:           reached the goal" in text
    assert "robot terresoro3, model t3" in text  # the sim's started event
    limbs, markers = set(), set()
    with open(out / "easy-seed0" / "run.mcap", "rb") as f:
        for _, ch, msg in make_reader(f).iter_messages():
            if ch.topic.endswith("/sim/limbs"):
                limbs.add(msgpack.unpackb(msg.data)["state"])
            elif ch.topic.endswith("/pose"):
                markers.add(len(msgpack.unpackb(msg.data).get("markers_px", [])))
    assert limbs and limbs <= set(range(1, 9)) and len(limbs) > 2
    assert markers == {6}


def test_three_limb_demo_with_no_other_flag_runs_the_real_carpet_model_and_library(tmp_path):
    """``demo --robot-kind terresoro3 --surface carpet``: the model learned from the carpet's
    real tours, the shipped carpet library, a v1 board; the run's figure has three limbs."""
    world = tmp_path / "easy.toml"
    world.write_text(EASY)
    out = tmp_path / "runs"
    res = subprocess.run(
        terresoro_cmd("demo", "--world", str(world), "--robot-kind", "terresoro3",
                      "--surface", "carpet", "--out", str(out), "--timeout", "120"),
        cwd=ROOT, capture_output=True, text=True, timeout=180,
    )  # fmt: skip
    text = res.stdout + res.stderr
    assert res.returncode == 0, text
    assert (
        "robot terresoro3, model terresoro3_carpet, gaits carpet (surface carpet), v1 board" in text
    )
    assert "outcome:           reached the goal" in text
    svg = tmp_path / "run.svg"
    plot = subprocess.run(
        terresoro_cmd("plot", str(out / "easy-seed0" / "run.mcap"), "-o", str(svg)),
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert plot.returncode == 0, plot.stderr
    assert svg.read_text().count('id="scene-start-limb-') == 3
