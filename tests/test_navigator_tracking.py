"""How the navigator drives its local paths: at the speed of the path left, not of the next
tracked point (track_distance_m), and with any of the controllers."""

import numpy as np
import pytest
from test_navigator_policy import LabelClassifier, SyntheticWorld, context, drive
from test_outcomes import scenario

import husky_sim
from husky_sim.navigation.navigator import NavigatorPolicy
from husky_sim.types import Pose2D


def _open_drive(**navigator):
    policy = NavigatorPolicy(LabelClassifier())
    policy.reset(context([(12.0, 0.0)], navigator={"mode": "continuous", **navigator}))
    run = drive(policy, SyntheticWorld(np.zeros((0, 3))), Pose2D(0.0, 0.0, 0.0), 120.0)
    assert run.done and policy.outcome()["waypoints_reached"] == 1
    speeds = np.array([twist.v for twist in run.twists])
    return run.times[-1], speeds[speeds > 0.0]


def test_the_robot_drives_open_ground_at_top_speed_and_slows_for_the_goal_only():
    seconds, speeds = _open_drive()
    # 12 m at 0.3 m/s is 40 s; the last 1.75 m slow down toward the goal.
    assert seconds < 52.0
    assert np.mean(speeds >= 0.29) > 0.75
    aimed_at_points, slow = _open_drive(track_distance_m=0.0)
    # Aimed at each tracked point itself (the thesis), v = kd d falls toward v_min before each.
    assert aimed_at_points > seconds + 15.0
    assert np.mean(slow >= 0.29) < 0.2


def test_a_pure_pursuit_navigator_follows_its_local_path_round_an_obstacle():
    box = {"type": "box", "pos": [0.0, 0.0], "size": [2.0, 2.0, 1.0]}
    mapping = dict(scenario([[6.0, 0.0]], [box]), duration=150)
    mapping["controller"] = {"type": "pure_pursuit"}
    metrics = husky_sim.run(mapping).metrics
    assert metrics.success and metrics.collisions == 0 and metrics.waypoints_reached == 1
    # Pursuing the route instead (straight through the box), it had come within 0.27 m of the
    # box, steered off by turns on the spot to its local targets, in 110 s against 45 s.
    assert metrics.min_clearance_m > 0.6 and metrics.sim_time_s < 70.0


def test_a_path_shorter_than_twice_the_path_precision_is_driven_half_way():
    """Reached within the full path_precision_m (0.35 m), a 0.45 m approach path was over
    after 0.1 m, and five such plans in 1.3 s made a "no progress" skip 0.8 m from a goal
    beside a wall (fresh course 3033, continuous)."""
    policy = NavigatorPolicy(LabelClassifier())
    policy.reset(context([(0.6, 0.0)], navigator={"mode": "continuous"}, precision=0.3))
    drive(policy, SyntheticWorld(np.zeros((0, 3))), Pose2D(0.0, 0.0, 0.0), 1.0)
    length = float(np.sum(np.hypot(*np.diff(policy.plans[0].path, axis=0).T)))
    assert 0.55 < length < 0.7
    assert policy.local.precision == pytest.approx(0.5 * length)
    long = NavigatorPolicy(LabelClassifier())
    long.reset(context([(6.0, 0.0)], navigator={"mode": "continuous"}))
    drive(long, SyntheticWorld(np.zeros((0, 3))), Pose2D(0.0, 0.0, 0.0), 1.0)
    assert long.local.precision == pytest.approx(0.35)  # path_precision_m
