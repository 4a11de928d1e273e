# The obstacle course: the replacement for the thesis' Gazebo test world (Figs 8.8-8.11).
# A circular route of 12 waypoints, radius 18 m, counter-clockwise from (18, 0):
#   waypoint k at (18 cos 30k, 18 sin 30k) deg; the 12th is the start again.
# Legs that need a detour: 2->3 (parked car), 5->6 (wall), 8->9 (crate row), 10->11 (tree);
# waypoint 4 is hidden from waypoint 3 behind a 2.5 m wall (goal not visible -> re-plan).
name: obstacle_course
size: [70, 70]
seed: 3
terrain:
  type: flat
  surface: grass
obstacles:
  # on the route
  - {type: car, pos: [4.5, 16.8], yaw: 75}
  - {type: wall, pos: [-5.81, 16.45], yaw: 105, size: [5.0, 0.3, 2.5]}
  - {type: wall, pos: [-16.8, 4.5], yaw: 165, size: [6.0, 0.3, 2.0]}
  - {type: box, pos: [-4.5, -16.8], yaw: 75, size: [3.5, 1.2, 1.2]}
  - {type: tree, pos: [12.73, -12.73], size: [0.5, 3.0, 7.0]}
  # around the route
  - {type: building, pos: [0, 30], yaw: 0, size: [16, 8, 9]}
  - {type: building, pos: [-30, -5], yaw: 90, size: [14, 7, 6]}
  - {type: car, pos: [27, 6], yaw: 90}
  - {type: car, pos: [27, 1], yaw: 90}
  - {type: car, pos: [27, -4], yaw: 90}
  - {type: wall, pos: [24, -20], yaw: 45, size: [10, 0.3, 1.5]}
keepout:  # the route (every waypoint and leg midpoint) and a 10 m plaza in the middle
  - [0.0, 0.0, 10.0]
  - [18.00, 0.00, 3.5]
  - [16.79, 4.50, 3.5]
  - [15.59, 9.00, 3.5]
  - [12.29, 12.29, 3.5]
  - [9.00, 15.59, 3.5]
  - [4.50, 16.79, 3.5]
  - [0.00, 18.00, 3.5]
  - [-4.50, 16.79, 3.5]
  - [-9.00, 15.59, 3.5]
  - [-12.29, 12.29, 3.5]
  - [-15.59, 9.00, 3.5]
  - [-16.79, 4.50, 3.5]
  - [-18.00, 0.00, 3.5]
  - [-16.79, -4.50, 3.5]
  - [-15.59, -9.00, 3.5]
  - [-12.29, -12.29, 3.5]
  - [-9.00, -15.59, 3.5]
  - [-4.50, -16.79, 3.5]
  - [-0.00, -18.00, 3.5]
  - [4.50, -16.79, 3.5]
  - [9.00, -15.59, 3.5]
  - [12.29, -12.29, 3.5]
  - [15.59, -9.00, 3.5]
  - [16.79, -4.50, 3.5]
scatter:
  - {type: tree, count: 120, region: [-34, -34, 34, 34], size_min: [0.25, 2.0, 4.0], size_max: [0.6, 4.5, 9.0], spacing: 1.5}
  - {type: rock, count: 60, region: [-34, -34, 34, 34], size_min: [0.3, 0.3, 0.2], size_max: [1.0, 0.8, 0.6], spacing: 0.8}
  - {type: box, count: 15, region: [-34, -34, 34, 34], size_min: [0.6, 0.6, 0.5], size_max: [1.5, 1.5, 1.2], spacing: 1.0}
