"""``terresoro gaits discover --sim`` on any robot: the three-limb robot on a surface (56
edges, R and T1..T3, a library that names its robot and surface), and a broken limb on both
robots (the simulated body ignores it; the discovered gaits never curl it and still move)."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
from support import ROOT, terresoro_cmd

from common.gaits import load_library
from common.primitives import load_primitives
from common.robot import state_bits


def _discover(out, *extra, timeout=300):
    cmd = terresoro_cmd(
        "gaits", "discover", "--sim", "--speed", "50", "--out", str(out), "--repeats", "3",
        "--cycles", "6", "--chunk", "3", *extra,
    )  # fmt: skip
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return res.stdout


def test_discover_on_the_three_limb_robot_on_carpet(tmp_path):
    out = tmp_path / "d3"
    text = _discover(out, "--robot-kind", "terresoro3", "--surface", "carpet")
    assert "Euler tours of 56 edges" in text and "R, T1..T3" in text
    assert "cross-validation over 3 tours" in text
    prim = load_primitives(out / "primitives.json")
    assert prim.n_states == 8 and prim.n.tolist() == [3] * 56
    lib = load_library(out / "library.toml")
    assert (lib.robot, lib.surface) == ("terresoro3", "carpet")
    assert sorted(lib.gaits) == ["R", "T1", "T2", "T3"]
    for g in lib.gaits.values():
        assert g.cycles_measured == 5 and all(1 <= s <= 8 for s in g.states)
    state = json.loads((out / "discover.json").read_text())
    assert state["options"]["robot_kind"] == "terresoro3"
    assert (out / "discover.png").stat().st_size > 50_000
    assert "--robot-kind terresoro3 --surface carpet" in text  # how to use it


@pytest.mark.parametrize(("kind", "limb"), [("terresoro3", 1), ("terresoro4", 3)])
def test_discover_with_a_broken_limb_never_curls_it_and_still_moves(tmp_path, kind, limb):
    out = tmp_path / "broken"
    text = _discover(out, "--robot-kind", kind, "--broken-limb", str(limb))
    assert f"limb {limb} broken" in text
    lib = load_library(out / "library.toml")
    n = 3 if kind == "terresoro3" else 4
    for g in lib.gaits.values():
        assert all(state_bits(s, n)[limb - 1] == 0 for s in g.states), (g.name, g.states)
    moved = [float(np.hypot(*lib[f"T{k + 1}"].mean[:2])) for k in range(n)]
    assert min(moved) > 0.001, moved  # every translation gait goes somewhere (> 1 mm a cycle)
    assert abs(lib["R"].mean[2]) > np.radians(1.0)
