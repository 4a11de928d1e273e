# Navigation through the vegetation meadow (worlds/vegetation.yaml): 8 waypoints, 85 m of
# shortest free path (ground-truth occupancy, 0.4 m robot disc). The route drives into tall
# grass (waypoints 1, 4, 8 lie in patches, leg 5->6 crosses one), through the hedge gap
# (leg 2->3 at x = -8), the ditch crossing (leg 4->5 at x = 16, y = -6.8) and the curb gap
# (leg 6->7 at y = 8, x = 16). Rocks hide in the grass 2.8 m from waypoint 1 and in the patch
# at (6, 0) east of leg 3->4; bush centres stand 2.9-4.1 m off legs 1->2, 2->3 and 4->5.
# Duration: 60 s + 12 s per metre. Same navigator as obstacle_navigation.
name: vegetation_navigation
seed: 0
duration: 1080
world: ../vegetation.yaml
start: {x: -20.0, y: -20.0, yaw: 63}
mission:
  route:
    waypoints_xy: [[-16.0,-12.0],[-11.0,0.0],[-4.0,0.0],[2.0,-8.0],[19.0,-6.5],[19.0,4.0],[13.0,12.0],[2.0,17.0]]
  precision: 0.5
  stuck_time_s: 40
navigator:
  mode: stop_and_plan
  classifier: cnn
  path_spacing_m: 2.0
  path_precision_m: 0.5
