"""The ceiling arm re-plans at a boundary (agents/evaluation/surface_arms.TruthPlanner)."""

from support.surface_loop import SurfacePlannerStandIn, surface_world, two_surface_libraries

from agents.evaluation.surface_arms import TruthPlanner
from agents.planner.supervisor import Supervisor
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

    def withdraw_replan(self, reason):
        self.withdrawn = getattr(self, "withdrawn", []) + [reason]
        return True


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


def test_back_on_the_told_surface_before_the_replan_withdraws_it():
    # as aware drops the re-plan of a switch and its switch back within one chunk
    floor = {"now": "black_mat"}
    tp = TruthPlanner(_Planner(), lambda: floor["now"])
    sup = _Supervisor()
    tp.plan((0, 0, 0), (1, 0))
    floor["now"] = "carpet"
    assert tp.boundary_replan(sup, 1.0) == ["replanned"]
    floor["now"] = "black_mat"  # stepped back over the edge before the chunk ended
    assert tp.boundary_replan(sup, 2.0) == []
    assert sup.withdrawn == [PlanReason.SURFACE_CHANGED]


def test_withdraw_replan_drops_only_a_waiting_replan_of_that_reason(tmp_path):
    libs = two_surface_libraries()
    world = surface_world(tmp_path)
    sup = Supervisor(None, libs, planner=SurfacePlannerStandIn(world, libs))
    assert sup.withdraw_replan(PlanReason.SURFACE_CHANGED) is False
    sup.pending = PlanReason.ERROR_THRESHOLD
    assert sup.withdraw_replan(PlanReason.SURFACE_CHANGED) is False
    assert sup.pending == PlanReason.ERROR_THRESHOLD  # another reason's re-plan stands
    sup.pending = PlanReason.SURFACE_CHANGED
    assert sup.withdraw_replan(PlanReason.SURFACE_CHANGED) is True
    assert sup.pending is None
