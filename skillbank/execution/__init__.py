"""Execution of task programs: the library's skills as movement primitives (primitives), a
program chained from them and checked against the FR3's limits before anything moves
(planner), run on the simulated FR3 (controller) and recorded like a teaching session
(programs)."""
