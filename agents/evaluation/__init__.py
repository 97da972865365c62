"""Monte Carlo evaluation of the closed loop (``terresoro eval``): seeded runs of the sim body
and the planner's supervisor in one process, no bus; success, collisions and cycles to the
goal with 95% intervals, and the sweep figures."""
