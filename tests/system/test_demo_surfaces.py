"""`terresoro demo` on a world of two surfaces (issue 22) through every real agent and the
bus: the planner agent plans with every surface's library, identifies the surface after
each gait cycle and publishes it on `surface`; the recorder records it; the run's Foxglove
export carries it; a confident change comes with its event and a re-plan.

Needs the shipped surface worlds and the four-limb per-surface library (issue 22's
worlds and simulator) and the planner across surfaces: skipped, saying which, without."""

from __future__ import annotations

import subprocess

import msgpack
import pytest
from mcap.reader import make_reader
from support import ROOT, terresoro_cmd

from agents.planner.planner import Planner
from common.gaits import load_libraries

WORLD = ROOT / "worlds" / "strip4.toml"
GAITS = ROOT / "gaits" / "terresoro4_surfaces.toml"


def _messages(path):
    with open(path, "rb") as f:
        for _, ch, msg in make_reader(f).iter_messages():
            yield ch.topic, msg.data


def test_demo_on_a_strip_identifies_publishes_records_and_replans(tmp_path):
    missing = [str(p.relative_to(ROOT)) for p in (WORLD, GAITS) if not p.is_file()]
    if missing:
        pytest.skip(f"issue 22's surface worlds and library are not in this tree: {missing}")
    if not hasattr(Planner, "library_for"):
        pytest.skip("the planner across surfaces (issue 22) is not in this tree")
    out = tmp_path / "runs"
    res = subprocess.run(
        terresoro_cmd(
            "demo", "--world", str(WORLD), "--gaits", str(GAITS), "--out", str(out),
            "--timeout", "150", "--quiet",
        ),
        cwd=ROOT, capture_output=True, text=True, timeout=240,
    )  # fmt: skip
    text = res.stdout + res.stderr
    assert res.returncode == 0, text
    run = out / "strip4-seed0"
    surfaces, changes, plans, statuses = [], [], [], set()
    for topic, data in _messages(run / "run.mcap"):
        if topic == "terresoro/r1/surface":
            surfaces.append(msgpack.unpackb(data))
        elif topic.startswith("terresoro/r1/events"):  # events/<agent> (the sender in the key)
            e = msgpack.unpackb(data)
            if e["kind"] == "surface_changed":
                changes.append(e)
        elif topic == "terresoro/r1/plan":
            plans.append(msgpack.unpackb(data))
        elif topic == "terresoro/r1/supervisor/status":
            statuses.add(msgpack.unpackb(data).get("surface", ""))
    assert len(surfaces) > 20, text
    names = set(load_libraries(GAITS).surfaces)  # every surface of the file, no other
    assert {"default", "slippery", "lopsided"} <= names
    assert all(set(s["probabilities"]) == names for s in surfaces)
    assert {s["map_surface"] for s in surfaces} >= {"default", "slippery"}
    # the strip is crossed: the robot is identified on it, with the event and a re-plan
    assert any(c["data"]["to"] == "slippery" for c in changes), changes
    assert any(p["reason"] == "surface_changed" for p in plans)
    assert all(len(p.get("surfaces", [])) == len(p["steps"]) for p in plans if p["steps"])
    assert statuses >= {"default"} and "" not in statuses
    exported = [t for t, _ in _messages(run / "run.foxglove.mcap") if t == "/r1/surface"]
    assert len(exported) == len(surfaces)
