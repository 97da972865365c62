"""The ceiling arm re-plans at a boundary (agents/evaluation/surface_arms.TruthPlanner)."""

from agents.evaluation.surface_arms import TruthPlanner
from common.messages import PlanReason, SupervisorMode


class _Planner:
    def __init__(self):
        self.told = []

    def plan(self, *args, here=None, **kwargs):
        self.told.append(here)
        return "plan"


class _Supervisor:
    def __init__(self, mode=SupervisorMode.EXECUTING, goal=(1.0, 0.5, 0.05)):
        self.mode, self.goal, self.asked = mode, goal, []

    def request_replan(self, reason, now):
        self.asked.append((reason, now))
        return ["replanned"]


def test_plans_are_told_the_true_surface_and_a_crossing_replans():
    floor = {"now": "black_mat"}
    inner = _Planner()
    tp = TruthPlanner(inner, lambda: floor["now"])
    sup = _Supervisor()
    assert tp.boundary_replan(sup, 1.0) == []  # no plan yet: nothing to re-plan
    assert tp.plan((0, 0, 0), (1, 0), here="carpet") == "plan"
    assert inner.told == ["black_mat"] and tp.told == "black_mat"
    assert tp.boundary_replan(sup, 2.0) == []  # still on the surface it was told
    floor["now"] = "whiteboard"
    assert tp.boundary_replan(sup, 3.0) == ["replanned"]
    assert sup.asked == [(PlanReason.SURFACE_CHANGED, 3.0)]
    tp.plan((0, 0, 0), (1, 0))
    assert tp.boundary_replan(sup, 4.0) == []  # the new plan was told the whiteboard


def test_no_replan_unless_executing_towards_a_goal():
    floor = {"now": "black_mat"}
    tp = TruthPlanner(_Planner(), lambda: floor["now"])
    tp.plan((0, 0, 0), (1, 0))
    floor["now"] = "carpet"
    for sup in (_Supervisor(mode=SupervisorMode.REACHED), _Supervisor(goal=None)):
        assert tp.boundary_replan(sup, 1.0) == [] and sup.asked == []
