"""Artificial traversable rings in the LiDAR's blind zone around the robot (thesis Fig 8.5b).

A LiDAR 0.7 m up with a 22.5 deg lower field of view sees no ground closer than about 1.7 m, and
the first rings are sparse, so an RRT whose nodes need a traversable point within epsilon cannot
leave the start. As the thesis did, fill the gap with concentric rings of points centred on the
robot, each sector reaching out to the nearest real return in that direction: ground, or an
obstacle when the caller passes them (nothing is known behind an obstacle's visible face, so
nothing is filled there), or `max_radius` where the sector has none within it. The points are
`spacing` apart along and across the rings, so every point of the filled disc lies within
spacing / sqrt(2) of one: keep spacing <= epsilon * sqrt(2) for full support.

The planner's clearance test still rejects ring points near obstacles.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.spatial import cKDTree

from husky_sim.planning.cloud_map import as_point, check_cloud
from husky_sim.planning.planner_config import BlindZoneConfig  # re-exported


def blind_zone_reach(
    traversable: np.ndarray,
    robot_xy: np.ndarray,
    config: BlindZoneConfig = BlindZoneConfig(),  # noqa: B008 - frozen, immutable
) -> np.ndarray:
    """Per sector (config.sectors,), the xy distance (m) to the nearest ground return, capped
    at max_radius. Sector k covers bearings [k, k + 1) * 2 pi / sectors from +x, world frame."""
    cloud = check_cloud(traversable, "traversable", allow_empty=True)
    return _reach(_near(cloud, as_point(robot_xy, "robot_xy"), config), config)


def blind_zone_points(
    traversable: np.ndarray,
    robot_xy: np.ndarray,
    config: BlindZoneConfig = BlindZoneConfig(),  # noqa: B008 - frozen, immutable
    ground_z: float | None = None,
    obstacles: np.ndarray | None = None,
) -> np.ndarray:
    """The artificial ring points (K, 3), world frame. Their z is `ground_z`, or by default the
    median z of the `ground_neighbours` returns nearest the robot (0 with no returns). With
    `obstacles`, no sector reaches past its nearest obstacle point either."""
    cloud = check_cloud(traversable, "traversable", allow_empty=True)
    robot = as_point(robot_xy, "robot_xy")
    return _ring_points(cloud, robot, config, ground_z, _cap(obstacles, robot, config))


def with_blind_zone(
    traversable: np.ndarray,
    robot_xy: np.ndarray,
    config: BlindZoneConfig = BlindZoneConfig(),  # noqa: B008 - frozen, immutable
    ground_z: float | None = None,
    obstacles: np.ndarray | None = None,
) -> np.ndarray:
    """The traversable cloud (N, 2 or 3) followed by the blind-zone points (K, same columns);
    `obstacles` as in `blind_zone_points`."""
    cloud = check_cloud(traversable, "traversable", allow_empty=True)
    robot = as_point(robot_xy, "robot_xy")
    fill = _ring_points(cloud, robot, config, ground_z, _cap(obstacles, robot, config))
    if cloud.shape[1] == 2:
        fill = fill[:, :2]
    return np.vstack([cloud[:, : fill.shape[1]], fill])


def in_blind_zone(
    points: np.ndarray,
    traversable: np.ndarray,
    robot_xy: np.ndarray,
    config: BlindZoneConfig = BlindZoneConfig(),  # noqa: B008 - frozen, immutable
) -> np.ndarray:
    """Mask (N,) of the points (N, 2+) nearer to the robot than the nearest ground return of
    their sector (`blind_zone_reach`): where the traversable cloud says nothing."""
    robot = as_point(robot_xy, "robot_xy")
    reach = blind_zone_reach(traversable, robot, config)
    offset = np.asarray(points, dtype=np.float64)[:, :2] - robot
    distance = np.hypot(offset[:, 0], offset[:, 1])
    inside = distance < config.max_radius
    hidden = np.zeros(len(offset), dtype=bool)
    hidden[inside] = distance[inside] < reach[_sector(offset[inside], config.sectors)]
    return hidden


def _reach(near: np.ndarray, config: BlindZoneConfig) -> np.ndarray:
    """Per-sector reach from the offsets (K, 2+) of the returns within max_radius."""
    offset = near[:, :2]
    reach = np.full(config.sectors, config.max_radius)
    np.minimum.at(reach, _sector(offset, config.sectors), np.hypot(offset[:, 0], offset[:, 1]))
    return reach


def _cap(obstacles: np.ndarray | None, robot: np.ndarray, config: BlindZoneConfig) -> np.ndarray:
    """Per sector, the distance to the nearest obstacle point (max_radius without one)."""
    if obstacles is None:
        return np.full(config.sectors, config.max_radius)
    return blind_zone_reach(obstacles, robot, config)


def _ring_points(
    cloud: np.ndarray,
    robot: np.ndarray,
    config: BlindZoneConfig,
    ground_z: float | None,
    cap: np.ndarray,
) -> np.ndarray:
    near = _near(cloud, robot, config)
    reach = np.minimum(_reach(near, config), cap)
    radii = np.arange(0.0, config.max_radius + 1e-9, config.spacing)
    counts = np.maximum(1, np.ceil(2 * math.pi * radii / config.spacing)).astype(int)
    ring = np.repeat(radii, counts)
    angle = 2 * math.pi * np.concatenate([np.arange(count) / count for count in counts])
    offset = np.column_stack([ring * np.cos(angle), ring * np.sin(angle)])
    inside = ring <= reach[_sector(offset, config.sectors)] + 1e-9
    xy = robot + offset[inside]
    if ground_z is None:
        ground_z = _ground_height(cloud, near, robot, config)
    return np.column_stack([xy, np.full(len(xy), ground_z)])


def _near(cloud: np.ndarray, robot: np.ndarray, config: BlindZoneConfig) -> np.ndarray:
    """Offsets from the robot (xy; z kept) of the points within max_radius of it."""
    dx, dy = cloud[:, 0] - robot[0], cloud[:, 1] - robot[1]
    near = dx * dx + dy * dy <= config.max_radius**2
    offset = cloud[near]
    offset[:, 0] = dx[near]
    offset[:, 1] = dy[near]
    return offset


def _sector(offset: np.ndarray, sectors: int) -> np.ndarray:
    bearing = np.mod(np.arctan2(offset[:, 1], offset[:, 0]), 2 * math.pi)
    return np.minimum((bearing * sectors / (2 * math.pi)).astype(np.intp), sectors - 1)


def _ground_height(
    cloud: np.ndarray, near: np.ndarray, robot: np.ndarray, config: BlindZoneConfig
) -> float:
    """Median z of the `ground_neighbours` returns nearest the robot (0 without any); `near`
    holds the offsets of the returns within max_radius."""
    if len(cloud) == 0 or cloud.shape[1] < 3:
        return 0.0
    if len(near) < config.ground_neighbours:
        near = cloud - np.array([robot[0], robot[1], 0.0])
    squared = near[:, 0] ** 2 + near[:, 1] ** 2
    count = min(config.ground_neighbours, len(near))
    nearest = np.argpartition(squared, count - 1)[:count]
    return float(np.median(near[nearest, 2]))


class _Sweep(NamedTuple):
    """One remembered sweep: its stamp (s), obstacle points (K, 3, world frame) and the
    position_std (m) of the estimate that placed them."""

    stamp: float
    points: np.ndarray
    std: float


class BlindMemory:
    """Obstacle points of recent sweeps, recalled where the current sweep is blind.

    The LiDAR loses a low rock under its lowest beam (a 0.25 m rock within about 1.1 m) and a
    trunk nearer than its minimum range, just as the robot gets close. The obstacle points of
    the sweeps of the last `seconds` are kept (world frame) and, for a new sweep, those that lie
    in its blind zone (`in_blind_zone`: nearer than the ground it sees in their sector) join its
    obstacles; wherever the new sweep sees the ground, it alone decides. With `cell` > 0, a
    sweep keeps one point per `cell`-sized xy square (the first): a trunk's or a wall's face
    returns tens of points per square centimetre, and the planner's map keeps one per 5 cm
    (CloudMap's obstacle voxels). Each sweep keeps the position_std of the estimate that placed
    it, so that a recall can leave out sweeps placed far more or less surely than the new one.
    """

    def __init__(
        self,
        seconds: float,
        config: BlindZoneConfig = BlindZoneConfig(),  # noqa: B008 - frozen, immutable
        cell: float = 0.0,
    ) -> None:
        self.seconds = seconds
        self.config = config
        self.cell = float(cell)
        self._sweeps: list[_Sweep] = []

    def clear(self) -> None:
        """Forget every sweep kept so far."""
        self._sweeps = []

    def recall(
        self,
        stamp: float,
        robot_xy: np.ndarray,
        traversable: np.ndarray,
        seen: np.ndarray | None = None,
        defer_m: float = 0.0,
        position_std: float = 0.0,
        std_gap_m: float = 0.0,
    ) -> np.ndarray:
        """The remembered points (K, 3) of sweeps older than `stamp` by at most `seconds`
        that lie in the blind zone of the sweep `stamp` (its traversable cloud), about
        `robot_xy`; with `seen` (the sweep's own obstacle points) and defer_m > 0, none within
        defer_m (xy) of one of those: where the sweep sees an obstacle, it places it (a
        remembered copy sits wherever the pose estimate of its sweep put it: a wall 0.4 m off
        under an RTK float fix beside it); with std_gap_m > 0, only the sweeps whose estimate's
        position_std differs from the new one's (`position_std`, m) by at most std_gap_m:
        under RTK fixed (0.02 m) a sweep placed under float (0.2-0.35 m) is off by the float
        error, and its copy of a box 0.3 m nearer put a free goal beside it inside (fresh
        course 3019). Older sweeps are forgotten."""
        self._sweeps = [sweep for sweep in self._sweeps if 0 < stamp - sweep.stamp <= self.seconds]
        robot = as_point(robot_xy, "robot_xy")
        kept = [np.empty((0, 3))]
        for _, points, std in self._sweeps:  # a box around the blind zone first: cheap
            if std_gap_m > 0.0 and abs(std - position_std) > std_gap_m:
                continue
            kept.append(points[np.abs(points[:, :2] - robot).max(axis=1) <= self.config.max_radius])
        kept = np.vstack(kept)
        kept = kept[in_blind_zone(kept, traversable, robot, self.config)]
        if defer_m > 0.0 and seen is not None and len(seen) and len(kept):
            reach = self.config.max_radius + defer_m
            seen_xy = seen[np.abs(seen[:, :2] - robot).max(axis=1) <= reach, :2]
            if len(seen_xy):
                distance, _ = cKDTree(seen_xy).query(kept[:, :2], distance_upper_bound=defer_m)
                kept = kept[~np.isfinite(distance)]
        return kept

    def remember(
        self,
        stamp: float,
        obstacles: np.ndarray,
        robot_xy: np.ndarray | None = None,
        within_m: float = math.inf,
        position_std: float = 0.0,
    ) -> None:
        """Keep a sweep's obstacle points (N, 3), world frame (once per stamp), placed by an
        estimate of this position_std (m); with `robot_xy`, only those within within_m (xy) of
        it: a point's place is off by the pose estimate's heading error times its range (a wall
        seen from 6 m under a 3 deg error comes back 0.3 m nearer the robot), and what the
        blind zone loses is near."""
        if self.seconds > 0 and all(sweep.stamp != stamp for sweep in self._sweeps):
            points = check_cloud(obstacles, "obstacles", allow_empty=True)
            if robot_xy is not None and math.isfinite(within_m):
                robot = as_point(robot_xy, "robot_xy")
                offset = points[:, :2] - robot
                points = points[np.einsum("ij,ij->i", offset, offset) <= within_m**2]
            if self.cell > 0.0 and len(points):
                cells = np.floor(points[:, :2] / self.cell).astype(np.int64)
                _, first = np.unique(cells[:, 0] * 2**32 + cells[:, 1], return_index=True)
                points = points[np.sort(first)]
            self._sweeps.append(_Sweep(stamp, points, float(position_std)))
