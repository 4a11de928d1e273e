# A 50 m x 50 m meadow: gently rolling grass (fractal, 0.4 m peak to peak) with patches of tall
# grass the robot may drive through (two hide a rock), bushes, two hedges along x = -8 with a
# 3 m gap at y = -1.5..1.5, a curb line along y = 8 with a 3 m gap at x = 14..17, and a ditch
# along x = 16 with a 3 m crossing at y = -8..-5. Trees and more bushes stand off the route of
# worlds/scenarios/vegetation_navigation.yaml (the keep-out circles below).
name: vegetation
size: [50, 50]
seed: 11
terrain:
  type: fractal
  resolution: 0.25
  amplitude: 0.4
  roughness: 2.4
  surface: grass
obstacles:
  # barriers, each with a gap
  - {type: hedge, pos: [-8, -10.25], yaw: 90, size: [17.5, 1.2, 1.8]}
  - {type: hedge, pos: [-8, 10.25], yaw: 90, size: [17.5, 1.2, 1.8]}
  - {type: curb, pos: [6, 8], yaw: 0, size: [16, 0.3, 0.18]}
  - {type: curb, pos: [20.5, 8], yaw: 0, size: [7, 0.3, 0.18]}
  - {type: ditch, pos: [16, -15], yaw: 90, size: [14, 1.6, 0.7]}
  - {type: ditch, pos: [16, -1.5], yaw: 90, size: [7, 1.6, 0.7]}
  # tall grass; two patches hide a rock
  - {type: tall_grass, pos: [-16, -12], yaw: 20, size: [7, 5, 0.7]}
  - {type: rock, pos: [-14, -14], yaw: 30, size: [0.6, 0.5, 0.35]}
  - {type: tall_grass, pos: [1, -9], yaw: -10, size: [7, 5, 0.5]}
  - {type: tall_grass, pos: [6, 0], yaw: 35, size: [5, 4, 0.8]}
  - {type: rock, pos: [7.2, 1.4], yaw: 0, size: [0.7, 0.6, 0.4]}
  - {type: tall_grass, pos: [19, -1], yaw: 0, size: [4, 5, 0.6]}
  - {type: tall_grass, pos: [-17, 12], yaw: 0, size: [6, 4, 0.6]}
  - {type: tall_grass, pos: [2, 17], yaw: 60, size: [6, 5, 0.9]}
  # bushes near the route
  - {type: bush, pos: [-10, -5], size: [1.8, 1.4, 1.2]}
  - {type: bush, pos: [-3, 4], size: [1.5, 1.5, 1.0]}
  - {type: bush, pos: [10, -4], size: [2.0, 1.6, 1.3]}
  - {type: bush, pos: [21, 13], size: [1.6, 1.2, 1.1]}
  - {type: bush, pos: [-2, 12], size: [1.4, 1.2, 0.9]}
  # trees
  - {type: tree, pos: [-20, 2], size: [0.45, 4.0, 8.0]}
  - {type: tree, pos: [8, -18], size: [0.5, 4.5, 9.0]}
  - {type: tree, pos: [21, 20], size: [0.4, 3.5, 7.0]}
keepout:  # the route: start, waypoints and points every 3 m or less along the legs
  - [-20, -20, 2.0]
  - [-18.67, -17.33, 2.0]
  - [-17.33, -14.67, 2.0]
  - [-16, -12, 2.0]
  - [-15, -9.6, 2.0]
  - [-14, -7.2, 2.0]
  - [-13, -4.8, 2.0]
  - [-12, -2.4, 2.0]
  - [-11, 0, 2.0]
  - [-8.67, 0, 2.0]
  - [-6.33, 0, 2.0]
  - [-4, 0, 2.0]
  - [-2.5, -2, 2.0]
  - [-1, -4, 2.0]
  - [0.5, -6, 2.0]
  - [2, -8, 2.0]
  - [4.83, -7.75, 2.0]
  - [7.67, -7.5, 2.0]
  - [10.5, -7.25, 2.0]
  - [13.33, -7, 2.0]
  - [16.17, -6.75, 2.0]
  - [19, -6.5, 2.0]
  - [19, -3.88, 2.0]
  - [19, -1.25, 2.0]
  - [19, 1.38, 2.0]
  - [19, 4, 2.0]
  - [17.5, 6, 2.0]
  - [16, 8, 2.0]
  - [14.5, 10, 2.0]
  - [13, 12, 2.0]
  - [10.8, 13, 2.0]
  - [8.6, 14, 2.0]
  - [6.4, 15, 2.0]
  - [4.2, 16, 2.0]
  - [2, 17, 2.0]
scatter:
  - {type: tree, count: 18, region: [-24, -24, 24, 24], size_min: [0.25, 2.5, 4.0], size_max: [0.5, 4.5, 8.0], spacing: 2.0}
  - {type: bush, count: 14, region: [-24, -24, 24, 24], size_min: [0.8, 0.7, 0.6], size_max: [2.2, 1.8, 1.4], spacing: 1.0}
  - {type: rock, count: 10, region: [-24, -24, 24, 24], size_min: [0.3, 0.3, 0.2], size_max: [0.8, 0.7, 0.5], spacing: 0.8}
  - {type: tall_grass, count: 4, region: [-24, -24, 24, 24], size_min: [2.5, 2.0, 0.3], size_max: [5.0, 4.0, 0.8], spacing: 1.0}
