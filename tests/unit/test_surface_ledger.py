"""The cycle ledger of a surface arm (agents/evaluation/surface_ledger.py): the same run as
the evaluator's for a seed, one entry per cycle, and the causes of the cycles walked with
another surface's library than the floor's."""

from __future__ import annotations

import pytest

from agents.evaluation.evaluate import evaluate
from agents.evaluation.surface_ledger import Cycle, ledger_run, ledger_summary
from common.config import Config


def _cfg(noise: float) -> Config:
    cfg = Config()
    cfg.robot.kind, cfg.planner.gaits = "terresoro3", "published"
    cfg.sim.noise_scale = noise
    return cfg


@pytest.mark.slow  # two closed loops of about 150 cycles: 1-3 s
def test_the_ledger_run_is_the_evaluators_run():
    cfg = _cfg(2.0)
    res, cycles = ledger_run("patch3_carpet", cfg, "aware", 5)
    (ref,) = evaluate("patch3_carpet", cfg, 1, seed=5, arm="aware")
    assert (res.cycles, res.surface_switches, res.replans) == (
        ref.cycles,
        ref.surface_switches,
        ref.replans,
    )
    assert len(cycles) == res.cycles
    assert [c.n for c in cycles] == list(range(1, res.cycles + 1))
    assert sum(c.switched for c in cycles) == res.surface_switches
    assert {c.floor_start for c in cycles} <= {"black_mat", "carpet", "whiteboard"}


def _c(n, fs, fe, step, before, after, **kw):
    return Cycle(n, fs, fe, step, before, after, switched=before != after, **kw)


def test_the_summary_sorts_wrong_library_cycles_by_cause():
    m, c = "mat", "carpet"
    cycles = [
        _c(1, m, m, m, m, m),
        _c(2, m, c, m, m, m, confirmed=0.0),  # the first crossing: unconfirmed
        _c(3, c, c, m, m, m),  # late (first crossing)
        _c(4, c, c, m, m, c),  # late, then the switch
        _c(5, c, c, m, c, c, replan=""),  # stale: the chunk runs on
        _c(6, c, c, c, c, m, false_switch=True, replan="surface_changed"),
        _c(7, c, c, m, m, m, rotation=True),  # after a false switch
        _c(8, c, c, m, m, c),
        _c(9, c, m, c, c, c, confirmed=0.9),  # a crossing into a confirmed region
        _c(10, m, m, c, c, c),  # late (confirmed)
    ]
    s = ledger_summary(cycles)
    assert s["crossing"] == 2
    assert (s["late_first"], s["late_confirmed"], s["false"], s["stale"]) == (2, 1, 2, 1)
    assert (s["switches"], s["false_switches"]) == (3, 1)
    assert (s["surface_replans"], s["rotation_after_replans"]) == (1, 1)
    # that re-plan came on the false switch of its cycle, the belief not the floor
    assert (s["false_replans"], s["rotation_after_false_replans"]) == (1, 1)
    assert (s["wrong_library"], s["rotation"]) == (6, 1)
