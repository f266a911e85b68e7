# The default plan: the data set of the thesis, simulated.
# - every one of the 11 skills twice by an expert (the skill library's templates);
# - each skill twice by two non-experts (to measure recognition of imperfect motion);
# - the two task sequences 5 times each by 3 non-expert operators (each skill of a task
#   drawn around 0.8 of its size).
# Lengths in metres, base frame fr3_link0 (x away from the robot, y left, z up).
name: thesis
description: Thesis data set - 11 skills x 2 by an expert, non-expert skills, two 3-skill tasks x 5 x 3 people
seed: 20260105
start_time: "2026-01-05T09:00:00Z"
workspace_centre_m: [0.52, 0.0, 0.25]

# Every person is drawn from a profile's population (README, "Demonstrator profiles"):
# each has their own speed, size habit, tremor, ... deterministic by the seed and the name.
demonstrators:
  expert: {draw: expert}
population:
  operator: {draw: novice, count: 3}   # operator_1, operator_2, operator_3

tasks:
  task_a: [line_px, updown_z, circle_ccw]
  task_b: [s_shape, updown_z, z_mirrored]

recordings:
  - {demonstrators: [expert], skills: all, repeats: 2, role: library}
  - {demonstrators: [operator_1, operator_2], skills: all, repeats: 2, role: demo}
  - {demonstrators: [operator_1, operator_2, operator_3], tasks: [task_a, task_b], repeats: 5, role: demo, size_scale: 0.8}
