"""Waypoint tracking and the cross-track error (thesis 5.2.3, eq. 5.10).

A `WaypointTracker` holds the target list (local ENU metres). A waypoint counts as reached when
the robot is within `precision` of it (the thesis' rule); optionally also once the robot has
passed it, i.e. its projection on the current segment lies beyond the target (useful for
controllers that cut corners, such as pure pursuit). The cross-track error is the distance from
the robot to the segment joining the last reached waypoint (or the start position) and the
current target, measured perpendicular to its line while the robot is still short of the
segment's start (see `cross_track_distance`); `CrossTrackStatistics` keeps its running mean
(5.10) and maximum.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from husky_sim.errors import InputError


def point_segment_distance(
    point: tuple[float, float], start: tuple[float, float], end: tuple[float, float]
) -> float:
    """Euclidean distance (m) from a point to the closed segment start-end (a point if equal)."""
    px, py = point[0] - start[0], point[1] - start[1]
    sx, sy = end[0] - start[0], end[1] - start[1]
    squared = sx * sx + sy * sy
    fraction = 0.0 if squared == 0.0 else min(max((px * sx + py * sy) / squared, 0.0), 1.0)
    return math.hypot(px - fraction * sx, py - fraction * sy)


def cross_track_distance(
    point: tuple[float, float], start: tuple[float, float], end: tuple[float, float]
) -> float:
    """Cross-track error (m) of a point against the track start -> end.

    The distance to the segment, except short of `start` (projection before it), where it is
    the perpendicular distance to the segment's line. A waypoint counts as reached up to
    `precision` short of it, so the robot starts each new segment behind its start point;
    measuring to that point would score the reach radius itself as cross-track error (every
    switch would read ~precision: 0.5 m on the field route, where the thesis measured a
    0.173 m maximum). Past `end`, the distance to `end` is kept: overshoot is real error.
    """
    px, py = point[0] - start[0], point[1] - start[1]
    sx, sy = end[0] - start[0], end[1] - start[1]
    squared = sx * sx + sy * sy
    if squared == 0.0:
        return math.hypot(px, py)
    fraction = (px * sx + py * sy) / squared
    if fraction < 0.0:
        return abs(sx * py - sy * px) / math.sqrt(squared)
    fraction = min(fraction, 1.0)
    return math.hypot(px - fraction * sx, py - fraction * sy)


@dataclass
class CrossTrackStatistics:
    """Running mean and max of the cross-track error over control ticks (m)."""

    count: int = 0
    total: float = 0.0
    maximum: float = 0.0

    def add(self, value: float) -> None:
        self.count += 1
        self.total += value
        self.maximum = max(self.maximum, value)

    @property
    def mean(self) -> float:
        """Mean XTE (m), eq. 5.10; 0 before any sample."""
        return self.total / self.count if self.count else 0.0


@dataclass
class WaypointTracker:
    """Targets in order; `update` advances past reached ones and reports the current index.

    waypoints: (N, 2) x, y in metres. start: the robot position the first segment starts from.
    precision: reach radius in metres. advance_when_passed: also advance once the robot's
    projection on the current segment goes beyond the target.
    """

    waypoints: np.ndarray
    start: tuple[float, float]
    precision: float = 0.10
    advance_when_passed: bool = False
    target_index: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        points = np.asarray(self.waypoints, dtype=float)
        if points.ndim != 2 or points.shape[1] != 2 or len(points) == 0:
            raise InputError(f"waypoints: expected an (N >= 1, 2) array, got shape {points.shape}")
        if not np.all(np.isfinite(points)):
            raise InputError("waypoints: expected finite coordinates, got NaN or infinity")
        if not (math.isfinite(self.precision) and self.precision > 0.0):
            raise InputError(f"precision: expected a positive number, got {self.precision}")
        self.waypoints = points
        self.start = (float(self.start[0]), float(self.start[1]))

    @property
    def finished(self) -> bool:
        """True once the last waypoint has been reached."""
        return self.target_index >= len(self.waypoints)

    @property
    def target(self) -> tuple[float, float] | None:
        """The current target (x, y) in metres, or None when finished."""
        if self.finished:
            return None
        x, y = self.waypoints[self.target_index]
        return float(x), float(y)

    @property
    def segment_start(self) -> tuple[float, float]:
        """The last reached waypoint, or the start position before the first is reached."""
        if self.target_index == 0:
            return self.start
        x, y = self.waypoints[min(self.target_index, len(self.waypoints)) - 1]
        return float(x), float(y)

    def update(self, x: float, y: float) -> int:
        """Advance past every target reached from (x, y); return how many were reached now."""
        reached = 0
        while not self.finished and self._reached(x, y):
            self.target_index += 1
            reached += 1
        return reached

    def cross_track_error(self, x: float, y: float) -> float:
        """Distance (m) from (x, y) to the current segment (the last one once finished)."""
        end = self.waypoints[min(self.target_index, len(self.waypoints) - 1)]
        start = self.segment_start if not self.finished else self._last_segment_start()
        return cross_track_distance((x, y), start, (float(end[0]), float(end[1])))

    def _last_segment_start(self) -> tuple[float, float]:
        if len(self.waypoints) < 2:
            return self.start
        x, y = self.waypoints[-2]
        return float(x), float(y)

    def _reached(self, x: float, y: float) -> bool:
        target = self.waypoints[self.target_index]
        if math.hypot(target[0] - x, target[1] - y) < self.precision:
            return True
        if not self.advance_when_passed:
            return False
        start = np.asarray(self.segment_start)
        along = target - start
        squared = float(np.dot(along, along))
        if squared == 0.0:
            return True
        return float(np.dot(np.array([x, y]) - start, along)) > squared


def cross_track_errors(
    xs: np.ndarray, ys: np.ndarray, target_indices: np.ndarray, waypoints: np.ndarray
) -> np.ndarray:
    """XTE (m) per tick from a logged trajectory and its current-target indices.

    target_indices[i] is the index into `waypoints` of the target at tick i (len(waypoints) when
    finished); the first segment starts at the first logged position.
    """
    points = np.asarray(waypoints, dtype=float)
    start = (float(xs[0]), float(ys[0]))
    errors = np.empty(len(xs))
    for tick, (x, y, index) in enumerate(zip(xs, ys, target_indices, strict=True)):
        index = min(int(index), len(points) - 1)
        segment_start = tuple(points[index - 1]) if index > 0 else start
        errors[tick] = cross_track_distance((x, y), segment_start, tuple(points[index]))
    return errors
