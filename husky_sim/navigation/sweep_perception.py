"""One LiDAR sweep made ready for the planner: the perception step of the thesis' Fig 8.6.

Classify the sweep (traversable / obstacle), move it to the world frame with the *estimated*
pose (GNSS position, estimated heading) and the LiDAR's mount on the robot, keep what lies
within the crop radius, drop the obstacle points overhead (`overhead`: a crown the robot passes
under), add the obstacles recalled in the LiDAR's blind zone (`BlindMemory`) and the blind-zone
rings, and build the planner's validity map. Done once per sweep and pose.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numba
import numpy as np

from husky_sim.navigation.mission_config import NavigatorConfig
from husky_sim.planning.blind_zone import BlindMemory, with_blind_zone
from husky_sim.planning.cloud_map import CloudMap
from husky_sim.planning.rrt import RrtConfig, build_cloud_map
from husky_sim.types import Pose2D


@dataclass(frozen=True)
class Perception:
    """One classified sweep in the world frame around an estimated pose, with its map."""

    stamp: float
    pose: Pose2D
    classify_time_s: float
    map_time_s: float  # building the validity map: part of the plan time
    traversable: np.ndarray  # (N, 3) world frame, blind-zone rings included
    obstacles: np.ndarray  # (M, 3) world frame, recalled points included
    cloud_map: CloudMap
    within_m: float | None = None  # classified only within this distance of the robot (m)


class SweepPerception:
    """Turns sweeps into `Perception`s with one classifier and one blind-zone memory."""

    def __init__(self, config: NavigatorConfig, classifier, mount: np.ndarray) -> None:
        """mount: the LiDAR site (x, y, z m) in the robot's base frame (RobotGeometry.lidar);
        z is its height above the ground the base stands on. classifier: anything with
        `classify(cloud)` -> an object with `valid`, `traversable_mask` (bool per point) and
        `time_s` (husky_sim.perception.traversability.TraversabilityClassifier)."""
        self.config = config
        self.classifier = classifier
        self._mount = np.array(mount, dtype=float).reshape(3)
        self._memory = BlindMemory(
            config.blind_memory_s, config.blind_zone, cell=0.5 * config.rrt.obstacle_voxel
        )
        self._latest: Perception | None = None

    def perceive(
        self,
        cloud,
        pose: Pose2D,
        robot_radius: float | None = None,
        within_m: float | None = None,
        position_std: float = 0.0,
    ) -> Perception:
        """The sweep `cloud` seen from the estimated `pose` (cached for the same pair);
        `robot_radius`: the cloud map's obstacle margin (m) in place of rrt.robot_radius (the
        navigator's narrowed margin); `within_m`: classify only the points within this
        distance (m) of the robot (None: the whole sweep, cropped at crop_radius_m after);
        `position_std`: the estimate's (m), for the blind-zone memory (blind_memory_std_gap_m)."""
        latest = self._latest
        radius = self.config.rrt.robot_radius if robot_radius is None else robot_radius
        if (
            latest is not None
            and latest.stamp == cloud.stamp
            and latest.pose == pose
            and latest.cloud_map.robot_radius == radius
            and latest.within_m == within_m
        ):
            return latest
        config = self.config
        world = self.to_world(cloud, pose)
        distance = np.hypot(world[:, 0] - pose.x, world[:, 1] - pose.y)
        if within_m is None:  # the whole sweep classified, as it was trained
            classification = self.classifier.classify(cloud)
            near = distance <= config.crop_radius_m
        else:  # only the points within `within_m` classified (a guard's check: far cheaper)
            near = distance <= min(within_m, config.crop_radius_m)
            world = world[near]
            classification = self.classifier.classify(
                dataclasses.replace(cloud, points=cloud.points[near])
            )
            near = np.ones(len(world), dtype=bool)
        usable = near & classification.valid
        traversable = world[usable & classification.traversable_mask]
        seen = world[usable & ~classification.traversable_mask]
        if config.max_obstacle_height_m > 0:
            seen = seen[~overhead(seen, traversable, config.max_obstacle_height_m)]
        robot = np.array([pose.x, pose.y])
        recalled = self._memory.recall(
            cloud.stamp,
            robot,
            traversable,
            seen,
            config.blind_memory_defer_m,
            position_std,
            config.blind_memory_std_gap_m,
        )
        obstacles = np.vstack([seen, recalled])
        self._memory.remember(cloud.stamp, seen, robot, config.blind_memory_range_m, position_std)
        traversable = with_blind_zone(traversable, robot, config.blind_zone, obstacles=obstacles)
        began = time.perf_counter()
        rrt = config.rrt if radius == config.rrt.robot_radius else narrowed(config.rrt, radius)
        cloud_map = build_cloud_map(traversable, obstacles, rrt)
        self._latest = Perception(
            cloud.stamp,
            pose,
            classification.time_s,
            time.perf_counter() - began,
            traversable,
            obstacles,
            cloud_map,
            within_m,
        )
        return self._latest

    @property
    def latest(self) -> Perception | None:
        """The latest perception made (None before the first, or after `forget`)."""
        return self._latest

    def forget(self) -> None:
        """Drop the blind-zone memory (and the cached perception): its points sit where the
        pose estimates of their sweeps put them, and those may have been off."""
        self._memory.clear()
        self._latest = None

    def to_world(self, cloud, pose: Pose2D) -> np.ndarray:
        """Sensor-frame points to the world with the estimated pose: T = [R(yaw) | (x, y, h)],
        (x, y) the mount moved through the yaw, h its height."""
        xyz = np.column_stack([cloud.points["x"], cloud.points["y"], cloud.points["z"]])
        cos, sin = math.cos(pose.yaw), math.sin(pose.yaw)
        mount_x = pose.x + cos * self._mount[0] - sin * self._mount[1]
        mount_y = pose.y + sin * self._mount[0] + cos * self._mount[1]
        world = np.empty_like(xyz, dtype=np.float64)
        world[:, 0] = mount_x + cos * xyz[:, 0] - sin * xyz[:, 1]
        world[:, 1] = mount_y + sin * xyz[:, 0] + cos * xyz[:, 1]
        # A Python float, as the 0.70 m constant it replaces: float32 z + height in float32.
        world[:, 2] = xyz[:, 2] + float(self._mount[2])
        return world


def overhead(
    obstacles: np.ndarray, ground: np.ndarray, height: float, cell: float = 1.0
) -> np.ndarray:
    """Mask (N,) of the obstacle points (N, 3) more than `height` above the lowest ground
    point (M, 3) of their `cell`-sized square; False in cells with no ground point."""
    if len(obstacles) == 0 or len(ground) == 0:
        return np.zeros(len(obstacles), dtype=bool)
    return _overhead(obstacles, ground, float(height), 1.0 / cell)


@numba.njit(cache=True, nogil=True)
def _overhead(obstacles, ground, height, inverse):
    low_x, low_y, high_x, high_y = np.inf, np.inf, -np.inf, -np.inf
    for points in (obstacles, ground):
        for i in range(points.shape[0]):
            low_x, high_x = min(low_x, points[i, 0]), max(high_x, points[i, 0])
            low_y, high_y = min(low_y, points[i, 1]), max(high_y, points[i, 1])
    rows, columns = int((high_x - low_x) * inverse) + 1, int((high_y - low_y) * inverse) + 1
    floor = np.full((rows, columns), np.inf)
    for i in range(ground.shape[0]):
        row, column = int((ground[i, 0] - low_x) * inverse), int((ground[i, 1] - low_y) * inverse)
        floor[row, column] = min(floor[row, column], ground[i, 2])
    above = np.zeros(obstacles.shape[0], dtype=np.bool_)
    for i in range(obstacles.shape[0]):
        row = int((obstacles[i, 0] - low_x) * inverse)
        column = int((obstacles[i, 1] - low_y) * inverse)
        above[i] = obstacles[i, 2] - floor[row, column] > height
    return above


def narrowed(config: RrtConfig, radius: float) -> RrtConfig:
    """The RRT config with obstacle margin `radius` (m); its edge resolution kept within the
    radius's quarter (RrtConfig's own rule)."""
    return dataclasses.replace(
        config, robot_radius=radius, edge_resolution=min(config.edge_resolution, radius / 4)
    )
