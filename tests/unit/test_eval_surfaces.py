"""`terresoro eval --surfaces`: the surface arms (aware, one, truth) on the worlds with
surfaces, their figures, the table, the targets and the docs' script (issue 22, "Measured")."""

from __future__ import annotations

import importlib.util
import json
import math
import re
import subprocess

import numpy as np
import pytest
from support import ROOT, terresoro_cmd

from agents.evaluation import intervals
from agents.evaluation.closed_loop import RunResult
from agents.evaluation.evaluate import evaluate
from agents.evaluation.surface_arms import (
    ARMS,
    TruthPlanner,
    arm_config,
    arm_libraries,
    parse_arms,
    truth_world,
)
from agents.evaluation.surface_report import surface_markdown, surface_table, surface_targets
from agents.evaluation.surface_summary import surface_figures
from agents.evaluation.sweep import Variant, cell_row
from common.config import Config
from common.gaits import GaitLibraries, GaitLibrary
from common.world import load_world


def _cfg(kind="terresoro3", gaits="published") -> Config:
    cfg = Config()
    cfg.robot.kind, cfg.planner.gaits = kind, gaits
    return cfg


def test_arms_are_parsed_and_a_bad_one_is_named():
    assert parse_arms("all") == list(ARMS) == ["aware", "one", "truth"]
    assert parse_arms("truth, one") == ["truth", "one"]
    with pytest.raises(ValueError, match=r"'bogus'.*aware"):
        parse_arms("aware,bogus")


def test_each_arm_plans_with_its_libraries_and_identification():
    w = load_world("patch3_mat")  # floor carpet, a patch of black_mat
    aware = arm_libraries("aware", w, _cfg())
    assert isinstance(aware, GaitLibraries) and set(aware.surfaces) >= {"carpet", "black_mat"}
    one = arm_libraries("one", w, _cfg())
    assert isinstance(one, GaitLibrary) and one.surface == "carpet"  # the world's floor
    assert arm_libraries("truth", w, _cfg()) is not None
    assert arm_config(_cfg(), "aware").supervisor.identify_surface
    assert not arm_config(_cfg(), "one").supervisor.identify_surface
    assert not arm_config(_cfg(), "truth").supervisor.identify_surface
    four = arm_libraries("one", load_world("strip4"), _cfg("terresoro4", "terresoro4_surfaces"))
    assert four.surface == "default"


def test_an_arm_without_surfaces_to_compare_is_refused_naming_why():
    with pytest.raises(ValueError, match=r"terresoro4_surfaces"):
        arm_libraries("aware", load_world("strip4"), _cfg("terresoro4", "published"))
    with pytest.raises(ValueError, match=r"world 'world1' names no surface"):
        arm_libraries("one", load_world("world1"), _cfg("terresoro4", "terresoro4_surfaces"))


def test_the_truth_world_is_the_floor():
    w = load_world("wrongmap3")  # the map says whiteboard over the band, the floor is carpet
    x, y = 1.0, 0.574
    assert w.surface_at(x, y, layer="map") == "whiteboard"
    t = truth_world(w)
    assert t.surface_at(x, y, layer="map") == t.surface_at(x, y, layer="floor") == "carpet"
    assert t.surface_at(0.7, 0.574) == "black_mat"
    assert "whiteboard" not in t.all_surface_names()
    assert w.surface_at(x, y, layer="map") == "whiteboard"  # the world itself unchanged


def test_the_truth_planner_tells_every_plan_the_true_surface():
    class Spy:
        world = "w"

        def __init__(self):
            self.asked = []

        def plan(self, *args, here=None, **kwargs):
            self.asked.append(here)
            return args

    spy, where = Spy(), iter(["carpet", "black_mat"])
    p = TruthPlanner(spy, lambda: next(where))
    assert p.world == "w"  # everything else is the wrapped planner's
    assert p.plan((0, 0, 0), (1, 1)) == ((0, 0, 0), (1, 1))
    p.plan((0, 0, 0), (1, 1), here="whiteboard")  # what the supervisor asks is overridden
    assert spy.asked == ["carpet", "black_mat"]


@pytest.mark.slow
def test_one_run_per_arm_on_the_wrong_map():
    """The aware arm switches to the floor's carpet after the hub enters the band the map
    calls whiteboard; the other two never switch (identification off)."""
    res = {a: evaluate("wrongmap3", _cfg(), 1, seed=0, arm=a)[0] for a in ARMS}
    for arm, r in res.items():
        assert r.arm == arm and r.wrong_map_entry is not None, r
    aware = res["aware"]
    assert aware.surface_switches >= 1 and aware.switch_delay is not None
    assert 1 <= aware.switch_delay <= aware.cycles - aware.wrong_map_entry
    for arm in ("one", "truth"):
        assert res[arm].surface_switches == 0 and res[arm].switch_delay is None


def _run(seed, success=True, cycles=100, collisions=0, switches=0, entry=None, delay=None):
    return RunResult(
        world="wrongmap3", seed=seed, closed_loop=True, success=success, reached=success,
        mode="reached" if success else "failed", reason="", collisions=collisions, replans=3,
        cycles=cycles, time=cycles * 2.0, final_distance=0.01, surface_switches=switches,
        wrong_map_entry=entry, switch_delay=delay,
    )  # fmt: skip


def test_surface_figures_of_a_cell():
    runs = [
        _run(0, cycles=90, switches=2, entry=30, delay=3),
        _run(1, cycles=110, switches=1, entry=35, delay=8),
        _run(2, success=False, cycles=400, collisions=1, switches=4, entry=40, delay=None),
        _run(3, cycles=100, switches=0),
    ]
    f = surface_figures(runs)
    assert f["collision_free"] == 0.75 and f["collision_free_ci"][0] < 0.75
    assert f["cycles_success_median"] == 100  # successes only: not the failure's 400
    assert f["switches_mean"] == 1.75 and f["switches_max"] == 4
    assert f["wrong_map_entered"] == 3 and f["switch_delays"] == [3, 8, None]
    assert f["switch_delay_median"] == 5.5 and f["switch_delay_max"] == 8
    assert f["switch_missed"] == 1 and f["switch_within_target"] == 1


def _row(arm, runs):
    return cell_row(runs, Variant("paper", "threshold", 2.0, arm=arm), _cfg())


def test_targets_say_met_or_by_how_much_not():
    fast = [_run(k, cycles=100, entry=30, delay=4) for k in range(20)]
    rows = [
        _row("aware", fast),
        _row("one", [_run(k, success=k % 2 == 0, cycles=150) for k in range(20)]),
        _row("truth", [_run(k, cycles=95) for k in range(20)]),
    ]
    text = "\n".join(surface_targets(rows))
    assert "falls short: met" in text and "aware 100% (0 collided) vs one 50%" in text
    assert "within 10% of truth: met; aware 100 vs truth 95 (x1.05)" in text
    assert "switch within 5 cycles of entering: met; median 4 cycles" in text
    slow = [
        _run(k, success=k > 1, cycles=130, entry=30, delay=9, collisions=int(k == 0))
        for k in range(20)
    ]
    rows[0] = _row("aware", slow)
    text = "\n".join(surface_targets(rows))
    assert "falls short: NOT met (5% short, 1 run collided)" in text  # 18 of 20
    assert "within 10% of truth: NOT met (+37%)" in text
    assert "NOT met (median 4 over); median 9 cycles, 9-9, 0/20 runs within 5" in text
    md = surface_markdown(rows)
    assert md.count("\n") == 4 and "| wrongmap3 | 2 | aware | 20 | 90% [" in md
    assert "9 (0/20 within 5, 20/20 switched)" in md
    assert "wrongmap3" in surface_table(rows)
    # rows read back from JSON carry None for NaN: the same verdicts
    back = json.loads(json.dumps([_nan_to_none(r) for r in rows]))
    assert surface_targets(back) == surface_targets(rows)


def _nan_to_none(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _nan_to_none(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_nan_to_none(x) for x in v]
    return v


def test_median_interval_holds_the_median_95_percent_of_the_time():
    m, lo, hi = intervals.median_interval(range(1, 52))  # 1..51
    assert m == 26 and lo < 26 < hi and lo == 52 - hi  # symmetric order statistics
    assert intervals.median_interval([4.0]) == (4.0, 4.0, 4.0)
    assert all(math.isnan(v) for v in intervals.median_interval([]))
    rng = np.random.default_rng(3)
    hits = sum(
        lo <= math.log(2) <= hi
        for _, lo, hi in (intervals.median_interval(rng.exponential(size=50)) for _ in range(400))
    )
    assert 0.92 <= hits / 400 <= 0.995


@pytest.mark.slow
def test_the_docs_script_writes_table_json_and_figure(tmp_path):
    spec = importlib.util.spec_from_file_location("mse", ROOT / "docs/make_surface_eval.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path / "se"
    runs = tmp_path / "runs.jsonl"
    args = ["--runs", "3", "--jobs", "1", "--worlds", "wrongmap3", "--noise", "1"]
    assert mod.main([*args, "--out", str(out), "--runs-out", str(runs)]) == 0
    rows = json.loads(out.with_suffix(".json").read_text())
    assert [r["arm"] for r in rows] == ["aware", "one", "truth"]
    assert all(r["runs"] == 3 and r["world"] == "wrongmap3" for r in rows)
    assert rows[0]["wrong_map_entered"] == 3 and len(runs.read_text().splitlines()) == 9
    md = out.with_suffix(".md").read_text()
    assert "| wrongmap3 | 1 | truth | 3 |" in md and "within 10% of truth" in md
    assert out.with_suffix(".png").stat().st_size > 10_000
    again = tmp_path / "again"
    assert mod.main(["--from-json", str(out.with_suffix(".json")), "--out", str(again)]) == 0
    assert again.with_suffix(".md").read_text() == md


def test_the_docs_table_is_the_one_the_rows_give():
    """docs/surfaces.md ("Evaluation") and docs/surface-eval.md show the table that
    docs/surface-eval.json's rows make (rerun docs/make_surface_eval.py after a change)."""
    rows = json.loads((ROOT / "docs/surface-eval.json").read_text())
    table = surface_markdown(rows)
    spec = importlib.util.spec_from_file_location("mse", ROOT / "docs/make_surface_eval.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    # every world of the script, noise 1 and 2, the three arms
    assert len(rows) == 6 * len(mod.WORLDS) and all(r["runs"] == 50 for r in rows)
    assert table in (ROOT / "docs/surfaces.md").read_text()
    assert (ROOT / "docs/surface-eval.md").read_text().startswith(table)


@pytest.mark.slow
def test_eval_cli_compares_the_arms_and_refuses_what_it_cannot(tmp_path):
    png = tmp_path / "arms.png"
    res = subprocess.run(
        terresoro_cmd(
            "eval", "--world", "wrongmap3", "--robot-kind", "terresoro3", "--runs", "1",
            "--surfaces", "all", "--plot", str(png),
        ),
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    for arm in ARMS:
        assert re.search(rf"wrongmap3 +paper\+threshold/{arm} +1 closed", res.stdout), res.stdout
        assert re.search(rf"wrongmap3 +1 {arm} +1 ", res.stdout), res.stdout
    assert "switch within 5 cycles of entering" in res.stdout
    assert png.stat().st_size > 10_000
    bad = subprocess.run(
        terresoro_cmd("eval", "--world", "strip4", "--runs", "1", "--surfaces", "aware"),
        cwd=ROOT, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert bad.returncode == 2 and "--gaits" in bad.stderr and "terresoro4_surfaces" in bad.stderr


@pytest.mark.slow
def test_the_truth_arm_plans_on_the_floor_and_aware_learns_it():
    """wrongmap3: told the truth, the first plan already crosses the band on carpet; the
    aware arm's first plan believes the map (whiteboard) and a later one, after the switch,
    plans the band as carpet."""
    from agents.evaluation import closed_loop
    from agents.evaluation.evaluate import sim_model
    from agents.planner.planner import Planner
    from common import messages

    w = load_world("wrongmap3")
    seen = {}
    for arm in ("aware", "truth"):
        cfg = arm_config(_cfg(), arm)
        libs = arm_libraries(arm, w, cfg)
        planner = Planner(truth_world(w) if arm == "truth" else w, libs, cfg.planner)
        run = closed_loop._Run(
            w, libs, sim_model(cfg), planner, cfg, 0, True, False, truth_here=arm == "truth"
        )
        plans, handle = [], run.handle
        run.handle = lambda outs, h=handle, p=plans: (
            p.extend(m for m in outs if isinstance(m, messages.Plan)),
            h(outs),
        )
        run.run(cfg.sim.eval_max_cycles)
        seen[arm] = [set(p.surfaces) for p in plans]
    assert seen["truth"][0] == {"black_mat", "carpet"}
    assert "whiteboard" not in set().union(*seen["truth"])
    assert seen["aware"][0] == {"black_mat", "whiteboard"}
    assert any("carpet" in s for s in seen["aware"][1:])
