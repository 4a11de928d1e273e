"""Blind-zone rings: they fill the gap to the nearest ground return and let the RRT leave."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from husky_sim.planning.blind_zone import (
    BlindMemory,
    BlindZoneConfig,
    blind_zone_points,
    blind_zone_reach,
    in_blind_zone,
    with_blind_zone,
)
from husky_sim.planning.rrt import RrtConfig, plan_rrt

ROBOT = np.array([4.0, -2.0])


def ring_scan(first_ring=1.7, last_ring=12.0, ring_step=0.35, ground_z=-0.3, gap=None):
    """Ground returns on rings about ROBOT (every 0.1 m along each ring), none inside
    `first_ring`; `gap` = (low, high) bearings (rad) of a sector with no returns at all."""
    points = []
    for radius in np.arange(first_ring, last_ring, ring_step):
        angles = np.linspace(0, 2 * math.pi, int(2 * math.pi * radius / 0.1), endpoint=False)
        if gap is not None:
            angles = angles[(angles < gap[0]) | (angles > gap[1])]
        points.append(np.column_stack([radius * np.cos(angles), radius * np.sin(angles)]))
    xy = ROBOT + np.vstack(points)
    return np.column_stack([xy, np.full(len(xy), ground_z)])


def test_rings_reach_the_nearest_return_and_cover_the_disc():
    scan = ring_scan()
    config = BlindZoneConfig()
    fill = blind_zone_points(scan, ROBOT, config)
    radius = np.hypot(*(fill[:, :2] - ROBOT).T)
    assert radius.max() <= 1.7 + 1e-6 and radius.max() >= 1.7 - config.spacing
    np.testing.assert_allclose(fill[:, 2], -0.3)  # the ground height next to the robot
    # Every point of the disc out to the first ring has a point within spacing / sqrt(2).
    rng = np.random.default_rng(0)
    angle, distance = rng.uniform(0, 2 * math.pi, 5000), 1.7 * np.sqrt(rng.uniform(0, 1, 5000))
    probes = ROBOT + np.column_stack([distance * np.cos(angle), distance * np.sin(angle)])
    nearest = cKDTree(np.vstack([fill[:, :2], scan[:, :2]])).query(probes)[0]
    assert nearest.max() <= config.spacing / math.sqrt(2) + 0.02


def test_each_sector_has_its_own_reach_and_empty_sectors_get_max_radius():
    scan = ring_scan(gap=(0.0, math.pi / 2))  # nothing seen to the north-east
    config = BlindZoneConfig(max_radius=3.0, sectors=36)
    reach = blind_zone_reach(scan, ROBOT, config)
    np.testing.assert_allclose(reach[:9], 3.0)  # sectors 0-8 cover 0-90 deg
    np.testing.assert_allclose(reach[10:], 1.7, atol=0.01)
    fill = blind_zone_points(scan, ROBOT, config)
    bearing = np.arctan2(*(fill[:, :2] - ROBOT)[:, ::-1].T)
    radius = np.hypot(*(fill[:, :2] - ROBOT).T)
    north_east = (bearing > 0.1) & (bearing < math.pi / 2 - 0.1)
    assert radius[north_east].max() == pytest.approx(3.0, abs=config.spacing)
    assert radius[~north_east & (bearing < -0.1)].max() <= 1.7 + 1e-6


def test_no_returns_at_all_fills_to_max_radius_at_height_zero():
    fill = blind_zone_points(np.zeros((0, 3)), ROBOT, BlindZoneConfig(max_radius=2.0))
    assert np.hypot(*(fill[:, :2] - ROBOT).T).max() == pytest.approx(2.0, abs=0.3)
    np.testing.assert_allclose(fill[:, 2], 0.0)
    assert blind_zone_points(np.zeros((0, 3)), ROBOT, ground_z=1.5)[0, 2] == 1.5


def test_with_blind_zone_keeps_the_cloud_and_appends_the_rings():
    scan = ring_scan()
    combined = with_blind_zone(scan, ROBOT)
    np.testing.assert_array_equal(combined[: len(scan)], scan)
    assert len(combined) > len(scan) and combined.shape[1] == 3
    assert with_blind_zone(scan[:, :2], ROBOT).shape[1] == 2


def test_the_planner_needs_the_rings_to_leave_the_start():
    scan = ring_scan()
    goal = ROBOT + [8.0, 1.0]
    config = RrtConfig(max_nodes=200, max_iterations=600)
    empty = np.zeros((0, 3))
    blind = plan_rrt(ROBOT, goal, scan, empty, np.random.default_rng(0), config)
    assert not blind.goal_reached and blind.nodes_used < 10  # stuck inside the blind zone
    filled = with_blind_zone(scan, ROBOT)
    result = plan_rrt(ROBOT, goal, filled, empty, np.random.default_rng(0), config)
    assert result.goal_reached
    np.testing.assert_allclose(result.path[-1], goal)


def test_no_ring_reaches_past_an_obstacle_face():
    """A crate face 1 m east hides the ground behind it: the fill stops at the face there, so
    the planner gets no invented support through the crate."""
    scan = ring_scan(first_ring=4.0)  # nothing seen within 4 m: the fill would reach 3.5 m
    face_y = np.linspace(-0.5, 0.5, 21)
    face = np.column_stack([np.full(21, ROBOT[0] + 1.0), ROBOT[1] + face_y, np.full(21, 0.5)])
    config = BlindZoneConfig(max_radius=3.5, sectors=36)
    free = blind_zone_points(scan, ROBOT, config)
    capped = blind_zone_points(scan, ROBOT, config, obstacles=face)
    offset = capped[:, :2] - ROBOT
    east = np.abs(np.arctan2(offset[:, 1], offset[:, 0])) < math.radians(10)
    assert np.hypot(*offset[east].T).max() <= 1.0 + 1e-6  # the face's sectors end at the face
    west = np.abs(np.arctan2(offset[:, 1], offset[:, 0])) > math.radians(60)
    assert np.hypot(*offset[west].T).max() == pytest.approx(3.5, abs=config.spacing)
    assert len(capped) < len(free)
    combined = with_blind_zone(scan, ROBOT, config, obstacles=face)
    np.testing.assert_array_equal(combined[len(scan) :], capped)
    np.testing.assert_array_equal(  # no obstacles: the ground alone decides
        blind_zone_points(scan, ROBOT, config, obstacles=np.zeros((0, 3))), free
    )


def test_in_blind_zone_marks_points_nearer_than_their_sectors_ground():
    scan = ring_scan(gap=(0.0, math.pi / 2))  # ground from 1.7 m, none to the north-east
    config = BlindZoneConfig(max_radius=3.0, sectors=36)
    probes = ROBOT + np.array(
        [[1.0, -0.3], [2.5, -0.3], [1.0, 1.0], [1.7, 1.7], [2.5, 2.5], [-1.2, 0.0]]
    )
    hidden = in_blind_zone(probes, scan, ROBOT, config)
    # 1 m south-east: under the first ring; 2.5 m: the ground there is seen; north-east: no
    # ground within 3 m, so hidden out to max_radius and not beyond; west: under the ring.
    np.testing.assert_array_equal(hidden, [True, False, True, True, False, True])
    assert in_blind_zone(np.zeros((0, 3)), scan, ROBOT, config).shape == (0,)


def test_blind_memory_recalls_an_old_rock_only_where_the_new_sweep_is_blind():
    config = BlindZoneConfig(max_radius=3.5)
    rock = np.array([[ROBOT[0] + 2.5, ROBOT[1], 0.2]])  # seen 2.5 m east at t = 10
    moved = ROBOT + [1.5, 0.0]  # at t = 12 the robot stands 1 m from the rock
    memory = BlindMemory(30.0, config)
    memory.remember(10.0, rock)
    near = ring_scan(first_ring=1.7) + [1.5, 0.0, 0.0]  # ground from 1.7 m around `moved`
    np.testing.assert_array_equal(memory.recall(12.0, moved, near), rock)  # under the rings
    np.testing.assert_array_equal(memory.recall(10.0, moved, near), np.zeros((0, 3)))  # own
    # From where the ground around the rock is seen (beyond 1.7 m), the new sweep decides.
    assert len(memory.recall(12.0, ROBOT, ring_scan(first_ring=1.7))) == 0
    assert len(memory.recall(41.0, moved, near)) == 0  # 31 s later: forgotten
    assert len(memory.recall(12.0, moved, near)) == 0  # and gone for good
    memory.remember(11.0, rock)
    memory.remember(11.0, rock)  # one copy per sweep
    assert len(memory.recall(12.0, moved, near)) == 1
    off = BlindMemory(0.0, config)
    off.remember(10.0, rock)
    assert len(off.recall(12.0, moved, near)) == 0


def test_blind_memory_keeps_what_was_seen_near_and_defers_to_what_the_sweep_sees():
    """A rock seen from 2.5 m is remembered, a wall seen from 6 m is not (within_m 4: a point
    seen from afar comes back off by the heading error times its range); a remembered point
    within defer_m of an obstacle point of the current sweep gives way to it."""
    config = BlindZoneConfig(max_radius=3.5)
    moved = ROBOT + [1.5, 0.0]
    near = ring_scan(first_ring=1.7) + [1.5, 0.0, 0.0]
    rock = np.array([[ROBOT[0] + 2.5, ROBOT[1], 0.2]])
    wall = np.array([[ROBOT[0] + 2.5, ROBOT[1] + y, 1.0] for y in (5.5, 6.0)])
    memory = BlindMemory(30.0, config)
    memory.remember(10.0, np.vstack([rock, wall]), ROBOT, within_m=4.0)
    np.testing.assert_array_equal(memory.recall(12.0, moved, near), rock)
    # The current sweep sees an obstacle 0.3 m from the remembered rock: that one stands.
    seen = rock + [0.0, 0.3, 0.0]
    assert len(memory.recall(12.0, moved, near, seen, defer_m=0.5)) == 0
    np.testing.assert_array_equal(memory.recall(12.0, moved, near, seen, defer_m=0.2), rock)
    np.testing.assert_array_equal(memory.recall(12.0, moved, near, seen), rock)  # defer off


def test_blind_memory_recalls_only_sweeps_placed_about_as_surely_as_the_new_one():
    """A rock remembered from a sweep placed under RTK float (position_std 0.3 m) is off by the
    float error: once the fix is back (0.02 m) it is not recalled, while one placed under a
    fix is; under float again, float sweeps are (their errors move together for 30-60 s)."""
    config = BlindZoneConfig(max_radius=3.5)
    moved = ROBOT + [1.5, 0.0]
    near = ring_scan(first_ring=1.7) + [1.5, 0.0, 0.0]
    under_float = np.array([[ROBOT[0] + 2.5, ROBOT[1] + 0.3, 0.2]])
    under_fix = np.array([[ROBOT[0] + 2.5, ROBOT[1], 0.2]])
    memory = BlindMemory(30.0, config)
    memory.remember(10.0, under_float, position_std=0.3)
    memory.remember(11.0, under_fix, position_std=0.02)
    fixed = memory.recall(12.0, moved, near, position_std=0.02, std_gap_m=0.1)
    np.testing.assert_array_equal(fixed, under_fix)
    floating = memory.recall(12.0, moved, near, position_std=0.25, std_gap_m=0.1)
    np.testing.assert_array_equal(floating, under_float)
    everything = memory.recall(12.0, moved, near, position_std=0.02)  # gap 0: off
    assert len(everything) == 2


def test_blind_memory_keeps_one_point_per_cell_of_a_trunks_face():
    """A trunk's face 1 m east of the robot, 2,000 returns stacked over 40 xy squares of
    2.5 cm: the memory keeps the first return of each square, so a recall gives 40 points,
    one in each square the returns fill."""
    config = BlindZoneConfig(max_radius=3.5)
    rng = np.random.default_rng(3)
    squares = np.column_stack([np.full(40, 200), np.arange(-100, -60)])  # x 5 m, y -2.5..-1.5
    order = rng.permutation(2000)
    xy = (np.repeat(squares, 50, axis=0)[order] + rng.uniform(0.05, 0.95, (2000, 2))) * 0.025
    trunk = np.column_stack([xy, rng.uniform(0.0, 1.5, 2000)])
    dense, thinned = BlindMemory(30.0, config), BlindMemory(30.0, config, cell=0.025)
    for memory in (dense, thinned):
        memory.remember(10.0, trunk)
    blind = ring_scan(first_ring=1.7)
    assert len(dense.recall(12.0, ROBOT, blind)) == 2000
    kept = thinned.recall(12.0, ROBOT, blind)
    first = {}
    for index, square in enumerate(map(tuple, np.floor(trunk[:, :2] / 0.025).astype(int))):
        first.setdefault(square, index)
    np.testing.assert_array_equal(kept, trunk[sorted(first.values())])
    assert len(kept) == 40
