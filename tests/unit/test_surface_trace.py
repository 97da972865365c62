"""The per-command trace of a surface arm's closed loop (agents/evaluation/surface_trace.py)."""

import pytest

from agents.evaluation.surface_trace import Step, summarize_trace, trace_run
from common.config import Config


def test_summarize_trace_folds_cycles_and_distances():
    steps = [
        Step("R", 10, "black_mat", "black_mat", 0.02, 0.065, True),
        Step("T1", 12, "black_mat", "black_mat", 0.10, 0.11, False),
        Step("T1", 12, "black_mat", "whiteboard", 0.05, 0.11, False),  # two floors: not counted
        Step("carpet_T1", 20, "whiteboard", "whiteboard", 0.15, 0.15, False),
        Step("T1", 5, "whiteboard", "whiteboard", 0.05, 0.0, False),  # no model: not counted
    ]
    s = summarize_trace(steps)
    assert s["cycles_per_floor"] == {"black_mat": 34, "whiteboard": 25}
    assert s["cycles_per_gait"]["whiteboard:carpet_T1"] == 20
    assert s["rotation_cycles"] == 10
    assert s["moved_over_predicted"] == {"black_mat": round(0.10 / 0.11, 3), "whiteboard": 1.0}


@pytest.mark.slow
def test_trace_run_is_the_evaluated_run():
    """The traced run is the evaluator's (same cycles for the seed) and its commands add up
    to them; on strip3 the ceiling arm crosses the whiteboard on another surface's gait."""
    from agents.evaluation.evaluate import evaluate

    cfg = Config()
    cfg.robot.kind, cfg.planner.gaits = "terresoro3", "published"
    res, steps = trace_run("strip3", cfg, "truth", 0)
    ref = evaluate("strip3", cfg, runs=1, seed=0, arm="truth")[0]
    assert res.success and res.cycles == ref.cycles
    assert sum(s.cycles for s in steps) == res.cycles
    on_board = {s.gait for s in steps if s.floor_start == "whiteboard" and not s.rotation}
    assert on_board and not on_board <= {"T1", "T2", "T3"}
