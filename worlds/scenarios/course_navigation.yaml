# A procedural navigation course: medium, seed 3, 6 waypoints (husky_sim.courses).
# The course generates the world (fractal ground, obstacles placed on the legs by kind), the
# start pose and the route, checked solvable on the ground-truth occupancy; the duration comes
# from the course (60 s + 12 s per metre of its shortest free path). Another course:
# `--set course.seed=N`, `--set course.difficulty=hard`; one course per seed in a sweep:
# variant husky_sim.courses:course_variant. Same navigator as obstacle_navigation.
name: course_navigation
seed: 0
course: {seed: 3, difficulty: medium, waypoints: 6}
mission:
  precision: 0.5
  stuck_time_s: 40
navigator:
  mode: stop_and_plan
  classifier: cnn
  path_spacing_m: 2.0
  path_precision_m: 0.5
