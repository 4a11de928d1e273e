"""Plane geometry of a course: obstacle footprints, distances between them, and leg frames.

A footprint is a convex polygon dilated by a radius (a rounded polygon): a box, wall, car or
rock is its rotated rectangle of full extents (for a rock, the rectangle around its ellipse, so
distances are never overestimated), a tree its trunk (a point dilated by the trunk's radius;
the crown is above the robot). Every length is in metres, every point local ENU (x east,
y north), every yaw in radians from +x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from husky_sim.sim.world_config import ObstacleConfig


@dataclass(frozen=True)
class Footprint:
    """A convex polygon (vertices (N, 2), counter-clockwise; one vertex: a point, two: a
    segment) dilated by `radius` m."""

    vertices: np.ndarray
    radius: float = 0.0


def footprint(obstacle: ObstacleConfig) -> Footprint:
    """The ground footprint of one obstacle (what the robot cannot drive through)."""
    x, y = obstacle.pos
    length, width, _ = obstacle.extents
    if obstacle.type == "tree":
        return Footprint(np.array([[x, y]], dtype=float), length / 2.0)
    return Footprint(rectangle((x, y), obstacle.yaw, length, width))


def rectangle(centre: tuple[float, float], yaw: float, length: float, width: float) -> np.ndarray:
    """Corners (4, 2), counter-clockwise, of a `length` x `width` rectangle turned by `yaw`."""
    cos, sin = math.cos(yaw), math.sin(yaw)
    half = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=float) * [length / 2, width / 2]
    rotation = np.array([[cos, -sin], [sin, cos]])
    return np.asarray(centre, dtype=float) + half @ rotation.T


def segment_point_distance(a: np.ndarray, b: np.ndarray, point: np.ndarray) -> float:
    """Distance from `point` to the segment a-b."""
    return float(_points_to_segments(np.asarray([point], float), np.array([a, b], float))[0, 0])


def segment_distance(a1: np.ndarray, a2: np.ndarray, b1: np.ndarray, b2: np.ndarray) -> float:
    """Distance between the segments a1-a2 and b1-b2 (0 where they cross)."""
    first, second = np.array([a1, a2], float), np.array([b1, b2], float)
    if _crossing(first, second):
        return 0.0
    return float(
        min(_points_to_segments(first, second).min(), _points_to_segments(second, first).min())
    )


def _points_to_segments(points: np.ndarray, chain: np.ndarray) -> np.ndarray:
    """(M, K): distance from each of M points to each of the K segments chain[k]-chain[k+1]."""
    starts, spans = chain[:-1], np.diff(chain, axis=0)
    squared = np.einsum("ij,ij->i", spans, spans)
    relative = points[:, None, :] - starts[None, :, :]
    fraction = np.einsum("mkj,kj->mk", relative, spans) / np.where(squared > 0, squared, 1.0)
    fraction = np.clip(fraction, 0.0, 1.0)
    nearest = starts[None, :, :] + fraction[:, :, None] * spans[None, :, :]
    return np.hypot(*(nearest - points[:, None, :]).transpose(2, 0, 1))


def _crossing(first: np.ndarray, second: np.ndarray) -> bool:
    """Whether a segment of the closed or open chain `first` properly crosses one of `second`
    (chains as (N, 2) vertex lists, consecutive vertices joined)."""
    a1, a2 = first[:-1][:, None, :], first[1:][:, None, :]
    b1, b2 = second[:-1][None, :, :], second[1:][None, :, :]

    def side(p, q, r):
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
            r[..., 0] - p[..., 0]
        )

    crossed = (side(b1, b2, a1) * side(b1, b2, a2) < 0) & (side(a1, a2, b1) * side(a1, a2, b2) < 0)
    return bool(crossed.any())


def _closed(vertices: np.ndarray) -> np.ndarray:
    """The polygon's boundary as a chain (first vertex repeated at the end; a point or a
    segment as itself)."""
    return vertices if len(vertices) <= 2 else np.vstack([vertices, vertices[:1]])


def _points_to_polygon(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Distance from each point (M, 2) to a convex polygon (0 inside it)."""
    if len(vertices) == 1:
        return np.hypot(*(points - vertices[0]).T)
    distance = _points_to_segments(points, _closed(vertices)).min(axis=1)
    if len(vertices) >= 3:
        edges = np.roll(vertices, -1, axis=0) - vertices
        relative = points[:, None, :] - vertices[None, :, :]
        cross = edges[None, :, 0] * relative[..., 1] - edges[None, :, 1] * relative[..., 0]
        distance[np.all(cross >= 0.0, axis=1)] = 0.0
    return distance


def point_distance(shape: Footprint, point: tuple[float, float] | np.ndarray) -> float:
    """Distance (m) from `point` to the footprint's surface (0 inside it)."""
    distance = _points_to_polygon(np.asarray([point], dtype=float), shape.vertices)[0]
    return max(0.0, float(distance) - shape.radius)


def footprint_distance(first: Footprint, second: Footprint) -> float:
    """Distance (m) between two footprints (0 where they touch or overlap)."""
    a, b = first.vertices, second.vertices
    distance = float(
        min(_points_to_polygon(a, b).min(), _points_to_polygon(b, a).min())
    )  # convex shapes apart: their nearest points include a vertex of one of them
    if distance > 0.0 and len(a) > 1 and len(b) > 1 and _crossing(_closed(a), _closed(b)):
        distance = 0.0  # crossed without a vertex inside the other (a plus sign)
    return max(0.0, distance - first.radius - second.radius)


@dataclass(frozen=True)
class LegFrame:
    """A leg from `start` to `goal`: s along it (m from start), t to its left (m)."""

    start: tuple[float, float]
    goal: tuple[float, float]

    @property
    def length(self) -> float:
        return math.hypot(self.goal[0] - self.start[0], self.goal[1] - self.start[1])

    @property
    def yaw(self) -> float:
        """Heading (rad) from start to goal."""
        return math.atan2(self.goal[1] - self.start[1], self.goal[0] - self.start[0])

    def at(self, along: float, left: float = 0.0) -> tuple[float, float]:
        """The point `along` m from the start and `left` m to the left of the leg."""
        cos, sin = math.cos(self.yaw), math.sin(self.yaw)
        return (
            self.start[0] + along * cos - left * sin,
            self.start[1] + along * sin + left * cos,
        )
