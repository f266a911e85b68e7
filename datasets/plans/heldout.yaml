# The held-out plan: the thesis' data set once more, by other people from the same
# population, at other sizes and speeds, with another seed. No default, threshold or
# choice is ever made looking at it (DESIGN.md, "How results are earned"). `make run`
# simulates it into the same home as the default plan; `split: heldout` keeps its
# recordings out of the library: the models are the default plan's, tested here.
# - every one of the 11 skills twice by another expert (tested as the thesis tested the
#   expert's second recordings), a little bigger and slower than in the default plan;
# - each skill twice by two other non-experts, smaller and faster;
# - the same two tasks 5 times each by three other operators, each skill drawn around 0.7
#   (not 0.8) of its size, a little slower.
name: heldout
description: Held-out data set - the thesis' skills and tasks by other people, at other sizes and speeds
seed: 20260302
split: heldout                    # its recordings are test recordings only: never templates of the library
start_time: "2026-03-02T09:00:00Z"
workspace_centre_m: [0.52, 0.0, 0.25]

demonstrators:
  expert_2: {draw: expert}
population:
  operator: {draw: novice, count: 3, first: 4}   # operator_4, operator_5, operator_6

tasks:
  task_a: [line_px, updown_z, circle_ccw]
  task_b: [s_shape, updown_z, z_mirrored]

recordings:
  - {demonstrators: [expert_2], skills: all, repeats: 2, role: library, size_scale: 1.1, speed_scale: 0.9}
  - {demonstrators: [operator_4, operator_5], skills: all, repeats: 2, role: demo, size_scale: 0.9, speed_scale: 1.15}
  - {demonstrators: [operator_4, operator_5, operator_6], tasks: [task_a, task_b], repeats: 5, role: demo, size_scale: 0.7, speed_scale: 0.9}
