# A week after the thesis' session: an operator shows a task with a motion the library
# lacks (a figure eight), then the figure eight alone, twice. Simulated into the same home
# as the default plan, it is the walkthrough of README, "The person in the loop".
name: new_motion
description: One task with a new motion (line, then a figure eight) and the figure eight alone, by a non-expert
seed: 20260112
people_seed: 20260105   # the thesis plan's: operator_1 is the same person as in that session
start_time: "2026-01-12T09:00:00Z"
workspace_centre_m: [0.52, 0.0, 0.25]

demonstrators:
  operator_1: {draw: novice}

tasks:
  line_then_eight: [line_px, figure_eight]

recordings:
  - {demonstrators: [operator_1], tasks: [line_then_eight], repeats: 1, role: demo}
  - {demonstrators: [operator_1], skills: [figure_eight], repeats: 2, role: demo}
