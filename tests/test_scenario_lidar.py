"""Another LiDAR in a scenario: the navigator drives on a VLP-16 mounted higher, and refuses a
tilted mount it cannot turn into the world."""

import pytest

import husky_sim
from husky_sim.errors import InputError


def test_the_navigator_drives_the_obstacle_course_on_a_vlp16_at_1_2_m():
    overrides = {
        "sensors.lidar.model": "VLP-16",
        "sensors.lidar.mount_position": [0.2, 0.0, 1.2],
        "duration": 60,
    }
    result = husky_sim.run("obstacle_navigation", set=overrides)
    assert result.metrics.waypoints_reached >= 1 and result.metrics.collisions == 0
    assert result.metrics.lidar_sweeps > 0


def test_a_tilted_lidar_is_refused_for_the_navigator():
    with pytest.raises(InputError, match=r"sensors.lidar.mount_rpy: the navigator needs a level"):
        husky_sim.run("obstacle_navigation", set={"sensors.lidar.mount_rpy": [0, 10, 0]})
