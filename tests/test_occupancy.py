"""Ground-truth occupancy: footprints of each geom type, reachability, shortest paths."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from husky_sim.sim.occupancy import ROBOT_RADIUS, robot_footprint, robot_height, world_occupancy
from husky_sim.sim.world import build_world
from husky_sim.sim.world_config import world_from_mapping


def occupancy_of(obstacles: list[dict], size: float = 20.0, **world):
    config = world_from_mapping({"size": [size, size], "obstacles": obstacles, **world})
    return world_occupancy(config)


def area(occupancy) -> float:
    return float(occupancy.occupied.sum()) * occupancy.resolution**2


def test_a_box_covers_its_rotated_rectangle():
    occupancy = occupancy_of([{"type": "box", "pos": [2.0, -1.0], "yaw": 30, "size": [3, 1, 1]}])
    assert area(occupancy) == pytest.approx(3.0, rel=0.08)
    yaw = math.radians(30)
    along = (2.0 + 1.3 * math.cos(yaw), -1.0 + 1.3 * math.sin(yaw))  # inside, near the end
    beside = (2.0 - 0.7 * math.sin(yaw), -1.0 + 0.7 * math.cos(yaw))  # 0.2 m off the side
    assert occupancy.occupied_at(*along) and not occupancy.occupied_at(*beside)
    assert not occupancy.occupied_at(2.0 + 1.7 * math.cos(yaw), -1.0 + 1.7 * math.sin(yaw))


def test_a_tree_is_its_trunk_not_its_crown_and_a_rock_its_ellipse():
    occupancy = occupancy_of(
        [
            {"type": "tree", "pos": [-4.0, 0.0], "size": [0.4, 3.0, 6.0]},
            {"type": "rock", "pos": [4.0, 0.0], "size": [1.0, 0.6, 0.3]},
        ]
    )
    x, _ = occupancy.centres()
    left = occupancy.occupied[:, x < 0]
    right = occupancy.occupied[:, x > 0]
    # The crown (3 m across, from 2.1 m up) is above the robot: only the trunk's disc counts.
    assert left.sum() * 0.01 == pytest.approx(math.pi * 0.2**2, rel=0.35)
    assert occupancy.occupied_at(-4.0, 0.0) and not occupancy.occupied_at(-4.0, 1.0)
    # The rock: most of its ellipse (its centre is 0.09 m up, its bottom buried).
    assert right.sum() * 0.01 == pytest.approx(math.pi * 0.5 * 0.3, rel=0.15)


def test_a_car_blocks_its_body_and_wheels():
    occupancy = occupancy_of([{"type": "car", "pos": [0.0, 0.0], "size": [4.4, 1.8, 1.5]}])
    assert area(occupancy) == pytest.approx(4.4 * 1.8, rel=0.12)
    assert occupancy.occupied_at(0.0, 0.0) and occupancy.occupied_at(2.0, 0.7)
    assert not occupancy.occupied_at(2.6, 0.0) and not occupancy.occupied_at(0.0, 1.1)


def test_the_robot_is_read_from_its_geoms():
    world = build_world(world_from_mapping({"size": [10, 10]}))
    model, semantics = world.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    back, front, right, left = robot_footprint(model, data, semantics, "base")
    # Clearpath's datasheet: 990 x 670 mm; the model's sensors sit inside that outline.
    assert front - back == pytest.approx(0.99, abs=0.06)
    assert left - right == pytest.approx(0.67, abs=0.04)
    assert 0.6 < robot_height(model, data, semantics) < 1.2  # with the LiDAR on its mast
    assert ROBOT_RADIUS > (left - right) / 2


def test_an_empty_world_has_straight_paths_and_a_wall_a_detour():
    empty = occupancy_of([])
    assert empty.path_length((-6.0, -3.0), (6.0, 4.0), within=0.0 + 0.2) == pytest.approx(
        math.hypot(12.0, 7.0) - 0.2, abs=0.15
    )
    assert math.isinf(empty.clearance(np.array([[0.0, 0.0]]))[0])
    walled = occupancy_of([{"type": "wall", "pos": [0.0, 0.0], "yaw": 90, "size": [6, 0.3, 2]}])
    length = walled.path_length((-5.0, 0.0), (5.0, 0.0), within=0.1)
    corner = 2 * math.hypot(5.0, 3.0)  # through the wall's end itself
    assert corner < length < 2 * math.hypot(5.0, 3.0 + ROBOT_RADIUS + 0.2)
    path = walled.shortest_path((-5.0, 0.0), (5.0, 0.0), within=0.1)
    assert walled.clearance(path).min() >= ROBOT_RADIUS - 0.1  # every corner kept clear
    assert len(path) <= 6  # pulled taut: a few corners, not a staircase


def test_a_gap_is_passable_exactly_when_the_robot_fits():
    def gap_world(width: float):
        half = 10.0
        length = half - width / 2  # two walls from the edges, the gap in the middle
        return occupancy_of(
            [
                {
                    "type": "wall",
                    "pos": [0.0, half - length / 2],
                    "yaw": 90,
                    "size": [length, 0.3, 1],
                },
                {
                    "type": "wall",
                    "pos": [0.0, -half + length / 2],
                    "yaw": 90,
                    "size": [length, 0.3, 1],
                },
            ]
        )

    assert gap_world(1.5).reachable((-5.0, 0.0), (5.0, 0.0))  # 0.67 m robot + 0.83 m
    assert not gap_world(0.6).reachable((-5.0, 0.0), (5.0, 0.0))  # narrower than the robot
    assert gap_world(0.6).reachable((-5.0, 0.0), (-5.0, 6.0))  # its own side is fine


def test_a_goal_in_a_closed_pen_is_unreachable_and_one_in_a_box_is_occupied():
    pen = [
        {"type": "wall", "pos": [4.0, 2.0], "size": [4.3, 0.3, 1]},
        {"type": "wall", "pos": [4.0, -2.0], "size": [4.3, 0.3, 1]},
        {"type": "wall", "pos": [2.0, 0.0], "yaw": 90, "size": [4.3, 0.3, 1]},
        {"type": "wall", "pos": [6.0, 0.0], "yaw": 90, "size": [4.3, 0.3, 1]},
        {"type": "box", "pos": [-4.0, 0.0], "size": [2, 2, 1]},
    ]
    occupancy = occupancy_of(pen)
    assert not occupancy.occupied_at(4.0, 0.0)
    assert not occupancy.reachable((-7.0, 0.0), (4.0, 0.0))
    assert occupancy.occupied_at(-4.0, 0.0)
    assert not occupancy.reachable((-7.0, 5.0), (-4.0, 0.0), within=0.5)
    # Next to the box (0.6 m from its face) a goal is reachable within the precision.
    assert occupancy.reachable((-7.0, 5.0), (-4.0, 1.6), within=0.5)


def test_on_rough_ground_an_obstacle_covers_what_it_rises_over():
    terrain = {"type": "fractal", "amplitude": 0.4}
    occupancy = occupancy_of(
        [{"type": "box", "pos": [0.0, 0.0], "size": [2, 2, 0.6]}], terrain=terrain
    )
    assert area(occupancy) == pytest.approx(4.0, rel=0.1)
