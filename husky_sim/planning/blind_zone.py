"""Artificial traversable rings in the LiDAR's blind zone around the robot (thesis Fig 8.5b).

A LiDAR 0.7 m up with a 22.5 deg lower field of view sees no ground closer than about 1.7 m, and
the first rings are sparse, so an RRT whose nodes need a traversable point within epsilon cannot
leave the start. As the thesis did, fill the gap with concentric rings of points centred on the
robot, each sector reaching out to the nearest real ground return in that direction (or to
`max_radius` where the sector has none within it, e.g. behind an obstacle). The points are
`spacing` apart along and across the rings, so every point of the filled disc lies within
spacing / sqrt(2) of one: keep spacing <= epsilon * sqrt(2) for full support.

Obstacles are not consulted: the planner's clearance test still rejects ring points near them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from husky_sim.config import constrained
from husky_sim.planning.cloud_map import as_point, check_cloud


@dataclass(frozen=True)
class BlindZoneConfig:
    """Ring fill around the robot; lengths in metres."""

    spacing: float = constrained(0.3, positive=True)  # between rings and between ring points
    max_radius: float = constrained(3.5, positive=True)  # never fill beyond this
    sectors: int = constrained(36, min=1)  # angular sectors, each with its own reach
    ground_neighbours: int = constrained(32, min=1)  # returns averaged for the ring height


def blind_zone_reach(
    traversable: np.ndarray, robot_xy: np.ndarray, config: BlindZoneConfig = BlindZoneConfig()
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
) -> np.ndarray:
    """The artificial ring points (K, 3), world frame. Their z is `ground_z`, or by default the
    median z of the `ground_neighbours` returns nearest the robot (0 with no returns)."""
    cloud = check_cloud(traversable, "traversable", allow_empty=True)
    return _ring_points(cloud, as_point(robot_xy, "robot_xy"), config, ground_z)


def with_blind_zone(
    traversable: np.ndarray,
    robot_xy: np.ndarray,
    config: BlindZoneConfig = BlindZoneConfig(),  # noqa: B008 - frozen, immutable
    ground_z: float | None = None,
) -> np.ndarray:
    """The traversable cloud (N, 2 or 3) followed by the blind-zone points (K, same columns)."""
    cloud = check_cloud(traversable, "traversable", allow_empty=True)
    fill = _ring_points(cloud, as_point(robot_xy, "robot_xy"), config, ground_z)
    if cloud.shape[1] == 2:
        fill = fill[:, :2]
    return np.vstack([cloud[:, : fill.shape[1]], fill])


def _reach(near: np.ndarray, config: BlindZoneConfig) -> np.ndarray:
    """Per-sector reach from the offsets (K, 2+) of the returns within max_radius."""
    offset = near[:, :2]
    reach = np.full(config.sectors, config.max_radius)
    np.minimum.at(reach, _sector(offset, config.sectors), np.hypot(offset[:, 0], offset[:, 1]))
    return reach


def _ring_points(
    cloud: np.ndarray, robot: np.ndarray, config: BlindZoneConfig, ground_z: float | None
) -> np.ndarray:
    near = _near(cloud, robot, config)
    reach = _reach(near, config)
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
