"""The library a robot plans with (common/robot_gaits.py) in the planner, plan and eval."""

from __future__ import annotations

import pytest

from agents.evaluation.evaluate import eval_library
from common.config import Config
from common.gaits import GaitError, load_library
from common.robot import load_robot
from common.robot_gaits import planner_library

R3, R4 = load_robot("terresoro3"), load_robot("terresoro4")


def test_the_default_is_published_for_four_limbs_and_the_robots_file_per_surface():
    four = planner_library("published", R4)
    assert four.gaits.keys() == load_library("published").gaits.keys()
    assert (four.robot, four.surface) == ("terresoro4", "")
    mat = planner_library("published", R3)  # no surface: the file's first (the sim's)
    assert (mat.robot, mat.surface, mat.n_states) == ("terresoro3", "black_mat", 8)
    for s in ("black_mat", "whiteboard", "carpet"):
        lib = planner_library("published", R3, s)
        assert lib.surface == s
        assert lib["T1"].states == load_library("terresoro3", surface=s)["T1"].states


def test_another_robots_library_is_refused_naming_both():
    with pytest.raises(GaitError, match=r"robot 'terresoro4' \(16 states\), but the robot is "
                       r"'terresoro3' \(8 states"):  # fmt: skip
        planner_library("gaits/published.toml", R3)
    with pytest.raises(GaitError, match=r"robot 'terresoro3' \(8 states\), but the robot is "
                       r"'terresoro4'"):  # fmt: skip
        planner_library("terresoro3", R4)
    with pytest.raises(GaitError, match="no library for surface 'sand'.*black_mat, whiteboard"):
        planner_library("published", R3, "sand")


def test_eval_and_the_planner_agent_pick_the_robots_library():
    cfg = Config()
    cfg.robot.kind, cfg.sim.surface = "terresoro3", "carpet"
    assert (eval_library(cfg).robot, eval_library(cfg).surface) == ("terresoro3", "carpet")
    cfg.planner.gaits = "gaits/published.toml"
    with pytest.raises(GaitError, match="but the robot is 'terresoro3'"):
        eval_library(cfg)
    from agents.planner.agent import PlannerAgent, PlannerOptions

    opts = PlannerOptions(world="world1")
    with pytest.raises(GaitError, match="but the robot is 'terresoro3'"):
        PlannerAgent(cfg, opts, bus=object())  # before any bus is touched
    cfg.planner.gaits = "published"
    agent = PlannerAgent(cfg, opts, bus=object())
    assert (agent.library.robot, agent.library.surface) == ("terresoro3", "carpet")
