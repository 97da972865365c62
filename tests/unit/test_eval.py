"""`terresoro eval`: in-process Monte Carlo of the sim body and the planner's supervisor."""

from __future__ import annotations

import dataclasses
import re
import subprocess

import pytest
from support import ROOT, terresoro_cmd

from agents.evaluation.evaluate import evaluate, run_once, summarize
from agents.sim.model import load_model
from common.config import Config
from common.gaits import load_library
from common.world import Obstacle, WorldMap, load_world


@pytest.fixture(scope="module")
def parts():
    return load_library(), load_model()


def _same(a, b):
    da, db = dataclasses.asdict(a), dataclasses.asdict(b)
    da.pop("wall"), db.pop("wall")
    return da == db


def test_same_seed_same_run(parts):
    lib, model = parts
    w = load_world("world3")
    a = run_once(w, lib, model, Config(), seed=11)
    b = run_once(w, lib, model, Config(), seed=11)
    c = run_once(w, lib, model, Config(), seed=12)
    assert _same(a, b)
    assert not _same(a, c)
    assert a.cycles > 50 and a.replans >= 0


@pytest.mark.slow
def test_closed_loop_beats_open_loop(parts):
    lib, model = parts
    cfg = Config()
    closed = summarize(evaluate("world1", cfg, 4, library=lib, model=model, closed_loop=True))
    opened = summarize(evaluate("world1", cfg, 4, library=lib, model=model, closed_loop=False))
    print("\nworld1 closed:", closed["success"], "open:", opened["success"])
    assert closed["reached"] >= 3 / 4
    assert opened["reached"] <= 1 / 4
    assert closed["replans_median"] >= 1
    assert opened["replans_median"] == 0


def test_vision_run_localizes_rendered_frames(parts):
    lib, model = parts
    w = WorldMap(
        "easy", 2.0412288, 1.1481912, obstacles=[Obstacle(1.5, 0.9, 0.05, 0.05)],
        start=(0.5, 0.5, 0.3), goal=(0.62, 0.56), goal_radius=0.05,
    )  # fmt: skip
    r = run_once(w, lib, model, Config(), seed=2, vision=True)
    assert r.success, r
    assert r.poses_lost == 0


@pytest.mark.slow
def test_vision_does_not_stay_on_a_wrong_two_marker_track(parts):
    # Seed 9 on world2 used to lock onto a pose 42 mm off with two markers tracked and two
    # reconstructed for 187 frames, so the supervisor "reached" a goal the hub was 94 mm from.
    lib, model = parts
    r = run_once(load_world("world2"), lib, model, Config(), seed=9, vision=True)
    assert r.success, r
    assert r.final_distance <= 0.05 + 0.005


@pytest.mark.system
def test_eval_cli_prints_the_table():
    res = subprocess.run(
        terresoro_cmd("eval", "--world", "world3", "--runs", "2", "--seed", "5"),
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert re.search(r"world3 +paper\+threshold +1 closed", res.stdout), res.stdout
    assert re.search(r"world3 +paper\+threshold +1 open", res.stdout), res.stdout
    bad = subprocess.run(
        terresoro_cmd("eval", "--world", "nowhere", "--runs", "1"),
        cwd=ROOT, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert bad.returncode == 2 and "nowhere" in bad.stderr


@pytest.mark.system
def test_eval_sweep_prints_intervals_the_target_and_a_plot(tmp_path):
    png = tmp_path / "sweep.png"
    res = subprocess.run(
        terresoro_cmd(
            "eval", "--world", "world3", "--runs", "2", "--seed", "3", "--noise", "1,2",
            "--variants", "paper+threshold,risk+surprise+learn", "--plot", str(png),
        ),
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    for noise in ("1", "2"):
        assert re.search(rf"world3 +paper\+threshold +{noise} closed +2 ", res.stdout)
        assert re.search(rf"world3 +risk\+surprise\+learn +{noise} closed +2 ", res.stdout)
    assert re.search(r"ALL worlds noise 2 +risk\+surprise\+learn: .* -> (met|NOT met)", res.stdout)
    import cv2

    img = cv2.imread(str(png))
    assert img is not None and img.shape[0] > 400 and img.shape[1] > 300
    bad = subprocess.run(
        terresoro_cmd("eval", "--world", "world3", "--variants", "risk+sometimes"),
        cwd=ROOT, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert bad.returncode == 2 and "risk+sometimes" in bad.stderr


def test_confidence_intervals():
    from agents.evaluation.intervals import mean_interval, wilson

    p, lo, hi = wilson(0, 10)
    assert p == 0 and lo == 0 and abs(hi - 0.2775) < 1e-3
    p, lo, hi = wilson(5, 10)
    assert abs(lo - 0.2366) < 1e-3 and abs(hi - 0.7634) < 1e-3
    m, lo, hi = mean_interval([1.0, 2.0, 3.0, float("inf")])
    assert m == 2 and abs((hi - m) - 4.3027 / 3**0.5) < 1e-3


@pytest.mark.system
def test_json_rows_render_again_with_their_missing_figures(tmp_path):
    import json
    import math

    from agents.evaluation.evaluate import RunResult, _json_safe, load_rows

    res = [
        RunResult("world3", s, True, False, False, "failed", "no plan: x", 0, 1, 10, 5.0, 0.3)
        for s in range(2)
    ]
    row = summarize(res)
    row.update(variant="risk+surprise", planner="risk", replan="surprise", noise=2.0, learn=0)
    assert math.isnan(row["cycles_ci"][0]) and math.isinf(row["closest_min"])
    f = tmp_path / "rows.jsonl"
    f.write_text(json.dumps(_json_safe(row), allow_nan=False) + "\n\n")
    back = load_rows([f])
    assert len(back) == 1 and math.isnan(back[0]["cycles_ci"][1])
    assert back[0]["failures"] == row["failures"]
    res = subprocess.run(
        terresoro_cmd("eval", "--from-json", str(f)), cwd=ROOT, capture_output=True, text=True
    )
    assert res.returncode == 0 and re.search(r"world3 +risk\+surprise +2 closed +2 +0%", res.stdout)
    md = subprocess.run(
        terresoro_cmd("eval", "--from-json", str(f), "--markdown"),
        cwd=ROOT, capture_output=True, text=True,
    )  # fmt: skip
    assert "| world3 | 2 | risk+surprise | 2 | 0% [0-66] |" in md.stdout, md.stdout
    (tmp_path / "bad.jsonl").write_text('{"world": "w"}\n')
    bad = subprocess.run(
        terresoro_cmd("eval", "--from-json", str(tmp_path / "bad.jsonl")),
        cwd=ROOT, capture_output=True, text=True,
    )  # fmt: skip
    assert bad.returncode == 2 and "bad.jsonl:1" in bad.stderr
