"""From a new robot to a library: learning on the simulator's clock, learned means against
the sim's true means, and ``terresoro gaits discover`` on the simulated stack."""

from __future__ import annotations

import json
import signal
import subprocess

import numpy as np
import pytest
from support import ROOT, stop_processes, terresoro_cmd, wait_until

from agents.gaits.euler import tours
from agents.gaits.learn import learn, trials_from_samples
from agents.gaits.segment import StateChange, edge_samples
from agents.sim.body import Body, BodyKnobs, TimedBody
from agents.sim.model import load_model
from agents.sim.variants import load_variant, model_primitives
from common.gaits import load_library
from common.primitives import load_primitives

T0 = 1_760_000_000.0


def sim_tour_stream(model, states_list, *, speed=20.0, seed=0, jitter=0.004, noise=1.0):
    """What the bus delivers while tours run on the sim at ``speed`` (one command each):
    ``sim/truth`` (stamp, pose, state) at every limb change (the pose at that instant) and
    every 20 ms wall, and the bridge's statuses, each side late by its own 0..``jitter`` s.
    Also the body, whose model holds the true means."""
    rng = np.random.default_rng(seed)
    body = TimedBody(Body(model, None, (1.0, 0.57, 0.0), 1, BodyKnobs(noise, seed=seed)))
    state_wall = 0.45 / speed
    events, changes = [], []  # events: (wall time at the sim, new state or 0 for a tick)
    t = T0
    for r, states in enumerate(states_list):
        name, cid = f"tour{r + 1}", 100 + r
        for k, s in enumerate(states):
            change = t + k * state_wall
            events.append((change + rng.uniform(0, jitter), s))
            late = change + rng.uniform(0, jitter)
            changes.append(StateChange(late, name, cid, "state", s, k, True))
        end = t + len(states) * state_wall
        late = end + rng.uniform(0, jitter)
        changes.append(StateChange(late, name, cid, "done", states[-1], len(states) - 1, True))
        t = end + 0.2
    events += [(tt, 0) for tt in np.arange(T0, t, 0.02)]
    truth = []
    for when, s in sorted(events):
        sim_t = (when - T0) * speed
        if s:
            body.set_state(s, sim_t)
        truth.append((when, *body.pose_at(sim_t), body.body.state))
    a = np.array(truth)
    return a[:, 0], a[:, 1:4], a[:, 4].astype(int), changes


def learned(model, n_tours, *, seed=0, noise=1.0):
    """Learned primitives of ``n_tours`` tours on the sim at 20x, as ``gaits learn`` reads
    a recording of the sim's truth (its poses know the body's state)."""
    stamps, poses, states, changes = sim_tour_stream(
        model, tours(n_tours, seed=seed), seed=seed, noise=noise
    )
    samples = edge_samples(stamps, poses, changes, pose_states=states)
    return learn(trials_from_samples(samples))


@pytest.mark.parametrize("robot", ["default", "lopsided"])
def test_learned_means_agree_with_the_sims_true_means(robot):
    """Five tours at 20x through the learning path: 95% of the edges within 3 standard
    errors of the sim's true mean on every axis (the standard error from the true spread,
    sigma / sqrt(5); by chance 99.2% are), and the sample covariances near the true ones."""
    model = load_model("default") if robot == "default" else load_variant(robot)
    prim = learned(model, 5, seed=4)
    truth = model_primitives(model)
    assert np.all(prim.n == 5) and all(t["used"] for t in prim.trials)
    se = np.sqrt(np.diagonal(truth.cov, axis1=1, axis2=2) / prim.n[:, None])
    z = (prim.mean - truth.mean) / se
    within = np.all(np.abs(z) < 3, axis=1).mean()
    assert within >= 0.95, f"{within:.1%} of the edges within 3 standard errors"
    # Over all edges the z-scores are standard normal: no bias, unit spread.
    assert abs(z.mean()) < 0.1 and 0.85 < z.std() < 1.15
    ratio = np.diagonal(prim.cov, axis1=1, axis2=2) / np.diagonal(truth.cov, axis1=1, axis2=2)
    assert 0.85 < np.median(ratio) / 0.84 < 1.15  # chi2(4)/4 has median 0.84


def test_discover_on_the_sim_resumes_after_ctrl_c_and_makes_a_usable_library(tmp_path):
    """The whole command on the simulated stack (processes, bus, emulated legacy board):
    Ctrl-C during the tours, the same command again resumes them from the last completed
    edge (every edge learned once per tour, none twice), then learns, synthesizes,
    characterizes each gait and draws; a third run finds everything done."""
    out = tmp_path / "disc"
    cmd = terresoro_cmd(
        "gaits", "discover", "--sim", "--speed", "50", "--out", str(out), "--repeats", "3",
        "--cycles", "6", "--chunk", "3", "--robot-model", "lopsided",
    )  # fmt: skip
    log = tmp_path / "first.log"
    with open(log, "w") as f:
        p = subprocess.Popen(cmd, cwd=ROOT, stdout=f, stderr=subprocess.STDOUT, text=True)
    try:
        wait_until(lambda: "/720 edges" in log.read_text() and _edges(log) >= 150, 90,
                   what="150 tour edges")  # fmt: skip
        p.send_signal(signal.SIGINT)
        assert p.wait(timeout=60) == 1
    finally:
        stop_processes([p])
    first = log.read_text()
    assert "run the same command again to resume" in first, first[-2000:]
    state = json.loads((out / "discover.json").read_text())
    assert "tours" not in state["done"] and state["options"]["robot_model"] == "lopsided"
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert "resuming" in res.stdout and "tours-resume1.mcap" in res.stdout
    for stage in ("[2/5] learn", "[3/5] synthesize", "[4/5] characterize", "[5/5] figure"):
        assert stage in res.stdout
    assert "measured dx, dy cm, dth deg" in res.stdout  # each gait predicted and measured
    prim = load_primitives(out / "primitives.json")
    assert prim.n.tolist() == [3] * 240  # the cut tour's pieces merged, no edge twice
    syn, lib = load_library(out / "synthesized.toml"), load_library(out / "library.toml")
    for label in ("R", "T1", "T2", "T3", "T4"):
        assert lib[label].states == syn[label].states
        assert lib[label].cycles_measured == 5  # 6 cycles minus the first chunk's first
        assert not np.allclose(lib[label].mean, syn[label].mean)  # measured, not predicted
    assert (out / "discover.png").stat().st_size > 50_000
    # A usable library: the planner plans with it on the robot it was made for.
    ev = subprocess.run(
        terresoro_cmd("eval", "--gaits", str(out / "library.toml"), "--robot-model",
                      "lopsided", "--world", "world3", "--runs", "2", "--closed-loop"),
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert ev.returncode == 0 and "world3" in ev.stdout, ev.stdout + ev.stderr
    again = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert again.returncode == 0 and "starting the simulated robot" not in again.stdout
    assert "[1/5] tours: done" in again.stdout and "[4/5] characterize: done" in again.stdout


def _edges(log) -> int:
    import re

    found = re.findall(r"(\d+)/720 edges", log.read_text())
    return int(found[-1]) if found else 0
