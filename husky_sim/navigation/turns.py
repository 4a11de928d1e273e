"""Turns on the spot that the robot's footprint can make: checked against the map's obstacles.

The planner keeps the robot's centre `robot_radius` from every obstacle point, a disc; a skid
steer turning on the spot sweeps the disc of its footprint's half-diagonal (0.6 m for the Husky)
about its centre. With the narrowed margin (0.65 m) or from a start inside the margin (an
escape), the centre may stand nearer than that to a wall's end: the corner of the body swings
into it while the robot turns to its next target (fresh course 3000, stop and plan). Before such
a turn the navigator asks `plan_turn` for the quickest clear way to make it: the turn the short
way round at once, else after a straight shift, backward or forward, by up to `max_shift_m` in
`step_m` steps, whose own sweep is clear (a Husky beside a wall's end backs out past it, then
turns away from it). The shortest shift wins (backward first). When none is clear, the way
with the most room (the largest distance between the swept footprint and the nearest point)
is taken, marked not clear: a Husky 0.68 m from a crate's face, to turn 150 degrees beside it
(fresh course 4033), otherwise turned where it stood and passed within the ground truth's
0.1 m grid of the crate.

Never the long way round: any arc of 180 degrees or more passes two of the body's corners
over every bearing, so it hits every point within the corners' reach, and a point that blocks
the short way lies within it. A point hits the footprint (back, front, right, left: m, x
forward) when it lies within `grow_m` of the rectangle: the corners grow round, so a centre
with the narrowed margin's clearance turns clear.

Pure: numpy. Frames: world, metres, radians (yaw CCW from +x).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

_TURN_STEP = math.radians(5.0)  # headings sampled along a turn: a 0.6 m corner moves 5 cm
Footprint = tuple[float, float, float, float]  # back, front, right, left (m, x forward)


@dataclass(frozen=True)
class Turn:
    """How to turn on the spot: first drive `shift_m` straight (m; negative: backward, 0: none),
    then turn with the sign `direction` (+1 CCW, -1 CW) through `angle` (rad, at most pi) to
    face the target. clear: the sweeps keep the margin (else the roomiest way there is);
    room_m: the turn's smallest distance to a point (m; inf with none near)."""

    shift_m: float
    direction: int
    angle: float
    clear: bool = True
    room_m: float = math.inf


def footprint_hits(
    points: np.ndarray,
    centre: tuple[float, float],
    yaw: float,
    footprint: Footprint,
    grow_m: float,
) -> np.ndarray:
    """Per point (N, 2): whether it lies within grow_m of the footprint at (centre, yaw)."""
    return footprint_distance(points, centre, yaw, footprint) <= grow_m


def footprint_distance(
    points: np.ndarray,
    centre: tuple[float, float],
    yaw: float,
    footprint: Footprint,
) -> np.ndarray:
    """Per point (N, 2): its distance (m) to the footprint's rectangle at (centre, yaw), 0
    inside it."""
    offsets = np.asarray(points, dtype=float).reshape(-1, 2) - np.asarray(centre, dtype=float)
    cos, sin = math.cos(yaw), math.sin(yaw)
    along = offsets[:, 0] * cos + offsets[:, 1] * sin
    across = -offsets[:, 0] * sin + offsets[:, 1] * cos
    back, front, right, left = footprint
    out_along = np.maximum(np.maximum(back - along, along - front), 0.0)
    out_across = np.maximum(np.maximum(right - across, across - left), 0.0)
    return np.hypot(out_along, out_across)


def turn_clear(
    points: np.ndarray,
    centre: tuple[float, float],
    yaw: float,
    turn: float,
    footprint: Footprint,
    grow_m: float,
) -> bool:
    """Whether the footprint, turned on the spot at `centre` from `yaw` through `turn` (rad,
    signed: + CCW), keeps grow_m from every point (headings every 5 degrees, both ends in)."""
    return turn_room(points, centre, yaw, turn, footprint, grow_m) > grow_m


def turn_room(
    points: np.ndarray,
    centre: tuple[float, float],
    yaw: float,
    turn: float,
    footprint: Footprint,
    within_m: float,
) -> float:
    """The smallest distance (m) between the footprint, turned as `turn_clear` turns it, and
    the points; inf when none lies within within_m of its sweep."""
    points = _near(points, centre, _reach(footprint) + within_m)
    if len(points) == 0:
        return math.inf
    steps = max(int(math.ceil(abs(turn) / _TURN_STEP)), 1)
    headings = yaw + np.linspace(0.0, turn, steps + 1)
    return min(
        float(footprint_distance(points, centre, float(heading), footprint).min())
        for heading in headings
    )


def shift_clear(
    points: np.ndarray,
    centre: tuple[float, float],
    yaw: float,
    shift_m: float,
    footprint: Footprint,
    grow_m: float,
) -> bool:
    """Whether the footprint, driven straight from `centre` along `yaw` by shift_m (m, signed:
    negative backward), keeps grow_m from every point: the rectangle it sweeps. Points within
    grow_m of the footprint where it stands need only stay out of the rectangle itself: the
    robot moves away from what is behind it, or along what is beside it."""
    back, front, right, left = footprint
    swept = (back + min(shift_m, 0.0), front + max(shift_m, 0.0), right, left)
    points = _near(points, centre, _reach(swept) + grow_m)
    near = footprint_hits(points, centre, yaw, footprint, grow_m)
    hits = footprint_hits(points, centre, yaw, swept, grow_m)
    hits[near] = footprint_hits(points[near], centre, yaw, swept, 0.0)
    return not bool(np.any(hits))


def plan_turn(
    points: np.ndarray,
    centre: tuple[float, float],
    yaw: float,
    target: tuple[float, float],
    footprint: Footprint,
    grow_m: float,
    max_shift_m: float,
    step_m: float,
) -> Turn | None:
    """The clear way with the shortest shift to face `target` from (centre, yaw) by turning
    on the spot (see the module): a Turn; when no turn, after no shift or one of up to
    max_shift_m, is clear, the one with the most room (clear False; among equals the shortest
    shift); None only when no shift is clear either and the turn where it stands has none."""
    here = np.asarray(centre, dtype=float)
    forward = np.array([math.cos(yaw), math.sin(yaw)])
    count = int(math.floor(max_shift_m / step_m + 1e-9)) if step_m > 0.0 else 0
    shifts = [0.0] + [sign * step_m * k for k in range(1, count + 1) for sign in (-1.0, 1.0)]
    roomiest: Turn | None = None
    within = grow_m + max_shift_m  # room is measured this far (m): beyond it, room enough
    points = _near(points, centre, _reach(footprint) + max_shift_m + within)
    for shift in shifts:
        if shift != 0.0 and not shift_clear(points, centre, yaw, shift, footprint, grow_m):
            continue
        there = here + shift * forward
        bearing = math.atan2(target[1] - there[1], target[0] - there[0])
        turn = math.remainder(bearing - yaw, 2.0 * math.pi)
        at = (float(there[0]), float(there[1]))
        room = turn_room(points, at, yaw, turn, footprint, within)
        candidate = Turn(shift, 1 if turn >= 0.0 else -1, abs(turn), room > grow_m, room)
        if candidate.clear:
            return candidate
        if roomiest is None or room > roomiest.room_m + 1e-9:
            roomiest = candidate
    if roomiest is None or roomiest.room_m <= 0.0:
        return None
    return roomiest


def _reach(footprint: Footprint) -> float:
    """The distance (m) from the centre to the footprint's farthest corner."""
    back, front, right, left = footprint
    return math.hypot(max(-back, front), max(-right, left))


def _near(points: np.ndarray, centre: tuple[float, float], within_m: float) -> np.ndarray:
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    offsets = points - np.asarray(centre, dtype=float)
    return points[np.einsum("ij,ij->i", offsets, offsets) <= within_m * within_m]
