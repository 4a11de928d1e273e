"""The shipped meadow: the navigator with the shipped CNN drives into tall grass to a waypoint
inside a patch (grass is traversable, the rock hidden 2.8 m away is not)."""

import numpy as np

import husky_sim


def test_the_robot_drives_into_the_tall_grass_to_its_first_waypoint():
    overrides = {"mission.route.waypoints_xy": [[-16.0, -12.0]], "duration": 120}
    result = husky_sim.run("vegetation_navigation", set=overrides)
    metrics = result.metrics
    assert metrics.success and metrics.waypoints_reached == 1 and metrics.collisions == 0
    assert metrics.false_skips == 0 and not metrics.skips
    # The patch: 7 x 5 m about (-16, -12), turned 20 deg; the robot ends inside it.
    x, y = result.trajectory["x"][-1], result.trajectory["y"][-1]
    yaw = np.radians(20.0)
    along = (x + 16.0) * np.cos(yaw) + (y + 12.0) * np.sin(yaw)
    across = -(x + 16.0) * np.sin(yaw) + (y + 12.0) * np.cos(yaw)
    assert abs(along) < 3.5 and abs(across) < 2.5
    assert np.hypot(x + 16.0, y + 12.0) < 0.6
