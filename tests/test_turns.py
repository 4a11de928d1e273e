"""Turns on the spot checked against the map (husky_sim.navigation.turns)."""

import math

import numpy as np
import pytest

from husky_sim.navigation.turns import (
    footprint_hits,
    plan_turn,
    shift_clear,
    turn_clear,
)
from husky_sim.policy import HUSKY_FOOTPRINT

GROW = 0.085  # the navigator's: turn_margin_m 0.05 + the 5 cm voxel's half diagonal
HALF_DIAGONAL = math.hypot(0.495, 0.332)  # 0.596 m


def _wall(start, direction, length=4.0, step=0.05):
    """Points every 5 cm from `start` along the unit `direction`, as a seen wall face."""
    along = np.arange(0.0, length, step)[:, None]
    return np.asarray(start, dtype=float) + along * np.asarray(direction, dtype=float)


def _plan(points, target, yaw=0.0, max_shift=0.6):
    return plan_turn(points, (0.0, 0.0), yaw, target, HUSKY_FOOTPRINT, GROW, max_shift, 0.1)


def test_a_point_hits_the_footprint_within_the_margin_of_its_rectangle_with_round_corners():
    points = np.array(
        [
            [0.0, 0.0],  # inside
            [0.495 + 0.08, 0.0],  # 8 cm ahead of the bumper
            [0.495 + 0.09, 0.0],  # 9 cm
            [0.0, -0.332 - 0.08],  # 8 cm to the right
        ]
    )
    hits = footprint_hits(points, (0.0, 0.0), 0.0, HUSKY_FOOTPRINT, GROW)
    assert hits.tolist() == [True, True, False, True]
    # On the corner's diagonal the margin is round: 8 cm from the corner hits, 9 cm does not.
    corner = np.array([0.495, 0.332])
    unit = corner / np.linalg.norm(corner)
    diagonal = np.array([corner + 0.08 * unit, corner + 0.09 * unit])
    assert footprint_hits(diagonal, (0.0, 0.0), 0.0, HUSKY_FOOTPRINT, GROW).tolist() == [
        True,
        False,
    ]
    # Moved and turned with the robot: a robot at (3, 1) facing +y has its bumper at y = 1.495.
    ahead = np.array([[3.0, 1.55]])
    assert footprint_hits(ahead, (3.0, 1.0), math.pi / 2, HUSKY_FOOTPRINT, GROW)[0]
    assert not footprint_hits(ahead, (3.0, 1.0), 0.0, HUSKY_FOOTPRINT, GROW)[0]


@pytest.mark.parametrize("radius, clear", [(0.687, True), (0.67, False), (0.62, False)])
def test_a_full_turn_is_clear_of_a_ring_beyond_the_half_diagonal_and_margin_only(radius, clear):
    # 0.687 m: the narrowed margin's clearance (0.65 m + the voxel's half diagonal + the edge
    # term), so a centre the planner accepts with the narrowed margin turns clear.
    angles = np.radians(np.arange(0.0, 360.0, 2.0))
    ring = radius * np.column_stack([np.cos(angles), np.sin(angles)])
    assert HALF_DIAGONAL + GROW < 0.687
    assert turn_clear(ring, (0.0, 0.0), 0.3, 2.0 * math.pi, HUSKY_FOOTPRINT, GROW) is clear


def test_a_point_beside_the_robot_blocks_a_wide_turn_but_not_a_small_one():
    point = np.array([[0.06, -0.54]])  # 0.54 m to the right: 0.21 m beyond the side
    assert not footprint_hits(point, (0.0, 0.0), 0.0, HUSKY_FOOTPRINT, GROW)[0]
    assert turn_clear(point, (0.0, 0.0), 0.0, math.radians(10.0), HUSKY_FOOTPRINT, GROW)
    for turn in (math.radians(60.0), math.radians(-60.0)):  # either way a corner swings in
        assert not turn_clear(point, (0.0, 0.0), 0.0, turn, HUSKY_FOOTPRINT, GROW)


def test_a_straight_shift_is_blocked_by_what_lies_on_its_way_only():
    behind = np.array([[-0.9, 0.0]])  # 0.4 m behind the back
    assert shift_clear(behind, (0.0, 0.0), 0.0, 0.3, HUSKY_FOOTPRINT, GROW)
    assert shift_clear(behind, (0.0, 0.0), 0.0, -0.3, HUSKY_FOOTPRINT, GROW)
    assert not shift_clear(behind, (0.0, 0.0), 0.0, -0.4, HUSKY_FOOTPRINT, GROW)
    # Facing -x, the same point is ahead.
    assert not shift_clear(behind, (0.0, 0.0), math.pi, 0.4, HUSKY_FOOTPRINT, GROW)


def test_a_shift_moves_away_from_what_is_within_the_margin_where_the_robot_stands():
    behind = np.array([[-0.53, 0.0]])  # 3.5 cm behind the back: within the margin already
    assert footprint_hits(behind, (0.0, 0.0), 0.0, HUSKY_FOOTPRINT, GROW)[0]
    assert shift_clear(behind, (0.0, 0.0), 0.0, 0.3, HUSKY_FOOTPRINT, GROW)  # away from it
    assert not shift_clear(behind, (0.0, 0.0), 0.0, -0.1, HUSKY_FOOTPRINT, GROW)  # into it
    beside = np.array([[0.2, 0.36]])  # 2.8 cm off the left side: along it either way
    assert shift_clear(beside, (0.0, 0.0), 0.0, 0.4, HUSKY_FOOTPRINT, GROW)
    assert shift_clear(beside, (0.0, 0.0), 0.0, -0.4, HUSKY_FOOTPRINT, GROW)


def test_a_clear_turn_is_made_at_once_the_short_way():
    turn = _plan(np.zeros((0, 2)), (0.0, -3.0))
    assert turn.shift_m == 0.0 and turn.direction == -1
    assert turn.angle == pytest.approx(math.pi / 2)


def test_a_robot_beside_a_walls_end_backs_out_past_it_and_turns_away():
    # A wall running ahead and to the right from its end, 0.54 m to the right of the robot (the
    # shape of fresh course 3000's collision); the target is ahead to the left.
    wall = _wall((0.06, -0.54), (0.94, -0.33))
    target = (2.0, 3.0)
    assert not turn_clear(wall, (0.0, 0.0), 0.0, math.atan2(3.0, 2.0), HUSKY_FOOTPRINT, GROW)
    turn = _plan(wall, target)
    assert turn.shift_m < 0.0 and turn.direction == 1
    # The turn from where the shift ends is clear, and so is the shift.
    there = (turn.shift_m, 0.0)
    assert shift_clear(wall, (0.0, 0.0), 0.0, turn.shift_m, HUSKY_FOOTPRINT, GROW)
    bearing = math.atan2(target[1], target[0] - turn.shift_m)
    assert turn_clear(wall, there, 0.0, bearing, HUSKY_FOOTPRINT, GROW)
    # A shorter shift would not do.
    shorter = turn.shift_m + 0.1
    bearing = math.atan2(target[1], target[0] - shorter)
    assert shorter > -1e-9 or not turn_clear(
        wall, (shorter, 0.0), 0.0, bearing, HUSKY_FOOTPRINT, GROW
    )


def test_the_long_way_round_is_never_clear_where_the_short_way_is_blocked():
    # Why plan_turn never turns the long way: an arc of 180 deg or more passes corners over
    # every bearing, so each point that blocks the short way blocks it too.
    rng = np.random.default_rng(7)
    for _ in range(200):
        point = rng.uniform(-0.7, 0.7, size=(1, 2))
        short = rng.uniform(-math.pi, math.pi)
        if turn_clear(point, (0.0, 0.0), 0.0, short, HUSKY_FOOTPRINT, GROW):
            continue
        long = short - math.copysign(2.0 * math.pi, short)
        assert not turn_clear(point, (0.0, 0.0), 0.0, long, HUSKY_FOOTPRINT, GROW)


def test_a_robot_boxed_in_on_every_side_turns_where_it_has_the_most_room():
    angles = np.radians(np.arange(0.0, 360.0, 2.0))
    pen = 0.62 * np.column_stack([np.cos(angles), np.sin(angles)])
    turn = _plan(pen, (0.0, 3.0))
    assert not turn.clear and turn.shift_m == 0.0  # every shift runs into the pen
    assert 0.0 < turn.room_m < 0.03  # the corners pass 2.4 cm from it
    # Inside the footprint already: no room at all, no turn planned.
    assert _plan(np.array([[0.3, 0.0]]), (0.0, 3.0)) is None


def test_with_no_clear_turn_the_roomiest_shift_is_taken():
    """A crate's face on the map 0.55 m to the right, from 0.2 m behind the robot's centre
    to 1 m ahead of it, the next target behind to the left (fresh course 4033, whose map put
    the face 0.1 m nearer than it was): within 0.6 m of shifts none is clear, and the roomiest
    is the longest back; 0.7 m back is clear."""
    face = _wall((-0.21, -0.55), (1.0, 0.0), length=1.2)
    target = (-0.7, 2.0)
    roomiest = _plan(face, target, max_shift=0.6)
    assert not roomiest.clear and roomiest.shift_m == pytest.approx(-0.6)
    assert 0.03 < roomiest.room_m < GROW
    # Where it stands, the corner would reach the face: no room at all.
    assert plan_turn(face, (0.0, 0.0), 0.0, target, HUSKY_FOOTPRINT, GROW, 0.0, 0.1) is None
    farther = _plan(face, target, max_shift=1.0)
    assert farther.clear and farther.shift_m == pytest.approx(-0.7)
