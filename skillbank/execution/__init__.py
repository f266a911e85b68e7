"""Execution of task programs: the library's skills as movement primitives (primitives)
and a program chained from them and checked against the FR3's limits before anything
moves (planner)."""
