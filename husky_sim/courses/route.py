"""A course's route: a start pose and K waypoints, a seeded random walk inside the world.

Each leg is `leg_length_m` long (uniform) and turns at most MAX_TURN from the one before, every
waypoint stays WAYPOINT_MARGIN_M inside the world's edge and LEG_SEPARATION_M from the start,
from the other waypoints and from every leg it is not the end of, so that what is placed on one
leg lies on no other. A walk that runs into a corner starts over (same stream: deterministic).
Local ENU metres, yaw in radians from +x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from husky_sim.courses.config import CourseConfig
from husky_sim.courses.geometry import segment_distance
from husky_sim.errors import InputError

WAYPOINT_MARGIN_M = 4.0  # from the world's edge (the issue asks for at least 3 m)
LEG_SEPARATION_M = 6.0
MAX_TURN = math.radians(110.0)
_PROPOSALS = 60  # per waypoint, before the walk starts over
_RESTARTS = 40


@dataclass(frozen=True)
class Route:
    """The start (x, y m; yaw rad, facing the first waypoint) and the waypoints (x, y m)."""

    start: tuple[float, float]
    start_yaw: float
    waypoints: tuple[tuple[float, float], ...]

    @property
    def points(self) -> tuple[tuple[float, float], ...]:
        """The start and the waypoints, in driving order."""
        return (self.start, *self.waypoints)

    @property
    def legs(self) -> tuple[tuple[tuple[float, float], tuple[float, float]], ...]:
        """(from, to) of each leg."""
        points = self.points
        return tuple(zip(points[:-1], points[1:], strict=True))


def draw_route(config: CourseConfig, rng: np.random.Generator) -> Route:
    """A route of config.waypoints legs inside config.size; InputError if none fits."""
    half = 0.5 * np.asarray(config.size, dtype=float) - WAYPOINT_MARGIN_M
    for _ in range(_RESTARTS):
        start = tuple(float(v) for v in np.round(rng.uniform(-half, half), 3))
        heading = float(rng.uniform(-math.pi, math.pi))
        points = [start]
        for _index in range(config.waypoints):
            step = _next_point(points, heading, config, half, rng)
            if step is None:
                break
            point, heading = step
            points.append(point)
        else:
            first = np.subtract(points[1], points[0])
            yaw = math.radians(round(math.degrees(math.atan2(first[1], first[0])), 2))
            return Route(points[0], yaw, tuple(points[1:]))  # type: ignore[arg-type]
    raise InputError(
        f"waypoints: cannot fit {config.waypoints} legs of {config.leg_length_m[0]:g}-"
        f"{config.leg_length_m[1]:g} m in a {config.size[0]:g} x {config.size[1]:g} m world"
    )


def _next_point(
    points: list[tuple[float, float]],
    heading: float,
    config: CourseConfig,
    half: np.ndarray,
    rng: np.random.Generator,
) -> tuple[tuple[float, float], float] | None:
    """The next waypoint and the heading of the leg to it (None if no proposal fits)."""
    last = np.asarray(points[-1])
    first_leg = len(points) == 1
    for _ in range(_PROPOSALS):
        length = rng.uniform(*config.leg_length_m)
        turn = rng.uniform(-math.pi, math.pi) if first_leg else rng.uniform(-MAX_TURN, MAX_TURN)
        direction = heading + turn
        candidate = np.round(
            last + length * np.array([math.cos(direction), math.sin(direction)]), 3
        )
        if np.any(np.abs(candidate) > half):
            continue
        if any(np.hypot(*(candidate - point)) < LEG_SEPARATION_M for point in points):
            continue
        earlier = zip(points[:-2], points[1:-1], strict=True)  # legs not ending at `last`
        if any(segment_distance(last, candidate, a, b) < LEG_SEPARATION_M for a, b in earlier):
            continue
        return (float(candidate[0]), float(candidate[1])), float(direction)
    return None
