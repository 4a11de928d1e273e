# An open-loop drive through the obstacle course with the full sensor suite (40 s): along the
# route's first arc, then in to the middle of the ring. A quick look at the sensors in rerun.
name: sensor_drive
seed: 0
duration: 40
world: ../obstacle_course.yaml
start: {x: 18.0, y: 0.0, yaw: 90}
commands:
  - [0.0, 0.5, 0.0278]   # follow the 18 m circle
  - [12.0, 0.0, 0.8]     # turn toward the centre
  - [14.0, 0.5, 0.0]
  - [34.0, 0.0, 0.0]
