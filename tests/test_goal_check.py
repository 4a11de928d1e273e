"""Where the navigator plans when the goal is in the obstacle margin of the cloud map."""

from __future__ import annotations

import math

import numpy as np

from husky_sim.navigation.goal_check import (
    APPROACH,
    FINAL,
    GOAL,
    INSIDE,
    SUBSTITUTE,
    _in_sight,
    choose_goal,
    straight_clear,
)
from husky_sim.planning.planner_config import RrtConfig
from husky_sim.planning.rrt import build_cloud_map


def ground(half: float = 15.0, step: float = 0.2) -> np.ndarray:
    axis = np.arange(-half, half + 1e-9, step)
    x, y = np.meshgrid(axis, axis)
    return np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])


def wall(x: float, y_from: float, y_to: float, step: float = 0.05) -> np.ndarray:
    y = np.arange(y_from, y_to + 1e-9, step)
    z = np.full(y.size, 0.5)
    return np.column_stack([np.full(y.size, x), y, z])


def cloud_map(obstacles: np.ndarray):
    return build_cloud_map(ground(), obstacles, RrtConfig())


def test_a_clear_goal_is_planned_to_as_it_is():
    choice = choose_goal(cloud_map(wall(5.0, -3, 3)), (0.0, 0.0), (2.0, 0.0), 0.5, 4.0)
    assert choice.kind == GOAL and choice.point == (2.0, 0.0) and choice.goal_clearance > 2.9


def test_a_goal_beside_a_wall_gets_a_clear_point_within_the_precision():
    # 0.7 m from the wall's face: the robot fits there, the 1 m margin does not.
    choice = choose_goal(cloud_map(wall(5.0, -3, 3)), (0.0, 0.0), (4.3, 0.0), 0.5, 4.0)
    assert choice.kind == SUBSTITUTE and not choice.unseen
    assert math.hypot(choice.point[0] - 4.3, choice.point[1]) <= 0.4 + 1e-9
    assert 5.0 - choice.point[0] > RrtConfig().robot_radius  # outside the margin
    assert abs(choice.point[1]) < 0.15  # straight back from the wall, toward the robot


def test_a_goal_in_an_obstacle_seen_from_near_is_inside():
    block = np.vstack([wall(x, -1.0, 1.0) for x in np.arange(3.0, 5.01, 0.1)])
    choice = choose_goal(cloud_map(block), (0.5, 0.0), (4.0, 0.0), 0.5, 4.0)
    assert choice.kind == INSIDE and choice.goal_clearance < 0.1


def test_from_afar_a_goal_in_the_margin_is_approached_not_given_up():
    block = np.vstack([wall(x, -1.0, 1.0) for x in np.arange(9.0, 11.01, 0.1)])
    choice = choose_goal(cloud_map(block), (0.0, 0.0), (10.0, 0.0), 0.5, 4.0)
    assert choice.kind == APPROACH
    x, y = choice.point
    assert math.hypot(x - 10.0, y) <= 3.0 + 1e-9  # search_m
    clearance = cloud_map(block).clearance(np.array([[x, y]]))[0]
    assert clearance > RrtConfig().robot_radius
    # The nearest clear point to the goal: just beyond the margin off the block's face.
    assert math.hypot(x - 10.0, y) < 2.3


def test_stray_returns_by_a_goal_in_grass_are_no_verdict():
    """Two obstacle returns 0.43 m from the goal (blades the CNN got wrong), the robot 0.58 m
    from it: no clear point near, but the returns fill a tenth of the seen cells at most, so
    the robot drives the last decimetres (FINAL), not a skip; from 3 m it approaches."""
    stray = np.array([[-0.1, 0.42, 0.3], [-0.05, 0.42, 0.3]])
    near = choose_goal(cloud_map(stray), (0.0, -0.58), (0.0, 0.0), 0.5, 4.0)
    assert near.kind == FINAL and near.point == (0.0, 0.0)
    far = choose_goal(cloud_map(stray), (0.0, -3.0), (0.0, 0.0), 0.5, 4.0)
    assert far.kind == APPROACH
    # The same two returns and a filled block around them: inside.
    block = np.vstack([wall(x, 0.2, 1.0) for x in np.arange(-0.5, 0.51, 0.05)])
    filled = choose_goal(cloud_map(np.vstack([stray, block])), (0.0, -0.58), (0.0, 0.3), 0.5, 4.0)
    assert filled.kind == INSIDE


def test_the_straight_final_drive_is_judged_by_the_robots_footprint():
    """straight_clear: the Husky's rectangle (back 0.5, front 0.5, sides 0.33 m, grown by
    0.1 m) from where it stands to 0.4 m short of the goal."""
    face = wall(5.0, -3, 3)  # the wall's face at x = 5
    # A goal 0.8 m from the face, the robot 1.4 m from the goal: its front stops 0.5 m from it.
    assert straight_clear(cloud_map(face), (2.8, 0.0), (4.2, 0.0), 0.5)
    # 0.3 m from it: the robot stops 0.4 m short, its bumper 0.2 m from the face (0.07 m beyond
    # the grown front); 0.1 m behind the face (inside what it belongs to), the bumper would hit.
    assert straight_clear(cloud_map(face), (3.3, 0.0), (4.7, 0.0), 0.5)
    assert not straight_clear(cloud_map(face), (3.7, 0.0), (5.1, 0.0), 0.5)
    # A post beside the way, 0.35 m off its centre line: within the grown side (0.43 m).
    post = np.array([[3.5, 0.35, 0.5]])
    assert not straight_clear(cloud_map(post), (2.8, 0.0), (4.2, 0.0), 0.5)
    # ... and 0.5 m off it: clear; as is one behind the robot's back.
    assert straight_clear(
        cloud_map(np.array([[3.5, 0.5, 0.5], [2.1, 0.0, 0.5]])), (2.8, 0.0), (4.2, 0.0), 0.5
    )
    assert not straight_clear(cloud_map(np.array([[2.35, 0.0, 0.5]])), (2.8, 0.0), (4.2, 0.0), 0.5)


def test_near_a_goal_by_a_wall_blurred_into_the_margin_the_robot_drives_straight():
    """A goal 0.8 m from a wall whose base the classifier smeared 0.5 m toward it (obstacle
    points 0.3 m from the goal): no clear point within the precision at the 1 m margin, and
    a stand-off the robot cannot approach out of. From 1.4 m the footprint sweeps nothing:
    FINAL, not a skip; from 3 m (beyond final_distance_m) the robot approaches first."""
    smear = np.vstack([wall(x, -1.0, 1.0) for x in np.arange(4.5, 5.01, 0.05)])
    goal = (4.2, 0.0)
    near = choose_goal(cloud_map(smear), (2.8, 0.0), goal, 0.5, 4.0, final_distance_m=2.0)
    assert near.kind == FINAL and near.point == goal
    far = choose_goal(cloud_map(smear), (1.2, 0.0), goal, 0.5, 4.0, final_distance_m=2.0)
    assert far.kind == APPROACH
    # Without the final drive, it is approached to where the robot stands, plan after plan.
    assert choose_goal(cloud_map(smear), (2.8, 0.0), goal, 0.5, 4.0).kind == APPROACH


def _ground_without(center: tuple[float, float], radius: float) -> np.ndarray:
    points = ground()
    return points[np.hypot(points[:, 0] - center[0], points[:, 1] - center[1]) > radius]


def test_unseen_ground_behind_a_wall_is_looked_at_from_another_side_before_a_verdict():
    """A goal 0.9 m behind a wall's face, its ground hidden, seen from 3.4 m straight in
    front: no verdict from one side (a free goal behind a wall looks the same as the inside of
    a box) but a viewpoint at least 80 deg round the goal on seen ground; once looked at from
    a second side 90 deg apart and still no ground, inside."""
    goal, robot = (4.0, 0.0), (0.6, 0.0)
    cloud = build_cloud_map(_ground_without(goal, 1.2), wall(3.1, -1.0, 1.0), RrtConfig())
    views = dict(views_apart=math.radians(60.0))
    first = choose_goal(cloud, robot, goal, 0.5, 4.0, viewed_from=np.empty((0, 2)), **views)
    assert first.kind == APPROACH and first.unseen  # a look to remember (the navigator's)
    x, y = first.point
    bearing = math.degrees(abs(math.atan2(y - goal[1], x - goal[0])))
    assert bearing <= 180.0 - 80.0 + 1e-6  # at least 80 deg round from the robot's 180
    assert math.hypot(x - goal[0], y - goal[1]) <= 3.5 + 1e-9
    assert cloud.clearance(np.array([first.point]))[0] > RrtConfig().robot_radius
    # From the side (90 deg round), the earlier look in front remembered: inside.
    side = (4.0, 3.0)
    second = choose_goal(cloud, side, goal, 0.5, 4.0, viewed_from=np.array([robot]), **views)
    assert second.kind == INSIDE and second.unseen
    # The same look without the earlier one: another viewpoint, not a verdict; and without
    # the rule (views_apart 0), inside at once, as before.
    assert choose_goal(cloud, side, goal, 0.5, 4.0, **views).kind == APPROACH
    assert choose_goal(cloud, robot, goal, 0.5, 4.0).kind == INSIDE


def test_looks_across_a_walls_face_are_no_verdict_while_a_side_it_can_be_seen_from_remains():
    """A goal 0.9 m behind an L of walls (west and north of it), its ground unseen, looked at
    from the west and then from the north, 90 deg apart, both across a wall's face: no
    verdict while a side with a line of sight to it remains (fresh course 2044, continuous:
    two looks in a wall's shadow had made one), but a viewpoint on such a side. Looked at
    from there, in plain sight, and still no ground: inside. In a closed box (a face seen on
    every side) two looks are a verdict: there is no side it could be seen from."""
    goal = (4.0, 0.0)
    walls = np.vstack([wall(3.1, -1.5, 3.0), np.column_stack([wall(3.0, 3.1, 5.5)[:, [1, 0, 2]]])])
    cloud = build_cloud_map(_ground_without(goal, 1.2), walls, RrtConfig())
    views = dict(views_apart=math.radians(60.0))
    west, north = (0.6, 0.0), (4.0, 3.8)
    choice = choose_goal(cloud, north, goal, 0.5, 4.0, viewed_from=np.array([west]), **views)
    assert choice.kind == APPROACH and choice.unseen
    x, y = choice.point
    bearing = math.degrees(math.atan2(y - goal[1], x - goal[0]))
    assert -100.0 - 1e-6 <= bearing <= 10.0 + 1e-6  # 80 deg or more from the west and north
    assert _in_sight(cloud, np.array([choice.point]), np.array(goal))[0]
    assert not _in_sight(cloud, np.array([west, north]), np.array(goal)).any()
    south = (4.0, -2.5)
    looks = np.array([west, north])
    assert choose_goal(cloud, south, goal, 0.5, 4.0, viewed_from=looks, **views).kind == INSIDE
    # The closed box: its four faces 1 m round the goal.
    box = np.vstack(
        [wall(3.0, -1.0, 1.0), wall(5.0, -1.0, 1.0)]
        + [np.column_stack([wall(y, 3.0, 5.0)[:, [1, 0, 2]]]) for y in (-1.0, 1.0)]
    )
    boxed = build_cloud_map(_ground_without(goal, 1.2), box, RrtConfig())
    choice = choose_goal(boxed, north, goal, 0.5, 4.0, viewed_from=np.array([west]), **views)
    assert choice.kind == INSIDE and choice.unseen


def test_a_goal_by_a_crates_face_approached_across_its_corner_is_come_at_another_way():
    """The goal 0.3 m north of a crate's face, the robot 1.06 m north-west of it, in the
    margin all the way: no clear point within the precision or on the way, the straight
    drive's footprint would sweep the crate's corner, and the crate fills a third of the cells
    near the goal: no verdict, but a clear seen point farther out to come at the goal from
    (tuning course 1008, continuous, had been skipped as inside)."""
    crate = np.vstack([wall(x, -1.2, -0.3) for x in np.arange(-1.0, 0.81, 0.1)])
    cloud = cloud_map(crate)
    goal, robot = (0.0, 0.0), (-0.75, 0.75)
    choice = choose_goal(cloud, robot, goal, 0.5, 4.0, final_distance_m=2.0)
    assert choice.kind == APPROACH
    x, y = choice.point
    assert y > 0.0  # on the goal's open side
    assert cloud.clearance(np.array([choice.point]))[0] > RrtConfig().robot_radius
    assert math.hypot(x - goal[0], y - goal[1]) <= 3.0 + 1e-9


def test_a_goal_the_map_puts_in_a_walls_face_is_no_verdict_while_the_position_is_uncertain():
    """A 2.1 m thick block whose face the map puts 0.1 m beyond the goal, with no ground seen
    behind the face: taken as exact, the goal is inside; with the map possibly 0.45 m off (an
    RTK-float estimate), points round the goal lie in front of the face, so the robot comes
    closer and looks again. A goal 1 m deep in the block is inside either way."""
    g = ground()
    slab = (g[:, 0] >= 3.9) & (g[:, 0] <= 6.0) & (np.abs(g[:, 1]) <= 1.5)
    block = np.vstack([wall(x, -1.5, 1.5) for x in np.arange(3.9, 6.01, 0.1)])
    map_ = build_cloud_map(g[~slab], block, RrtConfig())
    for goal, spread, kind in [
        ((4.0, 0.0), 0.0, INSIDE),
        ((4.0, 0.0), 0.45, APPROACH),
        ((5.0, 0.0), 0.0, INSIDE),
        ((5.0, 0.0), 0.45, INSIDE),
    ]:
        choice = choose_goal(
            map_, (1.0, 0.0), goal, 0.5, 4.0, final_distance_m=2.0, spread_m=spread
        )
        assert choice.kind == kind, (goal, spread, choice)


def test_one_return_with_no_ground_seen_round_it_fills_no_goal():
    """A goal in tall grass seen from 3.8 m: the grass hides the ground within 0.5 m of it,
    and one return the CNN calls an obstacle lies 0.28 m off. It is the only cell seen there,
    so it is all of the seen cells, but one cell is no rock (the meadow's waypoint 8 was
    skipped as inside): no verdict; three cells of a rock are one."""
    hidden = ground()
    hidden = hidden[np.hypot(hidden[:, 0], hidden[:, 1]) > 0.6]  # the grass hides the goal's
    stalk = np.array([[0.28, 0.0, 0.4]])
    cloud = build_cloud_map(hidden, stalk, RrtConfig())
    choice = choose_goal(cloud, (0.0, -3.8), (0.0, 0.0), 0.5, 4.0, views_apart=math.radians(60))
    assert choice.kind == APPROACH
    rock = np.array([[0.28 + dx, dy, 0.3] for dx in (0.0, 0.2) for dy in (-0.2, 0.0, 0.2)])
    cloud = build_cloud_map(hidden, rock, RrtConfig())
    choice = choose_goal(cloud, (0.0, -3.8), (0.0, 0.0), 0.5, 4.0, views_apart=math.radians(60))
    assert choice.kind == INSIDE
