# The thesis' obstacle test (Figs
# 8.8-8.11). A 12-waypoint loop of radius 18 m through the obstacle course, 0.5 m tolerance,
# RRT with epsilon 0.4 m and 1000 nodes, the robot stopping to classify and plan.
name: obstacle_navigation
seed: 0
duration: 1500
world: ../obstacle_course.yaml
start: {x: 18.0, y: 0.0, yaw: 90}
mission:
  route:
    waypoints_xy: [[15.588,9.0],[9.0,15.588],[0.0,18.0],[-9.0,15.588],[-15.588,9.0],[-18.0,0.0],[-15.588,-9.0],[-9.0,-15.588],[-0.0,-18.0],[9.0,-15.588],[15.588,-9.0],[18.0,-0.0]]
  precision: 0.5
  stuck_time_s: 40
navigator:
  mode: stop_and_plan
  classifier: cnn
  path_spacing_m: 2.0
  path_precision_m: 0.5
