"""The navigator's perception step: world frame, crop, blind-zone memory and rings, cache."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from husky_sim.navigation.mission_config import NavigatorConfig
from husky_sim.navigation.sweep_perception import SweepPerception
from husky_sim.types import Pose2D

LIDAR_HEIGHT = 0.7
MOUNT = np.array([0.0, 0.0, LIDAR_HEIGHT])  # the LiDAR above the base's origin


def sweep(stamp: float, xyz: np.ndarray) -> SimpleNamespace:
    points = np.zeros(len(xyz), dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
    points["x"], points["y"], points["z"] = xyz.T
    return SimpleNamespace(stamp=stamp, points=points)


class HeightClassifier:
    """Obstacle: more than 0.1 m above the ground (sensor z > 0.1 - lidar height)."""

    def classify(self, cloud):
        traversable = cloud.points["z"] < 0.1 - LIDAR_HEIGHT
        return SimpleNamespace(
            valid=np.ones(len(cloud.points), dtype=bool),
            traversable_mask=traversable,
            time_s=0.001,
        )


def ground_rings(first: float, last: float = 8.0) -> np.ndarray:
    rings = []
    for radius in np.arange(first, last, 0.3):
        angle = np.linspace(0, 2 * math.pi, int(2 * math.pi * radius / 0.1), endpoint=False)
        rings.append(np.column_stack([radius * np.cos(angle), radius * np.sin(angle)]))
    xy = np.vstack(rings)
    return np.column_stack([xy, np.full(len(xy), -LIDAR_HEIGHT)])  # sensor frame


def test_to_world_turns_and_lifts_the_points_with_the_estimated_pose():
    perception = SweepPerception(NavigatorConfig(), HeightClassifier(), np.array([0.2, 0.0, 0.7]))
    cloud = sweep(0.0, np.array([[1.0, 0.0, -0.7], [0.0, 2.0, 0.3]]))
    world = perception.to_world(cloud, Pose2D(3.0, -1.0, math.pi / 2))
    # Mount 0.2 m ahead of the base, facing +y: sensor x is world +y, sensor y is world -x.
    np.testing.assert_allclose(world, [[3.0, 0.2, 0.0], [1.0, -0.8, 1.0]], atol=1e-6)


def test_a_rock_lost_under_the_lowest_beam_is_recalled_and_caps_the_rings():
    rock = np.array([[2.5 + dx, dy, 0.25 - LIDAR_HEIGHT] for dx in (0, 0.1) for dy in (0, 0.1)])
    config = NavigatorConfig()
    perception = SweepPerception(config, HeightClassifier(), MOUNT)
    first = perception.perceive(sweep(1.0, np.vstack([ground_rings(1.7), rock])), Pose2D(0, 0, 0))
    assert len(first.obstacles) == 4
    # 1.5 m on, the rock is 1 m ahead: under the lowest beam, not in this sweep at all.
    moved = Pose2D(1.5, 0.0, 0.0)
    second = perception.perceive(sweep(2.0, ground_rings(1.7)), moved)
    np.testing.assert_allclose(second.obstacles[:, :2], first.obstacles[:, :2])
    assert second.cloud_map.clearance(np.array([[2.5, 0.0]]))[0] < 0.05
    # No ring point past the rock in its direction: the fill stops at the nearest obstacle.
    rings = second.traversable[len(ground_rings(1.7)) :]  # appended after the real returns
    ahead = rings[np.abs(rings[:, 1]) < 0.05]
    assert ahead[:, 0].max() <= 2.5 + 1e-6  # not out to the ground's 1.7 m (x = 3.2)
    behind = rings[(np.abs(rings[:, 1]) < 0.05) & (rings[:, 0] < 1.5)]
    assert behind[:, 0].min() < 1.5 - 1.7 + 0.3
    # The same sweep from the same pose is not classified again.
    unused = SimpleNamespace(stamp=2.0, points=None)  # classifying it would raise
    assert perception.perceive(unused, moved) is second
    # Without memory (the thesis), the rock is gone.
    forgetful = SweepPerception(NavigatorConfig(blind_memory_s=0.0), HeightClassifier(), MOUNT)
    forgetful.perceive(sweep(1.0, np.vstack([ground_rings(1.7), rock])), Pose2D(0, 0, 0))
    assert len(forgetful.perceive(sweep(2.0, ground_rings(1.7)), moved).obstacles) == 0


def test_overhead_points_are_those_high_above_the_ground_of_their_cell():
    from husky_sim.navigation.sweep_perception import overhead

    ground = np.array([[0.5, 0.5, 0.3], [0.2, 0.8, 0.1], [3.5, 0.5, 1.0]])  # cells (0,0), (3,0)
    obstacles = np.array(
        [
            [0.6, 0.4, 1.2],  # 1.1 m above its cell's lowest ground (0.1): kept
            [0.6, 0.4, 2.5],  # a crown 2.4 m above: overhead
            [3.4, 0.2, 2.5],  # 1.5 m above the ground of its own cell (1.0): overhead
            [3.4, 0.2, 2.1],  # 1.1 m: kept
            [1.5, 0.5, 9.0],  # a cell with no ground seen: kept, whatever its height
        ]
    )
    np.testing.assert_array_equal(
        overhead(obstacles, ground, 1.2), [False, True, True, False, False]
    )
    assert overhead(np.zeros((0, 3)), ground, 1.2).shape == (0,)
    assert not overhead(obstacles, np.zeros((0, 3)), 1.2).any()


def test_a_crown_over_open_ground_does_not_block_but_its_trunk_does():
    ground = ground_rings(1.7)
    angle = np.linspace(0, 2 * math.pi, 60, endpoint=False)
    crown = np.column_stack([4 + 1.5 * np.cos(angle), 1.5 * np.sin(angle), np.full(60, 1.5)])
    trunk = np.column_stack([np.full(5, 4.0), np.zeros(5), np.linspace(-0.6, 1.0, 5)])
    cloud = sweep(1.0, np.vstack([ground, crown, trunk]))
    config = NavigatorConfig()
    seen = SweepPerception(config, HeightClassifier(), MOUNT).perceive(cloud, Pose2D(0, 0, 0))
    # Crown points are 2.2 m up (1.5 + 0.7): left out; so are the trunk's above 1.2 m.
    np.testing.assert_allclose(np.sort(seen.obstacles[:, 2]), [0.1, 0.5, 0.9], atol=1e-6)
    thesis = NavigatorConfig(max_obstacle_height_m=0.0)
    every = SweepPerception(thesis, HeightClassifier(), MOUNT).perceive(cloud, Pose2D(0, 0, 0))
    assert len(every.obstacles) == 60 + 5
