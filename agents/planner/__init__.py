"""The planner agent: cost map, wavefront cost-to-go, gait lattice planner and the
closed-loop supervisor (see docs/planner.md).

In-process use: :class:`agents.planner.planner.Planner` plans,
:class:`agents.planner.supervisor.Supervisor` runs plans in closed loop; neither touches
the bus. :mod:`agents.planner.agent` wires the supervisor to it (``terresoro planner``).
"""
