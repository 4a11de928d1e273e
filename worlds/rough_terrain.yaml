# 60 m x 60 m of seeded fractal terrain (0.5 m peak to peak) with scattered rocks and trees.
name: rough_terrain
size: [60, 60]
seed: 7
terrain:
  type: fractal
  resolution: 0.25
  amplitude: 0.5
  roughness: 2.4
  surface: ground
keepout:
  - [0, 0, 4]
scatter:
  - {type: rock, count: 40, region: [-28, -28, 28, 28], size_min: [0.4, 0.3, 0.25], size_max: [1.2, 1.0, 0.8], spacing: 1.0}
  - {type: tree, count: 25, region: [-28, -28, 28, 28], size_min: [0.25, 2.0, 4.0], size_max: [0.5, 4.0, 8.0], spacing: 2.0}
