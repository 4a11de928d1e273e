# Chapter 7's field experiment: the recorded 173 m loop, resampled to 1.2 m, 0.5 m tolerance,
# Lyapunov gains, RTK GNSS, on open ground at the campus reference.
name: route_campus_loop
seed: 0
duration: 1500
world: ../open_field.yaml
start: {x: 4.0, y: 3.0, yaw: 0}
mission:
  route: {csv: ../routes/campus_loop.csv, sampling_distance: 1.2}
  precision: 0.5
controller: {type: lyapunov}
heading: {source: gnss}
sensors:
  lidar: {enabled: false}
