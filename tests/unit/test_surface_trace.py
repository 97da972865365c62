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


def test_summarize_trace_counts_the_cycles_walked_believing_another_surface():
    steps = [
        Step("R", 10, "black_mat", "black_mat", 0.02, 0.065, True, "black_mat"),
        Step("T1", 6, "carpet", "carpet", 0.05, 0.05, False, "black_mat"),  # 6 believing wrong
        Step("T1", 3, "black_mat", "carpet", 0.02, 0.03, False, "black_mat"),  # two floors: no
        Step("T1", 4, "carpet", "carpet", 0.02, 0.03, False, ""),  # no tracker: no
    ]
    assert summarize_trace(steps)["wrong_belief_cycles"] == 6


def test_the_floor_tracker_switches_to_the_floor_lag_updates_late():
    from support.surface_loop import two_surface_libraries

    from agents.evaluation.surface_trace import FloorTracker
    from agents.planner.surface_tracking import SurfaceTracker
    from common.config import SupervisorSection

    libs = two_surface_libraries()
    a, b = libs.surfaces[:2]
    floors = iter([a, b, a, b, b, b])
    now = {"floor": a}

    def floor():
        return now["floor"]

    t = FloorTracker(SurfaceTracker(libs, SupervisorSection()), floor, lag=2)
    assert t.confident == a
    switched = []
    for f in floors:
        now["floor"] = f
        out, sw = t.observe(None, None, (1, 2), "G", None, "test", 0.0)
        switched.append(sw)
        assert bool(out) == sw and all(m.kind == "surface_changed" for m in out)
    # b for one update, then a, then b twice: the switch at the second b in a row only
    assert switched == [False, False, False, False, True, False] and t.confident == b
