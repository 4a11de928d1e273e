"""Where a course's obstacles go: features on the legs, then clutter around the route.

Feature kinds are dealt from shuffled decks of the difficulty's kinds (so a course holds a mix,
not repeats), a number per leg drawn from the difficulty. A feature is re-drawn (sizes and
position) until it fits: inside the world, START_CLEARANCE_M from the start, WAYPOINT_CLEARANCE_M
from every waypoint (a goal-beside-an-obstacle from its own by its band), FEATURE_SPACING_M from
every other feature and OTHER_LEG_CLEARANCE_M from the legs it is not on; one that never fits is
left out. Clutter (rocks, crates, trees) keeps the difficulty's corridor clear along every leg.
Distances are between footprints (husky_sim.courses.geometry), metres, local ENU.
"""

from __future__ import annotations

import math

import numpy as np

from husky_sim.courses.config import Difficulty
from husky_sim.courses.features import (
    END_KINDS,
    GOAL_DISTANCE_M,
    Feature,
    Placement,
    build_feature,
    obstacle,
)
from husky_sim.courses.geometry import (
    Footprint,
    LegFrame,
    footprint,
    footprint_distance,
    point_distance,
    segment_point_distance,
)
from husky_sim.courses.route import Route
from husky_sim.sim.world_config import ObstacleConfig

START_CLEARANCE_M = 2.0
WAYPOINT_CLEARANCE_M = 1.5
FEATURE_SPACING_M = 1.5
OTHER_LEG_CLEARANCE_M = 1.0
CLUTTER_SPACING_M = 1.0
EDGE_MARGIN_M = 0.5  # every footprint this far inside the world's edge
# The fence around the world: its terrain ends at the edge, and a robot that went round a feature
# there fell off it (tuning course 1018: round a row of parked cars 1.2 m from the edge).
FENCE_THICKNESS_M = 0.2
FENCE_HEIGHT_M = 1.0
_TRIES = 30  # draws of one feature before it is left out
_END_GAP_M = 2.0  # mid-leg features are centred this far from the leg's ends at least


class _Shapes:
    """Footprints placed so far, with bounding circles to skip far pairs quickly."""

    def __init__(self) -> None:
        self.shapes: list[Footprint] = []
        self.circles: list[tuple[float, float, float]] = []

    def add(self, shape: Footprint) -> None:
        self.shapes.append(shape)
        self.circles.append(_circle(shape))

    def clear_of(self, shape: Footprint, spacing: float) -> bool:
        x, y, radius = _circle(shape)
        for other, (ox, oy, other_radius) in zip(self.shapes, self.circles, strict=True):
            if math.hypot(x - ox, y - oy) < radius + other_radius + spacing:
                if footprint_distance(shape, other) < spacing:
                    return False
        return True


def _circle(shape: Footprint) -> tuple[float, float, float]:
    centre = shape.vertices.mean(axis=0)
    reach = float(np.max(np.hypot(*(shape.vertices - centre).T))) + shape.radius
    return float(centre[0]), float(centre[1]), reach


def place_features(
    route: Route, level: Difficulty, half: tuple[float, float], rng: np.random.Generator
) -> list[Feature]:
    """Features on every leg of `route` (world half extents `half`, m)."""
    layout = _FeatureLayout(route, half)
    deck: list[str] = []
    for index, frame in enumerate(layout.legs):
        departure = layout.legs[index + 1].yaw if index + 1 < len(layout.legs) else None
        wanted = int(rng.integers(level.features_per_leg[0], level.features_per_leg[1] + 1))
        has_end = False
        for _ in range(wanted):
            kind = _deal(deck, level.kinds, has_end, rng)
            if kind is None:
                continue
            for _ in range(_TRIES):
                along = float(rng.uniform(_END_GAP_M, max(_END_GAP_M, frame.length - _END_GAP_M)))
                feature = build_feature(kind, Placement(frame, index, along, departure), rng, level)
                if layout.fits(feature):
                    layout.add(feature)
                    has_end = has_end or kind in END_KINDS
                    break
    return layout.placed


def _deal(
    deck: list[str], kinds: tuple[str, ...], avoid_end: bool, rng: np.random.Generator
) -> str | None:
    """The next kind off the deck (refilled, shuffled, when empty); with `avoid_end`, the next
    that is not tied to the waypoint (a leg has one waypoint), None if only those are left."""
    if not deck:
        deck.extend(str(kind) for kind in rng.permutation(kinds))
    for position in range(len(deck) - 1, -1, -1):
        if not (avoid_end and deck[position] in END_KINDS):
            return deck.pop(position)
    return None


class _FeatureLayout:
    """The features placed so far on a route, and whether another one fits."""

    def __init__(self, route: Route, half: tuple[float, float]) -> None:
        self.route = route
        self.half = half
        self.legs = [LegFrame(start, goal) for start, goal in route.legs]
        self.placed: list[Feature] = []
        self.shapes = _Shapes()

    def add(self, feature: Feature) -> None:
        self.placed.append(feature)
        for item in feature.obstacles:
            self.shapes.add(footprint(item))

    def fits(self, feature: Feature) -> bool:
        """Whether every obstacle of `feature` keeps the clearances of the module docstring."""
        if not feature.obstacles:
            return False
        route = self.route
        own_goal = route.waypoints[feature.leg]
        beside_goal = feature.kind == "goal_by_obstacle"
        for item in feature.obstacles:
            shape = footprint(item)
            if not _inside(shape, self.half) or not self.shapes.clear_of(shape, FEATURE_SPACING_M):
                return False
            if point_distance(shape, route.start) < START_CLEARANCE_M:
                return False
            for waypoint in route.waypoints:
                distance = point_distance(shape, waypoint)
                if waypoint == own_goal and beside_goal:
                    if not GOAL_DISTANCE_M[0] <= distance <= GOAL_DISTANCE_M[1]:
                        return False
                elif distance < WAYPOINT_CLEARANCE_M:
                    return False
            for index, leg in enumerate(self.legs):
                own = index == feature.leg
                if own and not beside_goal:
                    continue  # on its own leg is where a feature belongs
                clearance = 0.5 if own else OTHER_LEG_CLEARANCE_M  # the way to the goal stays open
                if _leg_distance(shape, leg, trim=1.0) < clearance:
                    return False
        return True


def _inside(shape: Footprint, half: tuple[float, float]) -> bool:
    reach = shape.radius + EDGE_MARGIN_M
    return bool(
        np.all(np.abs(shape.vertices[:, 0]) <= half[0] - reach)
        and np.all(np.abs(shape.vertices[:, 1]) <= half[1] - reach)
    )


def _leg_distance(shape: Footprint, leg: LegFrame, trim: float) -> float:
    """Footprint distance to the leg without `trim` m at either end (inf for a short leg)."""
    if leg.length <= 2 * trim:
        return math.inf
    a, b = np.asarray(leg.at(trim)), np.asarray(leg.at(leg.length - trim))
    line = Footprint(np.array([a, b]))  # a two-vertex polygon: the segment
    return footprint_distance(shape, line)


def perimeter_fence(half: tuple[float, float]) -> tuple[ObstacleConfig, ...]:
    """Four walls along the world's edge, their outer faces on it (`half`: the world's half
    sizes, m): north and south span the whole width, east and west fit between them."""
    inset = FENCE_THICKNESS_M / 2.0
    across = (2.0 * half[0], FENCE_THICKNESS_M, FENCE_HEIGHT_M)
    along = (2.0 * half[1] - 2.0 * FENCE_THICKNESS_M, FENCE_THICKNESS_M, FENCE_HEIGHT_M)
    return (
        obstacle("wall", (0.0, half[1] - inset), 0.0, across),
        obstacle("wall", (0.0, inset - half[1]), 0.0, across),
        obstacle("wall", (half[0] - inset, 0.0), math.pi / 2, along),
        obstacle("wall", (inset - half[0], 0.0), math.pi / 2, along),
    )


def place_clutter(
    route: Route,
    features: list[Feature],
    level: Difficulty,
    half: tuple[float, float],
    rng: np.random.Generator,
) -> list[ObstacleConfig]:
    """Rocks, crates and trees scattered clear of the route's corridor, the waypoints, the
    start, the features and each other; about level.clutter per 50 x 50 m."""
    count = int(round(level.clutter * (4.0 * half[0] * half[1]) / 2500.0))
    shapes = _Shapes()
    for feature in features:
        for item in feature.obstacles:
            shapes.add(footprint(item))
    clutter: list[ObstacleConfig] = []
    for _ in range(30 * count):
        if len(clutter) == count:
            break
        item = _clutter_item(half, rng)
        shape = footprint(item)
        _, _, reach = _circle(shape)
        centre = np.asarray(item.pos)
        if not _inside(shape, half) or not shapes.clear_of(shape, CLUTTER_SPACING_M):
            continue
        if np.hypot(*(centre - route.start)) - reach < START_CLEARANCE_M + 0.5:
            continue
        if any(np.hypot(*(centre - w)) - reach < START_CLEARANCE_M for w in route.waypoints):
            continue
        corridor = min(segment_point_distance(a, b, centre) for a, b in route.legs) - reach
        if corridor < level.clutter_corridor_m:
            continue
        clutter.append(item)
        shapes.add(shape)
    return clutter


def _clutter_item(half: tuple[float, float], rng: np.random.Generator) -> ObstacleConfig:
    xy = (float(rng.uniform(-half[0], half[0])), float(rng.uniform(-half[1], half[1])))
    yaw = float(rng.uniform(0.0, math.pi))
    choice = rng.uniform()
    if choice < 0.4:
        size = (rng.uniform(0.3, 0.9), rng.uniform(0.3, 0.7), rng.uniform(0.2, 0.5))
        return obstacle("rock", xy, yaw, size)
    if choice < 0.6:
        size = (rng.uniform(0.5, 1.2), rng.uniform(0.5, 1.2), rng.uniform(0.4, 1.0))
        return obstacle("box", xy, yaw, size)
    size = (rng.uniform(0.2, 0.5), rng.uniform(2.0, 4.0), rng.uniform(4.5, 9.0))
    return obstacle("tree", xy, 0.0, size)
