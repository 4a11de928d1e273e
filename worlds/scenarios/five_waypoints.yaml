# A short mission: five waypoints on open grass, Lyapunov controller, RTK GNSS heading.
name: five_waypoints
seed: 0
duration: 120
world: ../open_field.yaml
start: {x: 0.0, y: 0.0, yaw: 0}
mission:
  route:
    waypoints_xy: [[3, 0], [6, 1], [8, 3], [8, 6], [6, 8]]
  precision: 0.3
controller: {type: lyapunov}
heading: {source: gnss}
sensors:
  lidar: {enabled: false}
