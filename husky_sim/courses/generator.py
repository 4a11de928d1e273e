"""Seeded procedural navigation courses, each checked solvable on the ground-truth occupancy.

    from husky_sim.courses import CourseConfig, generate_course

    course = generate_course(CourseConfig(seed=3, difficulty="medium"))
    course.world, course.start, course.waypoints, course.features, course.legs

Attempt a of seed s draws from `numpy.random.default_rng([s, a, stream])`, one stream each for
the route, the features, the clutter and the terrain: the same config gives the same course.
An attempt is kept when, on its world's ground-truth occupancy (husky_sim.sim.occupancy), the
start is START_CLEARANCE_M clear of every footprint, no waypoint lies in one, and a disc of the
robot's radius can drive every leg (to within the mission's 0.5 m of its waypoint); otherwise
the next attempt is drawn. Each leg keeps its shortest such path's length, the denominator of a
benchmark's path-length ratio.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from husky_sim.courses.config import CourseConfig
from husky_sim.courses.features import Feature
from husky_sim.courses.layout import (
    START_CLEARANCE_M,
    perimeter_fence,
    place_clutter,
    place_features,
)
from husky_sim.courses.route import Route, draw_route
from husky_sim.errors import InputError
from husky_sim.sim.simulation import StartPose
from husky_sim.sim.world_config import TerrainConfig, WorldConfig

if TYPE_CHECKING:
    from husky_sim.sim.occupancy import Occupancy

REACH_WITHIN_M = 0.5  # a waypoint counts as reached this close (the mission's precision)
_ROUTE, _FEATURES, _CLUTTER, _TERRAIN = range(4)  # stream numbers


@dataclass(frozen=True)
class Leg:
    """One leg: from the start or a waypoint to the next waypoint (m, local ENU), its straight
    length and the length of its shortest collision-free path on the ground truth (m)."""

    index: int
    start: tuple[float, float]
    goal: tuple[float, float]
    straight_m: float
    shortest_m: float


@dataclass(frozen=True)
class Course:
    """A generated course: the world, the start pose (yaw rad), the waypoints (m), what was
    placed on each leg, each leg's shortest path, the attempt kept and why the earlier ones
    were not. `occupancy` is the ground truth the check ran on (not part of equality)."""

    config: CourseConfig
    world: WorldConfig
    start: StartPose
    waypoints: tuple[tuple[float, float], ...]
    features: tuple[Feature, ...]
    legs: tuple[Leg, ...]
    attempt: int
    rejected: tuple[str, ...] = ()
    occupancy: Occupancy | None = field(default=None, compare=False, repr=False)

    @property
    def name(self) -> str:
        return self.world.name

    @property
    def shortest_length_m(self) -> float:
        """The route's shortest collision-free length (m): the sum over the legs."""
        return float(sum(leg.shortest_m for leg in self.legs))

    @property
    def duration_s(self) -> float:
        """Simulated seconds a scenario of this course gets: base + per metre of shortest path,
        rounded up to a whole second."""
        config = self.config
        return float(
            math.ceil(config.duration_base_s + config.duration_per_m_s * self.shortest_length_m)
        )


def generate_course(config: CourseConfig) -> Course:
    """The solvable course of `config` (deterministic); InputError if none is found in
    config.max_attempts attempts or the route does not fit the world."""
    rejected: list[str] = []
    for attempt in range(config.max_attempts):
        route, world, features = draw_layout(config, attempt)
        occupancy, lengths, reason = check_solvable(world, route, config.resolution)
        if reason is None:
            legs = tuple(
                Leg(index, a, b, round(math.dist(a, b), 4), round(length, 4))
                for index, ((a, b), length) in enumerate(zip(route.legs, lengths, strict=True))
            )
            start = StartPose(route.start[0], route.start[1], route.start_yaw)
            return Course(
                config,
                world,
                start,
                route.waypoints,
                tuple(features),
                legs,
                attempt,
                tuple(rejected),
                occupancy,
            )
        rejected.append(f"attempt {attempt}: {reason}")
    raise InputError(
        f"max_attempts: no solvable {config.difficulty} course for seed {config.seed} in "
        f"{config.max_attempts} attempts ({rejected[-1]})"
    )


def draw_layout(config: CourseConfig, attempt: int) -> tuple[Route, WorldConfig, list[Feature]]:
    """Attempt `attempt` of the course: its route, its world and its features (unchecked)."""
    level = config.level
    half = (config.size[0] / 2.0, config.size[1] / 2.0)
    route = draw_route(config, _stream(config, attempt, _ROUTE))
    features = place_features(route, level, half, _stream(config, attempt, _FEATURES))
    clutter = place_clutter(route, features, level, half, _stream(config, attempt, _CLUTTER))
    terrain_rng = _stream(config, attempt, _TERRAIN)
    if level.flat:
        terrain = TerrainConfig(type="flat")
    else:
        terrain = TerrainConfig(
            type="fractal",
            amplitude=round(float(terrain_rng.uniform(*level.terrain_amplitude_m)), 3),
            roughness=round(float(terrain_rng.uniform(*level.terrain_roughness)), 3),
        )
    world = WorldConfig(
        name=f"course_{config.difficulty}_{config.seed}",
        size=tuple(float(v) for v in config.size),
        seed=int(terrain_rng.integers(2**31 - 1)),
        terrain=terrain,
        obstacles=tuple(item for feature in features for item in feature.obstacles)
        + tuple(clutter)
        + perimeter_fence(half),
    )
    return route, world, features


def _stream(config: CourseConfig, attempt: int, stream: int) -> np.random.Generator:
    return np.random.default_rng([config.seed, attempt, stream])


def check_solvable(
    world: WorldConfig, route: Route, resolution: float
) -> tuple[Occupancy, list[float], str | None]:
    """The world's occupancy, each leg's shortest path length (m, for the legs checked) and
    why the course is not solvable (None when it is)."""
    from husky_sim.sim.occupancy import ROBOT_RADIUS, world_occupancy

    occupancy = world_occupancy(world, resolution=resolution)
    clearance = occupancy.clearance(np.array(route.start, dtype=float)[None, :])[0]
    if clearance < START_CLEARANCE_M - resolution:
        return occupancy, [], f"start {clearance:.2f} m from an obstacle"
    for index, (x, y) in enumerate(route.waypoints, start=1):
        if occupancy.occupied_at(x, y):
            return occupancy, [], f"waypoint {index} inside an obstacle"
    lengths: list[float] = []
    for index, (a, b) in enumerate(route.legs):
        length = occupancy.path_length(a, b, radius=ROBOT_RADIUS, within=REACH_WITHIN_M)
        if not math.isfinite(length):
            return occupancy, lengths, f"leg {index} (to waypoint {index + 1}) has no free path"
        lengths.append(length)
    return occupancy, lengths, None
