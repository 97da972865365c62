"""``terresoro eval`` and ``terresoro demo`` on the three-limb robot: the robot kind reaches
the simulated body, the renderer, the localizer and every agent the demo starts; a model or
a library of another robot is refused before any run.

The per-surface models and libraries of the three-limb robot are other engineers' work; the
synthetic table and the hand-built R/T library of ``support.three_limb`` stand in."""

from __future__ import annotations

import subprocess

import pytest
from support import ROOT, terresoro_cmd
from support.three_limb import hand_library, synthetic_table

from agents.cli import build_parser
from agents.demo.demo import DemoOptions, agent_commands
from agents.evaluation.evaluate import check_library, evaluate, sim_model
from agents.sim.model import ModelError, robot_surfaces
from common.config import load_config
from common.gaits import load_library
from common.robot import load_robot


@pytest.fixture()
def three_limb_files(tmp_path):
    table = synthetic_table()
    model, lib = tmp_path / "t3.json", tmp_path / "lib3.toml"
    table.save(model)
    hand_library(table).save(lib)
    return model, lib


def _cfg(model, lib):
    return load_config(
        None, ["robot.kind=terresoro3", f"sim.model={model}", f"planner.gaits={lib}"]
    )


@pytest.mark.slow
def test_eval_in_process_runs_the_three_limb_robot_with_vision(three_limb_files):
    """Two closed loops with rendered frames localized: the goal reached, no collision."""
    cfg = _cfg(*three_limb_files)
    assert sim_model(cfg).n_states == 8
    results = evaluate("world1", cfg, 2, vision=True)
    assert all(r.success for r in results), [r.reason for r in results]
    assert all(r.poses_lost == 0 for r in results)


def test_a_model_or_library_of_another_robot_is_refused(three_limb_files):
    model, lib = three_limb_files
    cfg = load_config(None, ["robot.kind=terresoro3", f"planner.gaits={lib}"])
    if not robot_surfaces(load_robot("terresoro3")):
        with pytest.raises(ModelError, match="no motion model of robot 'terresoro3'"):
            sim_model(cfg)
    cfg = load_config(None, ["robot.kind=terresoro3", "sim.model=default"])
    cfg.sim.model = str(ROOT / "agents/sim/models/default.json")
    with pytest.raises(ModelError, match="has 16 states"):
        sim_model(cfg)
    with pytest.raises(ValueError, match=r"gait B visits state 16.*states 1\.\.8"):
        check_library(load_library("published"), load_robot("terresoro3"))


@pytest.mark.slow
def test_terresoro_eval_robot_kind_terresoro3_runs_5(three_limb_files):
    model, lib = three_limb_files
    r = subprocess.run(
        terresoro_cmd("eval", "--robot-kind", "terresoro3", "--robot-model", str(model),
                      "--gaits", str(lib), "--runs", "5", "--closed-loop", "--world", "world1"),
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "robot terresoro3, robot model t3, gaits three-limb-synthetic" in r.stdout
    row = next(line for line in r.stdout.splitlines() if line.startswith("world1"))
    assert row.split()[5] == "100%", row  # success of 5 closed loops
    bad = subprocess.run(
        terresoro_cmd("eval", "--robot-kind", "terresoro3", "--robot-model", str(model),
                      "--gaits", "gaits/published.toml", "--runs", "1"),
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    # the four-limb library given to the three-limb robot (with no --gaits: its own)
    assert bad.returncode == 2, bad.stderr
    assert "library of robot 'terresoro4' (16 states), but the robot is 'terresoro3'" in bad.stderr


def test_the_demo_passes_the_robot_kind_to_every_agent(three_limb_files, monkeypatch):
    model, lib = three_limb_files
    import agents.demo.demo as demo

    seen = {}
    monkeypatch.setattr(demo, "demo_main", lambda opts, worlds, cfg: seen.update(opts=opts) or 0)
    args = build_parser().parse_args(
        ["demo", "--robot-kind", "terresoro3", "--robot-model", str(model), "--gaits", str(lib)]
    )
    assert args.func(args) == 0
    opts = seen["opts"]
    assert opts.dialect == "v1"  # the three-limb robot's firmware speaks v1 only
    assert "robot.kind=terresoro3" in opts.overrides
    assert "actuator.state_duration=0.55" in opts.overrides
    cmds = dict(agent_commands(opts, "tcp/127.0.0.1:1", 2, lib))
    for name in ("sim", "camera", "planner", "actuator", "emulator"):
        assert "robot.kind=terresoro3" in cmds[name], name
    assert cmds["emulator"][cmds["emulator"].index("--dialect") + 1] == "v1"
    # The emulated board's watchdog counts wall time: no heartbeat override at 20x.
    assert not any("heartbeat" in a for a in cmds["actuator"])
    # The four-limb demo as before: legacy, no robot kind, no heartbeat override.
    four = dict(agent_commands(DemoOptions(), "tcp/127.0.0.1:1", 2, lib))
    assert four["actuator"][four["actuator"].index("--dialect") + 1] == "legacy"
    assert not any("robot.kind" in a or "heartbeat" in a for a in four["actuator"])


def test_eval_and_demo_take_a_surface(three_limb_files, monkeypatch):
    """``--surface NAME`` becomes ``sim.surface``: the robot's model of that surface, and a
    surface the robot has no model of is refused naming the file looked for."""
    import agents.demo.demo as demo

    seen = {}
    monkeypatch.setattr(demo, "demo_main", lambda opts, worlds, cfg: seen.update(opts=opts) or 0)
    args = build_parser().parse_args(["demo", "--robot-kind", "terresoro3", "--surface", "carpet"])
    assert args.func(args) == 0
    assert "sim.surface=carpet" in seen["opts"].overrides
    r = subprocess.run(
        terresoro_cmd("eval", "--robot-kind", "terresoro3", "--surface", "nowhere", "--runs", "1"),
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode == 2
    assert "no motion model of robot 'terresoro3' for surface 'nowhere'" in r.stderr


def test_the_demo_with_no_other_flag_runs_the_robots_model_and_library(monkeypatch):
    """``demo --robot-kind terresoro3 [--surface S]``: the real per-surface model, its own
    library, a v1 board; another robot's library refused before anything starts."""
    import agents.demo.demo as demo
    from agents.demo.demo import preflight

    seen = {}
    monkeypatch.setattr(demo, "demo_main", lambda opts, worlds, cfg: seen.update(opts=opts) or 0)
    for surface in (None, "carpet"):
        argv = ["demo", "--robot-kind", "terresoro3"] + (["--surface", surface] if surface else [])
        args = build_parser().parse_args(argv)
        assert args.func(args) == 0
        s = surface or "black_mat"
        assert seen["opts"].setup == (
            f"robot terresoro3, model terresoro3_{s}, gaits {s} (surface {s})"
        )
        assert seen["opts"].dialect == "v1"
        # the labels name the robot's own model and library, not the four-limb defaults
        assert (seen["opts"].gaits, seen["opts"].model) == (
            f"terresoro3:{s}",
            f"terresoro3_{s}",
        )
    seen.clear()
    bad = build_parser().parse_args(
        ["demo", "--robot-kind", "terresoro3", "--gaits", "gaits/published.toml"]
    )
    assert bad.func(bad) == 2 and not seen  # refused: demo_main never ran
    four = load_config(None, [])
    assert preflight(four).text == "robot terresoro4, model default, gaits published"
    assert (preflight(four).gaits, preflight(four).model) == ("published", "default")
