"""The `mission` and `navigator` sections of a scenario, importable without the simulator or
the planners (no numba, scipy, open3d or torch), so a scenario loads and is checked fast."""

from __future__ import annotations

import math
from dataclasses import dataclass

from husky_sim.config import constrained
from husky_sim.planning.planner_config import BlindZoneConfig, RrtConfig, SmoothingConfig
from husky_sim.planning.routes import RouteConfig


@dataclass(frozen=True)
class MissionConfig:
    """The `mission` section: a route of waypoints and when the mission ends.

    precision: reach radius (m). stuck_time_s / stuck_distance_m: failure when the robot moves
    less than stuck_distance_m in stuck_time_s. fix_timeout_s: stop when the last GNSS fix is
    older than this (NO_FIX or an outage) and resume when fixes return.
    """

    route: RouteConfig = RouteConfig()
    precision: float = constrained(0.5, positive=True)
    advance_when_passed: bool = False
    stuck_time_s: float = constrained(20.0, positive=True)
    stuck_distance_m: float = constrained(0.3, positive=True)
    fix_timeout_s: float = constrained(0.5, positive=True)


@dataclass(frozen=True)
class NavigatorConfig:
    """The `navigator` section (thesis parameters by default: epsilon 0.4 m, 1000 nodes)."""

    mode: str = constrained("stop_and_plan", choices=("stop_and_plan", "continuous"))
    classifier: str = constrained("cnn", choices=("cnn", "geometric", "ground_truth"))
    model: str = ""  # CNN checkpoint; empty: the shipped assets/models/traversability.pt
    rrt: RrtConfig = RrtConfig()
    smoothing: SmoothingConfig = SmoothingConfig()
    blind_zone: BlindZoneConfig = BlindZoneConfig()
    crop_radius_m: float = constrained(20.0, positive=True)  # cloud kept around the robot
    # Obstacle points higher than this above the ground seen in their 1 m cell are overhead
    # (a tree crown the robot, 0.8 m tall, passes under) and left out of the plan, as ROS
    # costmaps' max_obstacle_height; a cell with no ground seen keeps all its points. 0: none
    # left out (the thesis: the crown's whole footprint blocks).
    max_obstacle_height_m: float = constrained(1.2, nonnegative=True)
    # Tracked points along a local path, about this far apart (smoothing.decimate): the
    # Lyapunov law sets v = kd d, so closer points would keep the robot at v_min.
    path_spacing_m: float = constrained(1.5, positive=True)
    path_precision_m: float = constrained(0.35, positive=True)
    # The controller is given each tracked point on its bearing from the robot but as far off
    # as the local path left to drive, up to this (m; 0: the point itself). The Lyapunov and
    # PD laws set the speed from the distance (v = kd d cos psi, kd 0.175/s), so aimed at a
    # point 1.5 m on the robot slowed to v_min before each one: on fresh courses 3009 and 3022
    # (stop and plan) it drove 280-320 s of its 850-910 s at 0.1 m/s, and ran out of time.
    # The heading error, and with it the yaw rate, stay the point's; 1.75 m gives v_max
    # (0.3 m/s) on a straight.
    track_distance_m: float = constrained(1.75, nonnegative=True)
    trim_unreached_m: float = constrained(1.0, nonnegative=True)  # dropped from case-2 paths
    # stop_and_plan follows a case-2 path (to the node nearest an unseen goal) at most this far
    # before it stops and plans again: beyond that the path runs over ground seen from afar,
    # sparsely, where a box can hide (continuous mode re-checks its path every period anyway).
    max_unreached_path_m: float = constrained(6.0, positive=True)
    # ... and a path that reaches the goal at most this far (0: to its end): what was seen from
    # 8 m or more is seen again from nearer before the robot drives over it (a low rock, the
    # skirt of a bush the CNN takes for ground from afar).
    max_reached_path_m: float = constrained(8.0, nonnegative=True)
    max_attempts: int = constrained(4, min=1)  # plans without progress before a skip
    # A graded margin: when a visit would be skipped for want of progress (max_attempts plans,
    # no tree node nearer the goal, a stall), it is planned again, max_attempts more times,
    # with the obstacle margin narrowed from rrt.robot_radius (1 m, the thesis' 0.5 m robot +
    # 0.5 m) to this radius (m): 5 cm over the Husky's half-diagonal (0.6 m), through gaps of
    # 1.4 m that the 1 m margin closes (it needs 2.08 m). Tuning courses 1006-1017 (stop and
    # plan): success 6/12 wide, 8/12 at 0.6 m (a trunk grazed), 10/12 at 0.65 m, false skips
    # 4 -> 0. 0: skip at once, as before.
    narrow_robot_radius_m: float = constrained(0.65, nonnegative=True)
    # A waypoint not 1 m closer (navigator.STALL_M) for this long is skipped too.
    stall_timeout_s: float = constrained(120.0, positive=True)
    # A goal in the obstacle margin of the cloud map is judged inside an obstacle only when seen
    # from at most this far (m); from farther the robot drives to the clear point nearest it and
    # looks again (husky_sim.navigation.goal_check).
    goal_check_distance_m: float = constrained(4.0, positive=True)
    # A goal whose ground was never seen is judged inside an obstacle (the inside of a box,
    # behind the face the LiDAR sees) only once it was looked at, from within
    # goal_check_distance_m, from two bearings at least this far apart: from one side, the
    # ground behind a wall that hides a waypoint is just as unseen (tuning course 1015,
    # continuous: a free goal 0.9 m behind a wall skipped as inside). Behind a long wall both
    # looks may fall in its shadow (fresh course 2044, continuous), so while a side is left
    # with a line of sight to the goal on the map, the robot looks from there first
    # (goal_check). 90 deg sent the robot round a 2 m box for 200 s before its verdict
    # (60 deg: 29 s; with the line-of-sight rule it looks from all four sides: 116 s).
    goal_views_apart: float = constrained(math.radians(60.0), unit="deg", min=0.0, max=180.0)
    # The map is drawn from the pose estimate, the goal is not: an obstacle verdict must hold
    # wherever within this many Estimate.position_std of the goal it may really lie on the map
    # (under an RTK-float fix beside a wall the estimate is 0.3-0.5 m off, and a free goal
    # 0.6 m from the wall lands 0.2 m from it; 0: the goal's place taken as exact).
    goal_position_spread: float = constrained(1.5, nonnegative=True)
    # Near a goal, a visit that would be skipped while that spread exceeds fix_wait_spread_m
    # (m; RTK fixed: 0.02, float: 0.3-0.5) holds still for up to fix_wait_s (s; 0: never;
    # and at most half the mission's stuck_time_s, which fails a robot held still) first,
    # once, for the position to settle or its error to move on (30-60 s correlated), then
    # plans afresh: beside a wall, no way to a goal the map puts 0.2 m from it is safe. Off by
    # default: no fresh course needed it, and on reported course 38 (continuous) the wait and
    # the slow plans around it still tripped the 40 s stuck window.
    fix_wait_s: float = constrained(0.0, nonnegative=True)
    fix_wait_spread_m: float = constrained(0.1, nonnegative=True)
    # ... and from at most this far (m; 0: never) a goal in the margin with no clear point near
    # it is driven to straight when the robot's footprint, grown by final_margin_m, sweeps no
    # obstacle point on the way (goal_check.straight_clear): a goal 0.6-1 m from a wall whose
    # base the classifier blurs into the 1 m margin (found on tuning course 1008, continuous).
    final_approach_m: float = constrained(2.0, nonnegative=True)
    final_margin_m: float = constrained(0.1, nonnegative=True)
    # From the escape_after-th plan without progress on, a not-reached plan heads for the tree
    # node nearest the goal among those at least escape_distance_m away: out of a pocket
    # (a wall between robot and goal hides the ground behind it, so the node nearest the goal
    # is where the robot already stands) toward the ends of what blocks the view.
    escape_after: int = constrained(2, min=1)
    # A local target more than this far off the heading is turned to in place (v = 0, |w| at
    # its limit): the controllers keep v >= v_min (0.1 m/s, thesis 5.2.3), which next to an
    # obstacle would drive the robot into it while it turns round. Not with heading.source
    # gnss, whose course estimate cannot see a turn on the spot.
    turn_in_place: float = constrained(math.radians(60.0), unit="deg", min=0.0, max=180.0)
    # ... and, from a start inside an obstacle's margin (nearer than rrt.robot_radius), a first
    # target more than this far off: the RRT checked the straight way out, and a wide arc
    # toward it swings the bumper into what is beside the robot.
    turn_in_place_escaping: float = constrained(math.radians(15.0), unit="deg", min=0.0, max=180.0)
    # ... and on a visit planned with the narrowed margin, every target more than this far off:
    # its paths pass 0.65 m from what is beside them, and an arc toward a target 60 deg off
    # swings the front corner off the straight segment the plan checked, into what it passes
    # (fresh course 3009, continuous: a parked car, 4 s after narrowing).
    turn_in_place_narrow: float = constrained(math.radians(15.0), unit="deg", min=0.0, max=180.0)
    # Before a turn on the spot, the footprint's sweep is checked against the map (the corner of
    # a Husky 0.54 m from a wall's end swings into it: fresh course 3000); a blocked turn is made
    # after the shortest clear straight shift back or forth, of up to turn_shift_max_m in 0.1 m
    # steps, that clears it, or with none clear the way with the most room (0.6 m left a Husky
    # beside a crate 1.3 cm short of a clear turn: fresh course 4033; husky_sim.navigation.turns).
    # Points within turn_margin_m of the footprint block it (rounded corners: a centre with the
    # narrowed margin's clearance turns clear). false: every turn made the short way, unchecked.
    turn_check: bool = constrained(True)
    turn_margin_m: float = constrained(0.05, nonnegative=True)
    turn_shift_max_m: float = constrained(1.0, nonnegative=True)
    escape_distance_m: float = constrained(3.0, positive=True)
    planning_time_s: float = constrained(1.0, nonnegative=True)  # stop_and_plan: clock advance
    replan_period_s: float = constrained(2.0, positive=True)  # continuous mode
    # Stop and plan: while a path is followed, every guard_period_s the path ahead is checked
    # on a fresh sweep, as continuous mode checks it (block_horizon_m, block_tolerance_m), and
    # the robot stops and plans again when it is blocked: a collision monitor. One look from
    # 4 m took a 0.16 m rock on rough ground for ground (tuning course 1011). 0: the paths are
    # driven blind to their ends, as in the thesis.
    guard_period_s: float = constrained(2.0, nonnegative=True)
    # ... each check classifies only the sweep's points within block_horizon_m +
    # rrt.robot_radius + this (m) of the robot: the CNN's context around what is checked.
    guard_context_m: float = constrained(3.0, nonnegative=True)
    # Continuous mode: a path being followed is blocked when an obstacle point comes this much
    # nearer to it than rrt.robot_radius (the plan kept them farther): tolerance for the few
    # centimetres a surface's points move from sweep to sweep.
    block_tolerance_m: float = constrained(0.1, nonnegative=True)
    # ... and only the path's next block_horizon_m count: farther on, the robot sees the
    # obstacles sparsely and from one side, and re-checks every replan_period_s as it nears them.
    block_horizon_m: float = constrained(3.0, positive=True)
    # Continuous mode: a robot not STALL_M (1 m) closer to its waypoint for this long follows
    # each clear plan to its end unrevised, as stop_and_plan (navigator.NavigatorPolicy._stuck);
    # a blocked one is planned again, as stop_and_plan's guard does.
    commit_after_s: float = constrained(30.0, positive=True)
    # Continuous mode keeps to the side of the line robot -> goal that its detour takes: a plan
    # passing on the other side is adopted only when it is side_switch_gain shorter to the goal
    # (local_paths.cost_to_goal) than the first of up to side_tries more plans on this side, or
    # than the path being followed when that is still clear. A fresh random tree at every
    # re-plan otherwise turns the robot between a west and an east detour. 0 tries: no
    # hysteresis.
    side_switch_gain: float = constrained(0.25, min=0.0, max=1.0)
    side_tries: int = constrained(3, min=0)
    # Cast the LiDAR only for the sweeps the navigator reads (and the recording logs): the
    # same sweeps at the same times, 10-20x fewer casts; false casts every sweep at its rate.
    lidar_on_demand: bool = constrained(True)
    # Obstacle points of the sweeps classified in the last blind_memory_s seconds that now lie
    # in the current sweep's blind zone (nearer than its nearest ground return in their sector)
    # join its obstacles: the LiDAR loses a 0.25 m rock under its lowest beam within about
    # 1.1 m, and a trunk within its 0.8 m minimum range. Elsewhere the current sweep decides.
    # 0: the current sweep only, as the thesis.
    blind_memory_s: float = constrained(30.0, nonnegative=True)
    # ... except those within this distance (m, xy) of the current sweep's own obstacle points:
    # where it sees an obstacle, it places it; the remembered copy lies where the pose estimate
    # of its sweep put it (0.3-0.6 m off beside a wall, under an RTK float fix and multipath).
    # 0: every remembered point in the blind zone.
    blind_memory_defer_m: float = constrained(0.0, nonnegative=True)
    # Only obstacle points within this distance (m, xy) of the robot are remembered: the place
    # of a point seen from afar is off by the heading error times its range (a wall seen from
    # 6-7 m under a 3 deg error came back 0.5 m nearer, onto a goal beside it: tuning course
    # 1008). 4 m and 6 m both kept those copies off the goal; 4 m let a robot circling a
    # walled-in waypoint forget the pen's far walls and come back closer, again and again.
    blind_memory_range_m: float = constrained(6.0, positive=True)
    # ... and only from the sweeps whose estimate's position_std differs from the current one's
    # by at most this (m; 0: from every sweep): a sweep placed under RTK float (0.2-0.35 m) is
    # off by the float error once the fix is back (0.02 m), and its copy of a crate 0.3 m
    # nearer put a free goal 0.68 m from it inside (fresh course 3019, stop and plan).
    blind_memory_std_gap_m: float = constrained(0.1, nonnegative=True)
