"""Planning with the gaits' uncertainty: covariance propagation, the chance constraint, the
surprise re-planning policy and the online gait statistics."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from support.supervisor_loop import SimRobot, kinds, run  # noqa: E402

from agents.evaluation.evaluate import world_clearance  # noqa: E402
from agents.planner import uncertainty  # noqa: E402
from agents.planner.gait_stats import GaitStats  # noqa: E402
from agents.planner.plan import predict  # noqa: E402
from agents.planner.planner import Planner  # noqa: E402
from agents.planner.supervisor import Supervisor  # noqa: E402
from agents.sim.body import Body, BodyKnobs  # noqa: E402
from agents.sim.model import load_model  # noqa: E402
from common import messages, se2  # noqa: E402
from common.config import Config, PlannerSection, SupervisorSection  # noqa: E402
from common.gaits import GaitLibrary, load_library  # noqa: E402
from common.world import load_world  # noqa: E402

LIB = load_library("published")
WORLD3 = load_world("world3")


def with_cov(library: GaitLibrary, factor: float) -> GaitLibrary:
    out = library
    for g in library:
        out = out.with_gait(dataclasses.replace(g, cov=g.cov * factor))
    return out


@pytest.mark.parametrize("gait, cycles", [("G", 20), ("B", 6)])
@pytest.mark.slow
def test_propagated_ellipse_holds_its_share_of_sim_body_samples(gait, cycles):
    # The sim body draws every primitive of every cycle; the library's per-cycle mean and
    # covariance are the model's (docs/simulator.md). Start poses are drawn from P0.
    model = load_model()
    steps = [(gait, cycles)]
    p0 = uncertainty.pose_covariance([0.002, 0.02])
    g0 = np.array([0.5, 0.5, 0.3])
    mean = predict(g0, steps, LIB)[-1]
    cov = uncertainty.position_covariance(mean, uncertainty.predict_covariance(p0, steps, LIB)[-1])
    rng = np.random.default_rng(0)
    n = 300
    ends = np.empty((n, 3))
    for k in range(n):
        start = se2.compose(g0, se2.exp(rng.multivariate_normal(np.zeros(3), p0)))
        body = Body(model, None, start, state=LIB[gait].states[-1], knobs=BodyKnobs(seed=k))
        body.run_states(LIB[gait].states, cycles)
        ends[k] = body.pose
    d = ends[:, :2] - mean[:2]
    m2 = np.einsum("ni,ij,nj->n", d, np.linalg.inv(cov), d)
    for risk in (0.5, 0.1, 0.01):
        k = uncertainty.ellipse_scale(risk)
        share = float(np.mean(m2 <= k * k))
        sd = math.sqrt(risk * (1 - risk) / n)
        # Within three standard errors of sampling, plus 1% for the first-order model.
        assert abs(share - (1 - risk)) <= 3 * sd + 0.01, (risk, share)


def test_candidate_covariances_agree_with_predicting_the_steps():
    p = Planner(WORLD3, LIB, PlannerSection(mode="risk"))
    prim = p.primitives
    p0 = p.pose_cov
    rot, trans = prim.covariances(p0)
    k = prim.options.samples
    for a in (0, 3):
        for i in (0, 2):
            for j in (0, 5):
                steps = prim.actions(a, i, j)
                want = uncertainty.predict_covariance(p0, steps, LIB)[-1]
                got = trans[a, i, prim.end_index[j]]
                np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-15)
    # Rotation samples end with the rotation's own propagated covariance.
    n_r = int(prim.n_r[3])
    np.testing.assert_allclose(
        rot[3, n_r * k - 1], uncertainty.predict_covariance(p0, [("B", n_r)], LIB)[-1], atol=1e-15
    )


@pytest.mark.parametrize("name", ["world1", "world2", "world3", "world4", "narrow3"])
def test_zero_covariance_in_risk_mode_is_the_papers_plan(name):
    w = load_world(name)
    section = world_clearance(Config(), w).planner
    paper = Planner(w, LIB, section).plan(w.start, w.goal, w.goal_radius)
    risk = Planner(w, with_cov(LIB, 0.0), dataclasses.replace(section, mode="risk")).plan(
        w.start, w.goal, w.goal_radius, start_cov=np.zeros((3, 3))
    )
    assert paper.ok and risk.ok
    assert risk.steps == paper.steps
    assert risk.expansions == paper.expansions and risk.search == paper.search
    np.testing.assert_array_equal(risk.predicted, paper.predicted)
    assert risk.mode == "risk" and paper.mode == "paper"


def test_chance_constraint_refuses_a_gap_the_ellipse_does_not_fit():
    # narrow3: a wall at x = 1 m with a 60 mm gap around y = 0.57 and a way round above
    # y = 0.85; planned with a 25 mm clearance the gap leaves a 10 mm corridor.
    w = load_world("narrow3")
    section = world_clearance(Config(), w).planner
    paper = Planner(w, LIB, section).plan(w.start, w.goal, w.goal_radius)
    risky = Planner(w, LIB, dataclasses.replace(section, mode="risk"))
    risk = risky.plan(w.start, w.goal, w.goal_radius)
    tiny = risky.plan(w.start, w.goal, w.goal_radius, start_cov=np.eye(3) * 1e-12)

    def through_gap(plan):
        ys = plan.predicted[np.abs(plan.predicted[:, 0] - 1.0) < 0.05, 1]
        return len(ys) > 0 and ys.max() < 0.7

    assert paper.ok and through_gap(paper)
    # The ellipse of a measured pose (1 mm, 3 sigma) grows past 5 mm within a cycle: the
    # planner goes round the wall, even though the gap is the shorter way.
    assert risk.ok and not through_gap(risk)
    assert risk.predicted[:, 1].max() > 0.85
    assert risk.cycles > paper.cycles
    # The same with a certain start but the gaits' own spread: still refused.
    assert tiny.ok and not through_gap(tiny)
    # A gait library without spread fits through, as the paper's plan does.
    certain = Planner(w, with_cov(LIB, 0.0), dataclasses.replace(section, mode="risk"))
    assert through_gap(certain.plan(w.start, w.goal, w.goal_radius, start_cov=np.zeros((3, 3))))


def test_bad_risk_settings_are_refused_by_name():
    with pytest.raises(ValueError, match="planner mode"):
        Planner(WORLD3, LIB, PlannerSection(mode="careful"))
    with pytest.raises(ValueError, match="planner risk"):
        Planner(WORLD3, LIB, PlannerSection(mode="risk", risk=1.5))
    with pytest.raises(ValueError, match="pose_std"):
        Planner(WORLD3, LIB, PlannerSection(pose_std=[0.001]))
    with pytest.raises(ValueError, match="supervisor replan"):
        Supervisor(WORLD3, LIB, supervisor_section=SupervisorSection(replan="often"))


def _runs(library, policy, seeds, **robot):
    planner = Planner(WORLD3, library)
    out = []
    for seed in seeds:
        sup = Supervisor(
            None, library, planner=planner, supervisor_section=SupervisorSection(replan=policy)
        )
        run(sup, SimRobot(WORLD3.start, np.random.default_rng(seed), **robot), WORLD3)
        first = sum(1 for h in sup.history if h.plan_id == 1)  # cycles before the 1st re-plan
        d2 = np.array([h.surprise for h in sup.history if h.surprise is not None])
        out.append((sup.mode, sup.replans, first, float(np.mean(d2 > sup.surprise_limit))))
    return out


@pytest.mark.slow
def test_surprise_spares_a_noisy_gait_and_catches_a_biased_one_early():
    seeds = range(6)
    # A robot three times as noisy as the published library, with a library that says so:
    # its spread is expected, so about 1% of cycles surprise and few re-plans follow.
    noisy = with_cov(LIB, 9.0)
    n_thr = _runs(noisy, "threshold", seeds, noise=3.0)
    n_sur = _runs(noisy, "surprise", seeds, noise=3.0)
    # A biased robot (gaits 15% longer, +0.012 rad per cycle) with the published library.
    b_thr = _runs(LIB, "threshold", seeds, scale=1.15, dtheta_bias=0.012)
    b_sur = _runs(LIB, "surprise", seeds, scale=1.15, dtheta_bias=0.012)
    print("\nnoisy threshold", n_thr, "\nnoisy surprise", n_sur)
    print("biased threshold", b_thr, "\nbiased surprise", b_sur)
    assert all(r[0] == "reached" for r in n_thr + n_sur + b_thr + b_sur)
    share = np.mean([r[3] for r in n_sur])
    assert share <= 0.03, share
    assert sum(r[1] for r in n_sur) < sum(r[1] for r in n_thr)
    # Biased: the first re-plan comes well before the threshold policy's.
    assert np.median([r[2] for r in b_sur]) < 0.6 * np.median([r[2] for r in b_thr])
    assert np.mean([r[3] for r in b_sur]) > 3 * share


def test_gait_stats_running_mean_and_covariance():
    rng = np.random.default_rng(4)
    r = np.diag([1e-6, 1e-6, 1e-4])
    stats = GaitStats(r)
    true = np.diag([4e-6, 3e-6, 4e-4])
    # Differences of measured poses: the true spread plus twice the measurement's.
    xs = rng.multivariate_normal([0.006, 0.0, 0.04], true + 2 * r, size=3000)
    for x in xs:
        stats.add("G", x)
    stats.add("G", [math.nan, 0, 0])  # ignored
    assert stats.cycles("G") == 3000
    np.testing.assert_allclose(stats.mean("G"), xs.mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(stats.covariance("G"), np.cov(xs.T) - 2 * r, atol=1e-12)
    np.testing.assert_allclose(np.diag(stats.covariance("G")), np.diag(true), rtol=0.15)
    blended = stats.library(LIB, prior_cycles=3000)
    g = blended["G"]
    np.testing.assert_allclose(g.mean, (LIB["G"].mean + xs.mean(axis=0)) / 2, atol=1e-12)
    assert blended["B"] is LIB["B"]  # unmeasured gaits stay as they were
    rep = stats.report()["G"]
    assert rep["cycles"] == 3000 and len(rep["std"]) == 3


def test_supervisor_learns_a_biased_gait_and_plans_with_it():
    section = SupervisorSection(replan="surprise", learn_gaits=True, learn_prior_cycles=5)
    sup = Supervisor(None, LIB, planner=Planner(WORLD3, LIB), supervisor_section=section)
    robot = SimRobot(WORLD3.start, np.random.default_rng(3), scale=1.15, noise=0.5)
    log, _ = run(sup, robot, WORLD3)
    assert sup.mode == "reached"
    events = [e for e in kinds(log, messages.Event) if e.kind == "gait_stats"]
    assert events and "planning with them" in events[-1].message
    used = [g for g in LIB if sup.gait_stats.cycles(g.name) >= 10]
    assert used
    for g in used:
        # The measured translation is 15% longer than the library's, within noise.
        got = np.hypot(*sup.gait_stats.mean(g.name)[:2])
        want = 1.15 * np.hypot(*g.mean[:2])
        assert abs(got - want) < 0.3 * want + 0.001, (g.name, got, want)
    assert sup.plan_library is not LIB
    assert sup.plan_library[used[0].name].cycles_measured == LIB[used[0].name].cycles_measured
    assert "blended" in sup.plan_library[used[0].name].note


def test_plan_figure_draws_predicted_and_checked_ellipses():
    from agents.planner.draw import draw_plan

    w = load_world("narrow3")
    section = dataclasses.replace(world_clearance(Config(), w).planner, mode="risk")
    planner = Planner(w, LIB, section)
    plan = planner.plan(w.start, w.goal, w.goal_radius)
    assert plan.ok and plan.step_starts[0] == 0 and len(plan.step_starts) >= 2
    # Restarting at every step start: the checked covariance right after a start is one
    # cycle from P0, whatever came before.
    checked = uncertainty.predict_covariance(plan.covariance[0], plan.steps, LIB, plan.step_starts)
    s = plan.step_starts[-1]
    first_gait = _gait_at(plan.steps, s)
    one = uncertainty.propagate(
        plan.covariance[0],
        LIB[first_gait].displacement(1.0),
        uncertainty.cycle_noise(LIB[first_gait]),
    )
    np.testing.assert_allclose(checked[s + 1], one, atol=1e-15)
    assert np.trace(plan.covariance[s + 1]) > np.trace(checked[s + 1])
    fig = draw_plan(planner, plan)
    labels = [c.get_label() for c in fig.axes[0].collections]
    assert "predicted 99% ellipse" in labels and "checked 99% ellipse (per step)" in labels
    paper_fig = draw_plan(planner, Planner(w, LIB).plan(w.start, w.goal, w.goal_radius))
    labels = [c.get_label() for c in paper_fig.axes[0].collections]
    assert "predicted 99% ellipse" in labels and "checked 99% ellipse (per step)" not in labels


def _gait_at(steps, cycle):
    """The gait of the plan's cycle ``cycle`` (from predicted[cycle] to predicted[cycle+1])."""
    c = 0
    for g, n in steps:
        if c <= cycle < c + n:
            return g
        c += n
    raise IndexError(cycle)
