"""terresoro's agents: camera, planner, actuator, recorder and sim. Each is a thin shell
(``agent.py``) around pure logic; no agent imports another."""
