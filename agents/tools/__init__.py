"""Tools that compose the agents' pure cores or processes (demo, eval, gait characterization).

Not an agent: no bus presence of its own beyond what each tool needs, and the only place
where cores of several agents meet in one process (the Monte Carlo evaluator)."""
