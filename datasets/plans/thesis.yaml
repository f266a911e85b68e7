# The default plan: the data set of the thesis, simulated.
# - every one of the 11 skills twice by an expert (the skill library's templates);
# - each skill twice by two non-experts (to measure recognition of imperfect motion);
# - the two task sequences 5 times each by 3 non-expert operators.
# Lengths in metres, base frame fr3_link0 (x away from the robot, y left, z up).
name: thesis
description: Thesis data set - 11 skills x 2 by an expert, non-expert skills, two 3-skill tasks x 5 x 3 people
seed: 20260105
start_time: "2026-01-05T09:00:00Z"
workspace_centre_m: [0.52, 0.0, 0.25]

demonstrators:
  expert: {profile: expert}
  operator_1: {profile: novice}
  operator_2: {profile: novice, tremor_rms_mm: 1.0, hesitations_per_skill: 1.5}
  operator_3: {profile: novice, speed_variation: 0.4, corner_overlap: 0.3}

tasks:
  task_a: [line_px, updown_z, circle_ccw]
  task_b: [s_shape, updown_z, z_mirrored]

recordings:
  - {demonstrators: [expert], skills: all, repeats: 2, role: library}
  - {demonstrators: [operator_1, operator_2], skills: all, repeats: 2, role: demo}
  - {demonstrators: [operator_1, operator_2, operator_3], tasks: [task_a, task_b], repeats: 5, role: demo, size_scale: 0.8}
