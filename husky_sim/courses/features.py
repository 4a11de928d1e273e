"""Obstacles placed on a leg of a course, one builder per feature kind (config.FEATURE_KINDS).

Each builder draws its sizes from `rng` and lays its obstacles out in the leg's frame (s along
the leg from its start, t to its left; husky_sim.courses.geometry.LegFrame) around `along` m,
or, for the kinds tied to the leg's waypoint (a wall hiding it, an obstacle beside it), around
the waypoint. Whether the result fits (clear of the start, the waypoints, the other features,
inside the world) is husky_sim.courses.layout's check. Positions are rounded to 1 mm and yaws
to 0.01 deg, so that a course written to YAML reads back equal. Sizes are full extents (m), as
WorldConfig's.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from husky_sim.courses.config import Difficulty
from husky_sim.courses.geometry import LegFrame, footprint, footprint_distance, point_distance
from husky_sim.sim.world_config import ObstacleConfig

ROBOT_WIDTH_M = 0.67  # Husky A200 over its tyres (assets/husky/README.md)
WALL_THICKNESS_M = 0.3
# A goal beside an obstacle: this far (m) from its surface (the "next to, not in").
GOAL_DISTANCE_M = (0.6, 1.0)
# A hiding wall: the waypoint this far (m) behind its face.
HIDDEN_DISTANCE_M = (1.5, 3.0)
TREE_GAP_M = (1.6, 2.6)  # between the trunks of a row (surface to surface)
END_KINDS = ("hiding_wall", "goal_by_obstacle")  # placed at the leg's waypoint, one per leg
_MARGIN = 0.02  # m kept inside every band, for the rounding of positions and yaws


@dataclass(frozen=True)
class Feature:
    """One feature of a course: its kind, the leg it is on (0: start -> waypoint 1), its centre
    (m, local ENU), a one-line description, its obstacles and measured details ((name,
    value) pairs, e.g. ("gap_width_m", 1.62))."""

    kind: str
    leg: int
    centre: tuple[float, float]
    description: str
    obstacles: tuple[ObstacleConfig, ...]
    details: tuple[tuple[str, float], ...] = ()


@dataclass(frozen=True)
class Placement:
    """Where a feature goes: the leg (its frame and index), `along` m from the leg's start
    (mid-leg kinds), and the direction (rad) the route leaves the waypoint in (None at the
    last waypoint)."""

    frame: LegFrame
    leg: int
    along: float
    departure: float | None


def obstacle(
    kind: str, xy: tuple[float, float], yaw: float, size: tuple[float, float, float]
) -> ObstacleConfig:
    """An ObstacleConfig rounded as a world YAML writes it (mm, 0.01 deg)."""
    yaw_deg = round(math.degrees(math.remainder(yaw, 2.0 * math.pi)), 2)
    return ObstacleConfig(
        type=kind,  # type: ignore[arg-type]
        pos=(round(float(xy[0]), 3), round(float(xy[1]), 3)),
        yaw=math.radians(yaw_deg),
        size=tuple(round(float(value), 3) for value in size),
    )


def _uniform(rng: np.random.Generator, band: tuple[float, float]) -> float:
    return float(rng.uniform(band[0], band[1]))


def _inner(band: tuple[float, float]) -> tuple[float, float]:
    return band[0] + _MARGIN, band[1] - _MARGIN


def _centre(obstacles: list[ObstacleConfig]) -> tuple[float, float]:
    points = np.array([item.pos for item in obstacles], dtype=float)
    x, y = points.mean(axis=0)
    return round(float(x), 3), round(float(y), 3)


def _tree(rng: np.random.Generator, xy: tuple[float, float], trunk: float) -> ObstacleConfig:
    # Crowns start at 0.35 x height (husky_sim.sim.world): >= 1.6 m, above the 0.74 m robot.
    return obstacle("tree", xy, 0.0, (trunk, _uniform(rng, (2.0, 4.0)), _uniform(rng, (4.5, 8.0))))


def _rock(place: Placement, rng: np.random.Generator, level: Difficulty) -> Feature:
    size = (_uniform(rng, (0.4, 1.0)), _uniform(rng, (0.3, 0.8)), _uniform(rng, (0.25, 0.6)))
    xy = place.frame.at(place.along, _uniform(rng, (-0.3, 0.3)))
    rock = obstacle("rock", xy, _uniform(rng, (0.0, math.pi)), size)
    text = f"rock {size[0]:.2f} x {size[1]:.2f} x {size[2]:.2f} m on the leg"
    return Feature("rock", place.leg, _centre([rock]), text, (rock,))


def _box(place: Placement, rng: np.random.Generator, level: Difficulty) -> Feature:
    size = (_uniform(rng, (0.6, 1.5)), _uniform(rng, (0.6, 1.5)), _uniform(rng, (0.5, 1.2)))
    xy = place.frame.at(place.along, _uniform(rng, (-0.4, 0.4)))
    crate = obstacle("box", xy, _uniform(rng, (0.0, math.pi)), size)
    text = f"crate {size[0]:.2f} x {size[1]:.2f} x {size[2]:.2f} m on the leg"
    return Feature("box", place.leg, _centre([crate]), text, (crate,))


def _wall(place: Placement, rng: np.random.Generator, level: Difficulty) -> Feature:
    length = _uniform(rng, (3.0, 6.0))
    offset = _uniform(rng, (-1.0, 1.0)) * (length / 2.0 - 0.6)  # the leg line meets the wall
    turn = math.radians(_uniform(rng, (-20.0, 20.0)))
    xy = place.frame.at(place.along, offset)
    size = (length, WALL_THICKNESS_M, _uniform(rng, (1.5, 2.5)))
    wall = obstacle("wall", xy, place.frame.yaw + math.pi / 2 + turn, size)
    text = f"wall {length:.1f} m across the leg"
    return Feature("wall", place.leg, _centre([wall]), text, (wall,))


def _hiding_wall(place: Placement, rng: np.random.Generator, level: Difficulty) -> Feature:
    frame = place.frame
    behind = _uniform(rng, _inner(HIDDEN_DISTANCE_M))  # waypoint to the wall's face
    length = _uniform(rng, (4.0, 6.0))
    xy = frame.at(frame.length - behind - WALL_THICKNESS_M / 2, _uniform(rng, (-0.5, 0.5)))
    size = (length, WALL_THICKNESS_M, _uniform(rng, (2.0, 2.5)))
    wall = obstacle("wall", xy, frame.yaw + math.pi / 2, size)
    distance = point_distance(footprint(wall), frame.goal)
    text = f"wall {length:.1f} m hiding waypoint {place.leg + 1}, {distance:.2f} m in front of it"
    details = (("waypoint_distance_m", round(distance, 4)),)
    return Feature("hiding_wall", place.leg, _centre([wall]), text, (wall,), details)


def _u_trap(place: Placement, rng: np.random.Generator, level: Difficulty) -> Feature:
    frame = place.frame
    width, depth = _uniform(rng, (2.4, 3.4)), _uniform(rng, (2.0, 3.0))  # inside the U
    height = _uniform(rng, (1.5, 2.0))
    offset = _uniform(rng, (-0.4, 0.4))
    half = WALL_THICKNESS_M / 2
    base_xy = frame.at(place.along + depth / 2 + half, offset)
    walls = [
        obstacle(
            "wall",
            base_xy,
            frame.yaw + math.pi / 2,
            (width + 2 * WALL_THICKNESS_M, WALL_THICKNESS_M, height),
        )
    ]
    for side in (-1.0, 1.0):
        xy = frame.at(place.along + half, offset + side * (width / 2 + half))
        walls.append(
            obstacle("wall", xy, frame.yaw, (depth + WALL_THICKNESS_M, WALL_THICKNESS_M, height))
        )
    text = f"U-shaped trap {width:.1f} m wide, {depth:.1f} m deep, open toward the robot"
    details = (("inner_width_m", round(width, 3)), ("inner_depth_m", round(depth, 3)))
    return Feature("u_trap", place.leg, _centre(walls), text, tuple(walls), details)


def _tree_row(place: Placement, rng: np.random.Generator, level: Difficulty) -> Feature:
    count = int(rng.integers(4, 8))
    trunks = rng.uniform(0.25, 0.5, count)
    gaps = rng.uniform(*_inner(TREE_GAP_M), count - 1)
    # Centres along the row: each gap is between trunk surfaces.
    steps = trunks[:-1] / 2 + gaps + trunks[1:] / 2
    positions = np.concatenate([[0.0], np.cumsum(steps)])
    positions -= positions[-1] / 2 + _uniform(rng, (-1.0, 1.0))
    turn = place.frame.yaw + math.pi / 2 + math.radians(_uniform(rng, (-20.0, 20.0)))
    centre = place.frame.at(place.along)
    trees = [
        _tree(rng, (centre[0] + p * math.cos(turn), centre[1] + p * math.sin(turn)), trunk)
        for p, trunk in zip(positions, trunks, strict=True)
    ]
    smallest = min(
        footprint_distance(footprint(a), footprint(b))
        for a, b in zip(trees[:-1], trees[1:], strict=True)
    )
    text = f"row of {count} trees across the leg, gaps >= {smallest:.2f} m"
    details = (("min_gap_m", round(smallest, 4)),)
    return Feature("tree_row", place.leg, _centre(trees), text, tuple(trees), details)


def _tree_stand(place: Placement, rng: np.random.Generator, level: Difficulty) -> Feature:
    wanted = int(rng.integers(6, 11))
    radius = _uniform(rng, (2.0, 3.5))
    centre = place.frame.at(place.along, _uniform(rng, (-0.5, 0.5)))
    trees: list[ObstacleConfig] = []
    for _ in range(200):
        if len(trees) == wanted:
            break
        angle, distance = _uniform(rng, (0.0, 2 * math.pi)), radius * math.sqrt(rng.uniform())
        xy = (centre[0] + distance * math.cos(angle), centre[1] + distance * math.sin(angle))
        tree = _tree(rng, xy, _uniform(rng, (0.2, 0.45)))
        if all(footprint_distance(footprint(tree), footprint(o)) >= 0.5 for o in trees):
            trees.append(tree)
    text = f"dense stand of {len(trees)} trees, {radius:.1f} m radius, on the leg"
    return Feature("tree_stand", place.leg, _centre(trees), text, tuple(trees))


def _car_row(place: Placement, rng: np.random.Generator, level: Difficulty) -> Feature:
    frame = place.frame
    across = bool(rng.uniform() < 0.6)
    count = int(rng.integers(2, 5)) if across else 2
    sizes = [
        (_uniform(rng, (4.2, 4.8)), _uniform(rng, (1.7, 1.9)), _uniform(rng, (1.4, 1.6)))
        for _ in range(count)
    ]
    # Side by side across the leg (gaps narrower than the robot), or nose to tail along it.
    spans = [size[1] if across else size[0] for size in sizes]
    gaps = rng.uniform(0.3, 0.7, count - 1) if across else rng.uniform(0.6, 1.2, count - 1)
    steps = np.array(spans[:-1]) / 2 + gaps + np.array(spans[1:]) / 2
    positions = np.concatenate([[0.0], np.cumsum(steps)])
    positions -= positions[-1] / 2
    offset = _uniform(rng, (-1.0, 1.0)) * (0.4 * positions[-1] if across else 0.8)
    cars = []
    for position, size in zip(positions, sizes, strict=True):
        flip = math.pi if rng.uniform() < 0.5 else 0.0
        along, left = (
            (place.along, offset + position) if across else (place.along + position, offset)
        )
        cars.append(obstacle("car", frame.at(along, left), frame.yaw + flip, size))
    text = f"{count} parked cars in a row {'across' if across else 'along'} the leg"
    return Feature("car_row", place.leg, _centre(cars), text, tuple(cars))


def _narrow_gap(place: Placement, rng: np.random.Generator, level: Difficulty) -> Feature:
    frame = place.frame
    gap = ROBOT_WIDTH_M + _uniform(rng, _inner(level.gap_clearance_m))
    walls = bool(rng.uniform() < 0.5)
    yaw = frame.yaw + math.pi / 2 + math.radians(_uniform(rng, (-10.0, 10.0)))
    middle = frame.at(place.along, _uniform(rng, (-0.3, 0.3)))
    pieces = []
    for side in (-1.0, 1.0):
        if walls:  # short, so that going round the pair is a way too
            size = (_uniform(rng, (1.5, 3.0)), WALL_THICKNESS_M, _uniform(rng, (1.2, 2.0)))
        else:
            size = (_uniform(rng, (1.0, 2.0)), _uniform(rng, (0.8, 1.2)), _uniform(rng, (0.8, 1.2)))
        reach = side * (gap / 2 + size[0] / 2)
        xy = (middle[0] + reach * math.cos(yaw), middle[1] + reach * math.sin(yaw))
        pieces.append(obstacle("wall" if walls else "box", xy, yaw, size))
    width = footprint_distance(footprint(pieces[0]), footprint(pieces[1]))
    text = f"narrow gap {width:.2f} m between two {'walls' if walls else 'crates'} across the leg"
    details = (("gap_width_m", round(width, 4)),)
    return Feature("narrow_gap", place.leg, _centre(pieces), text, tuple(pieces), details)


def _goal_by_obstacle(place: Placement, rng: np.random.Generator, level: Difficulty) -> Feature:
    """An obstacle beside the waypoint, on the side away from where the route comes from and
    where it goes next."""
    frame = place.frame
    back = frame.yaw + math.pi
    if place.departure is None:
        direction = frame.yaw
    else:
        bisector = math.atan2(
            math.sin(back) + math.sin(place.departure), math.cos(back) + math.cos(place.departure)
        )
        opposite = abs(math.remainder(back - place.departure, 2 * math.pi)) > math.radians(150)
        side = math.pi / 2 if rng.uniform() < 0.5 else -math.pi / 2
        direction = frame.yaw + side if opposite else bisector + math.pi
    direction += math.radians(_uniform(rng, (-25.0, 25.0)))
    choice = rng.uniform()
    if choice < 0.5:
        kind, size = "box", (_uniform(rng, (1.0, 2.0)), _uniform(rng, (0.8, 1.2)), 1.0)
    elif choice < 0.8:
        kind, size = "wall", (_uniform(rng, (2.0, 3.5)), WALL_THICKNESS_M, 1.8)
    else:
        kind, size = "car", (4.4, 1.8, 1.5)
    distance = _uniform(rng, _inner(GOAL_DISTANCE_M))
    reach = distance + size[1] / 2  # the obstacle's face toward the waypoint is `distance` off
    xy = (frame.goal[0] + reach * math.cos(direction), frame.goal[1] + reach * math.sin(direction))
    item = obstacle(kind, xy, direction + math.pi / 2, size)
    measured = point_distance(footprint(item), frame.goal)
    text = f"waypoint {place.leg + 1} {measured:.2f} m from a {kind}"
    details = (("goal_distance_m", round(measured, 4)),)
    return Feature("goal_by_obstacle", place.leg, _centre([item]), text, (item,), details)


BUILDERS: dict[str, Callable[[Placement, np.random.Generator, Difficulty], Feature]] = {
    "rock": _rock,
    "box": _box,
    "wall": _wall,
    "hiding_wall": _hiding_wall,
    "u_trap": _u_trap,
    "tree_row": _tree_row,
    "tree_stand": _tree_stand,
    "car_row": _car_row,
    "narrow_gap": _narrow_gap,
    "goal_by_obstacle": _goal_by_obstacle,
}


def build_feature(
    kind: str, place: Placement, rng: np.random.Generator, level: Difficulty
) -> Feature:
    """The feature of `kind` at `place`, its sizes drawn from `rng`."""
    return BUILDERS[kind](place, rng, level)
