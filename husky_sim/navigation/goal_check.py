"""Where to plan when the goal lies in the obstacle margin of the cloud map.

The planner keeps the robot `obstacle_radius` (its radius plus a margin, 1 m by default) from
every obstacle point, so a goal nearer than that to one cannot be planned to. Two different
things look like that on a classified cloud:

- a goal seen from afar: a few sparse returns near it (rough ground at a grazing angle, the
  edge of an obstacle beside it) put an obstacle point within the margin. One sweep from 10 m
  is no proof that the goal is inside an obstacle: the robot should drive closer and look again.
- a goal next to an obstacle (a waypoint 0.6 m from a wall): the goal is free, and a point
  within the mission's precision of it lies outside the margin.

`choose_goal` returns what to plan to: the goal itself when it is clear; from farther than
`check_distance_m`, the clear point nearest the goal (an approach point: the plan counts as not
reaching the goal, and the robot re-plans from there); from nearer, a clear point within the
mission's precision (reaching it reaches the waypoint); failing that, from within
`final_distance_m`, the straight drive to within the precision when the robot's own footprint
(not the planner's margin) sweeps no obstacle point on the way (`FINAL`: a goal 0.6-1 m from a
wall, whose base the classifier blurs into the margin); and only when none of these exists
from near, and obstacle points fill the cells around the goal (a rock, a box) or no ground was
seen within the precision of it from two bearings `views_apart` apart and no side is left that
it could be seen from (the inside of a box, behind its faces: from one side, or from two in
the shadow of a long wall, the ground behind a wall that hides the goal is just as unseen),
the verdict `inside` (the navigator skips the waypoint as inside an obstacle). The map
is drawn from the pose estimate and the goal is not, so both verdicts must hold wherever within
`spread_m` of the goal it may lie on the map (a few times the estimate's `position_std`: under
an RTK-float fix beside a wall the map is 0.3-0.5 m off).

Pure: numpy and a CloudMap (husky_sim.planning.cloud_map). Frames: world, metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from husky_sim.planning.cloud_map import CloudMap
from husky_sim.policy import HUSKY_FOOTPRINT

GOAL, APPROACH, SUBSTITUTE, INSIDE = "goal", "approach", "substitute", "inside"
# Drive straight to the goal: its footprint sweeps nothing (straight_clear), or it stands within
# 2 precisions of it with nothing clear nearer.
FINAL = "final"
_RING_STEP_M = 0.1  # radial step of the candidate rings around the goal
_CLEAR_BY_M = (
    0.05  # a candidate's clearance beyond the margin (points on the margin's edge flicker)
)
# A line of sight to the goal: no obstacle point nearer to it than this (m; a seen wall is a
# row of points 5 cm apart), sampled every _SIGHT_STEP_M.
_SIGHT_CLEAR_M, _SIGHT_STEP_M = 0.1, 0.05
# A goal's cells are filled by an obstacle only with at least this many cells of it: one or two
# returns with no ground seen round them are tall grass's stalks, not a body (the meadow's
# waypoint 8, in grass: one return seen from 3.8 m made an inside verdict, stop and plan).
_FILLED_MIN_CELLS = 3


@dataclass(frozen=True)
class GoalChoice:
    """kind: GOAL (plan to the goal), APPROACH (plan to `point`, short of the goal),
    SUBSTITUTE (plan to `point`, within the precision of the goal) or INSIDE (no clear point
    within the precision, seen from near); point: where to plan to (m, world; the goal for GOAL
    and INSIDE); goal_clearance: the goal's distance (m) to the nearest obstacle point;
    unseen: looked at from within check_distance_m, and no ground seen near it (a look that
    counts toward a verdict: the navigator remembers where it was taken, `viewed_from`)."""

    kind: str
    point: tuple[float, float]
    goal_clearance: float
    unseen: bool = False


def choose_goal(
    cloud_map: CloudMap,
    robot: tuple[float, float],
    goal: tuple[float, float],
    precision_m: float,
    check_distance_m: float,
    search_m: float = 3.0,
    inside_m: float = 0.5,
    final_distance_m: float = 0.0,
    footprint: tuple[float, float, float, float] = HUSKY_FOOTPRINT,
    final_margin_m: float = 0.1,
    viewed_from: np.ndarray | None = None,
    views_apart: float = 0.0,
    spread_m: float = 0.0,
) -> GoalChoice:
    """What to plan to toward `goal` from `robot` on `cloud_map` (see the module docstring).

    precision_m: how near the goal counts as reached (a substitute lies within 0.8 of it);
    check_distance_m: from at most this far, a goal with no clear point within the precision is
    judged inside an obstacle when an obstacle point lies within inside_m of it (the robot's
    half length) and obstacles fill half the seen cells within inside_m, or no ground was seen
    within precision_m of it; search_m: how far from the goal an approach point may lie;
    final_distance_m: from at most this far (0: never), the straight drive to within the
    precision (FINAL) when the robot's footprint (back, front, right, left: m, x forward),
    grown by final_margin_m, sweeps no obstacle point (`straight_clear`). viewed_from (K, 2):
    where the robot looked at this goal before and saw no ground near it (m; a look that saw
    ground is no view toward a verdict: fresh course 2044); unseen ground is a verdict only
    once one of them within check_distance_m lies at a bearing from the goal at least
    views_apart (rad) from the robot's (0: at once), and either the robot sees the goal in
    plain sight (`_in_sight`) or no viewpoint with a line of sight to it is left on a side
    views_apart + 20 deg from every look (`_viewpoints`, sighted). spread_m: how far the
    goal's place on the map may be off (m: the map is drawn from the pose estimate, the goal
    is not; a few times `Estimate.position_std`, under an RTK-float fix 0.3-0.5 m): both
    verdicts must hold at every point within spread_m of the goal (a goal 0.6 m beside a
    wall, on a map 0.4 m off toward it, is no goal inside the wall).
    """
    goal_point = np.asarray(goal, dtype=float)
    margin = cloud_map.obstacle_radius + _CLEAR_BY_M
    clearance = float(cloud_map.clearance(goal_point[None])[0])
    if clearance > cloud_map.obstacle_radius:
        return GoalChoice(GOAL, (float(goal[0]), float(goal[1])), clearance)
    distance = math.hypot(goal[0] - robot[0], goal[1] - robot[1])
    substitute = _nearest_clear(
        cloud_map, goal_point, 0.8 * precision_m, margin, robot, supported=True
    )
    if substitute is not None:
        return GoalChoice(SUBSTITUTE, substitute, clearance)
    if distance <= final_distance_m and straight_clear(
        cloud_map, robot, goal, precision_m, footprint, final_margin_m
    ):
        return GoalChoice(FINAL, (float(goal[0]), float(goal[1])), clearance)
    unseen = distance <= check_distance_m and not _ground_seen(
        cloud_map, goal_point, precision_m + spread_m
    )
    inside = GoalChoice(INSIDE, (float(goal[0]), float(goal[1])), clearance, unseen)
    if distance <= check_distance_m and _filled(cloud_map, goal_point, inside_m, spread_m):
        return inside
    if unseen and views_apart <= 0.0:
        return inside
    if unseen:  # look again from another side: one it can be seen from, if there is one
        apart = _views_apart(goal, robot, viewed_from, check_distance_m) >= views_apart
        if apart and _in_sight(cloud_map, np.asarray(robot, dtype=float)[None], goal_point)[0]:
            return inside  # from two sides, the second in plain sight, and no ground
        sighted, other = _viewpoints(
            cloud_map, goal, robot, viewed_from, check_distance_m, views_apart, margin
        )
        if apart and sighted is None:
            return inside  # from two sides, and no other side it can be seen from
        viewpoint = sighted if sighted is not None else other
        if viewpoint is not None:
            return GoalChoice(APPROACH, viewpoint, clearance, unseen)
    # From afar, or near a goal an obstacle point is no nearer than the robot's half length to
    # (beside a wall, in a tree stand, seen through gaps): drive toward it and look again.
    reach = min(search_m, max(distance - 0.5 * check_distance_m, precision_m))
    approach = _nearest_clear(cloud_map, goal_point, reach, margin, robot)
    if approach is None:  # nothing clear near the goal: drive toward it and look again
        direction = (np.asarray(robot, dtype=float) - goal_point) / max(distance, 1e-9)
        line = goal_point + np.arange(0.0, distance, _RING_STEP_M)[:, None] * direction
        clear = np.flatnonzero(cloud_map.clearance(line) > margin)
        if clear.size == 0 and distance <= 2.0 * precision_m:
            # At the goal but for the last decimetres, and no evidence it is inside anything
            # (a stray obstacle return or two in tall grass): drive them straight.
            return GoalChoice(FINAL, (float(goal[0]), float(goal[1])), clearance, unseen)
        if clear.size == 0 and reach < search_m:
            # Nothing clear within the reach (near the goal: its precision) nor on the way: a
            # seen clear point farther out, to come at the goal from another side (a goal
            # 0.35 m from a crate's face, approached across its corner: tuning course 1008,
            # continuous, had been skipped as inside).
            farther = _nearest_clear(cloud_map, goal_point, search_m, margin, robot, supported=True)
            if farther is not None:
                return GoalChoice(APPROACH, farther, clearance, unseen)
        if clear.size == 0:
            return inside
        approach = (float(line[clear[0], 0]), float(line[clear[0], 1]))
    return GoalChoice(APPROACH, approach, clearance, unseen)


def straight_clear(
    cloud_map: CloudMap,
    robot: tuple[float, float],
    goal: tuple[float, float],
    precision_m: float,
    footprint: tuple[float, float, float, float] = HUSKY_FOOTPRINT,
    margin_m: float = 0.1,
) -> bool:
    """Whether the robot, turned to the goal and driven straight at it until within
    0.8 precision_m of it, sweeps no obstacle point of the map with its footprint (back, front,
    right, left: m, x forward) grown by margin_m (and the map's obstacle voxels' half
    diagonal): the rectangle from its back where it stands to its front where it stops."""
    here, there = np.asarray(robot, dtype=float), np.asarray(goal, dtype=float)
    distance = float(np.hypot(*(there - here)))
    points = cloud_map.obstacle_points
    if distance < 1e-9 or len(points) == 0:
        return True
    forward = (there - here) / distance
    travel = max(distance - 0.8 * precision_m, 0.0)
    back, front, right, left = footprint
    grow = margin_m + cloud_map.obstacle_voxel / math.sqrt(2.0)
    offsets = points - here
    along = offsets @ forward
    across = offsets @ np.array([-forward[1], forward[0]])
    swept = (
        (along >= back - grow)
        & (along <= travel + front + grow)
        & (across >= right - grow)
        & (across <= left + grow)
    )
    return not bool(np.any(swept))


def _filled(cloud_map: CloudMap, goal: np.ndarray, inside_m: float, spread_m: float) -> bool:
    """Whether an obstacle point lies within inside_m of the goal and obstacles fill half the
    seen cells within inside_m of it, and _FILLED_MIN_CELLS of them at least (a rock, a box),
    there and at the 8 points spread_m round it (where the goal may really lie on the map)."""
    points = goal[None]
    if spread_m > 0.0:
        angles = np.arange(8) * (math.pi / 4.0)
        ring = goal + spread_m * np.column_stack([np.cos(angles), np.sin(angles)])
        points = np.vstack([points, ring])
    if np.any(cloud_map.clearance(points) > inside_m):
        return False
    reach = inside_m + spread_m + 1e-6  # the points any of the shares can count, cut once
    obstacles, ground = (
        cloud[np.hypot(cloud[:, 0] - goal[0], cloud[:, 1] - goal[1]) <= reach]
        for cloud in (cloud_map.obstacle_points, cloud_map.traversable_points)
    )
    for point in points:
        share, cells = _obstacle_share(obstacles, ground, cloud_map.resolution, point, inside_m)
        if share < 0.5 or cells < _FILLED_MIN_CELLS:
            return False
    return True


def _obstacle_share(
    obstacles: np.ndarray, ground: np.ndarray, resolution: float, goal: np.ndarray, within: float
) -> tuple[float, int]:
    """The share of the map's cells (`resolution` m) within `within` m of the goal that hold an
    obstacle point, among those that hold any point (obstacle or ground), and how many hold one:
    a rock or a box there fills most of them; a few stray obstacle returns in tall grass or on
    rough ground do not."""
    cells = []
    for points in (obstacles, ground):
        near = points[np.hypot(points[:, 0] - goal[0], points[:, 1] - goal[1]) <= within]
        cells.append({tuple(cell) for cell in np.floor(near / resolution).astype(int)})
    obstacle, seen = cells[0], cells[0] | cells[1]
    return (len(obstacle) / len(seen) if seen else 0.0), len(obstacle)


def _viewpoints(
    cloud_map: CloudMap,
    goal: tuple[float, float],
    robot: tuple[float, float],
    viewed_from: np.ndarray | None,
    within: float,
    views_apart: float,
    margin: float,
) -> tuple[tuple[float, float] | None, tuple[float, float] | None]:
    """Where to look at the goal from next: clear points on seen ground within `within` m of
    the goal, the nearest to the robot of those (None: there is none) whose bearing from it
    lies more than `views_apart` (rad, and 20 deg to spare for stopping short of it)
    (sighted) from each of the robot's and earlier views' (`viewed_from`: a side not yet
    looked from), with a line of sight to the goal on the map (`_in_sight`: nothing seen in
    the way, as round the end of the wall that hid it); (other) from one of them at least."""
    goal_point = np.asarray(goal, dtype=float)
    robot_point = np.asarray(robot, dtype=float)
    seen_at = np.concatenate(
        [
            _bearings(robot_point[None], goal_point, math.inf),
            _bearings(viewed_from, goal_point, within),
        ]
    )
    distance = float(np.hypot(*(robot_point - goal_point)))
    bearings = np.arange(-180.0, 180.0, 10.0) * (math.pi / 180.0)
    radii = np.unique(np.clip([distance, 0.6 * within], 1.0, within - 0.5))
    bearing, radius = (grid.ravel() for grid in np.meshgrid(bearings, radii))
    apart = _apart(bearing[:, None], seen_at[None, :])
    least = views_apart + math.radians(20.0)
    other = apart.max(axis=1) >= least
    candidates = goal_point + (radius * np.column_stack([np.cos(bearing), np.sin(bearing)]).T).T
    candidates, new_side = candidates[other], (apart.min(axis=1) >= least)[other]
    if len(candidates) == 0:
        return None, None
    clear = cloud_map.clearance(candidates) > margin
    clear &= cloud_map.valid(candidates, cloud_map.start_rule(robot_point))
    candidates, new_side = candidates[clear], new_side[clear]
    sighted = new_side.copy()
    if sighted.any():
        sighted[sighted] = _in_sight(cloud_map, candidates[sighted], goal_point)
    return _nearest(candidates[sighted], robot_point), _nearest(candidates, robot_point)


def _nearest(points: np.ndarray, robot: np.ndarray) -> tuple[float, float] | None:
    """The point (of K, 2) nearest the robot (None: K = 0)."""
    if len(points) == 0:
        return None
    best = int(np.argmin(np.hypot(*(points - robot).T)))
    return float(points[best, 0]), float(points[best, 1])


def _in_sight(cloud_map: CloudMap, origins: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Per origin (K, 2): whether the straight line from it to the goal passes no obstacle
    point of the map nearer than _SIGHT_CLEAR_M (what the LiDAR there sees the goal's ground
    past; a look at it across a seen wall's face is none)."""
    offsets = goal - origins
    steps = np.maximum(np.ceil(np.hypot(offsets[:, 0], offsets[:, 1]) / _SIGHT_STEP_M), 1)
    steps = steps.astype(int)
    which = np.repeat(np.arange(len(origins)), steps + 1)
    starts = np.concatenate([[0], np.cumsum(steps + 1)[:-1]])
    fraction = (np.arange(len(which)) - starts[which]) / steps[which]
    samples = origins[which] + fraction[:, None] * offsets[which]
    blocked = cloud_map.clearance(samples) <= _SIGHT_CLEAR_M
    return ~np.logical_or.reduceat(blocked, starts)


def _views_apart(
    goal: tuple[float, float],
    robot: tuple[float, float],
    viewed_from: np.ndarray | None,
    within: float,
) -> float:
    """The widest angle (rad) at the goal between the robot and an earlier view of it from at
    most `within` m (0 without one)."""
    goal_point = np.asarray(goal, dtype=float)
    bearings = _bearings(viewed_from, goal_point, within)
    if len(bearings) == 0:
        return 0.0
    here = math.atan2(robot[1] - goal[1], robot[0] - goal[0])
    return float(np.max(_apart(bearings, here)))


def _bearings(points: np.ndarray | None, goal: np.ndarray, within: float) -> np.ndarray:
    """The bearings (rad) from the goal of the points (K, 2; None: none) within `within` m."""
    if points is None or len(points) == 0:
        return np.empty(0)
    offsets = np.asarray(points, dtype=float).reshape(-1, 2) - goal
    offsets = offsets[np.hypot(offsets[:, 0], offsets[:, 1]) <= within]
    return np.arctan2(offsets[:, 1], offsets[:, 0])


def _apart(first: np.ndarray, second: np.ndarray | float) -> np.ndarray:
    """|first - second| wrapped to [0, pi] (rad), element-wise."""
    return np.abs(np.angle(np.exp(1j * (first - second))))


def _ground_seen(cloud_map: CloudMap, goal: np.ndarray, within: float) -> bool:
    """Whether traversable ground was seen within `within` m of the goal (inside a box, behind
    the one face the LiDAR sees, it never is)."""
    ground = cloud_map.traversable_points
    if len(ground) == 0:
        return False
    return bool(np.any(np.hypot(ground[:, 0] - goal[0], ground[:, 1] - goal[1]) <= within))


def _nearest_clear(
    cloud_map: CloudMap,
    goal: np.ndarray,
    reach: float,
    margin: float,
    robot: tuple[float, float],
    supported: bool = False,
) -> tuple[float, float] | None:
    """The point within `reach` of `goal` farther than `margin` from every obstacle point that
    is nearest the goal (among equals, nearest the robot); None if there is none. supported:
    only points valid on the map (seen ground under them: behind the one face of a box that
    the LiDAR sees, its inside looks clear, but no ground is seen there)."""
    if reach <= 0.0:
        return None
    radii = np.arange(_RING_STEP_M, reach + 1e-9, _RING_STEP_M)
    points = []
    for radius in radii:
        count = max(8, int(math.ceil(2.0 * math.pi * radius / _RING_STEP_M)))
        angles = np.arange(count) * (2.0 * math.pi / count)
        points.append(goal + radius * np.column_stack([np.cos(angles), np.sin(angles)]))
    candidates = np.vstack(points)
    clear = cloud_map.clearance(candidates) > margin
    if supported:
        clear &= cloud_map.valid(candidates, cloud_map.start_rule(np.asarray(robot, dtype=float)))
    if not clear.any():
        return None
    candidates = candidates[clear]
    to_goal = np.round(np.hypot(*(candidates - goal).T) / _RING_STEP_M)
    to_robot = np.hypot(*(candidates - np.asarray(robot, dtype=float)).T)
    best = int(np.lexsort((to_robot, to_goal))[0])
    return float(candidates[best, 0]), float(candidates[best, 1])
