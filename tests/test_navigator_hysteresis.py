"""Continuous mode's hysteresis: the side of a detour is kept, a clear path is kept, and what
decides them (which side a path takes, its cost to the goal, the checked stretch of a path)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_navigator_policy import SyntheticWorld, context, drive, min_distance, navigator, wall

from husky_sim.navigation.local_paths import cost_to_goal, cut_at, path_side
from husky_sim.types import Pose2D


def test_a_path_takes_the_side_of_its_farthest_point_from_the_line_to_the_goal() -> None:
    start, goal = (0.0, 0.0), (10.0, 0.0)
    left = np.array([[0.0, 0.0], [5.0, 2.0], [10.0, 0.0]])
    assert path_side(left, start, goal, 0.5) == 1
    assert path_side(left * [1.0, -1.0], start, goal, 0.5) == -1
    # A wiggle of 0.3 m either way is no side; the larger excursion decides.
    straight = np.array([[0.0, 0.0], [3.0, 0.3], [6.0, -0.3], [10.0, 0.0]])
    assert path_side(straight, start, goal, 0.5) == 0
    mostly_right = np.array([[0.0, 0.0], [3.0, 0.8], [6.0, -1.5], [10.0, 0.0]])
    assert path_side(mostly_right, start, goal, 0.5) == -1
    assert path_side(left, start, start, 0.5) == 0  # no line to be on a side of


def test_the_cost_to_the_goal_is_the_path_and_the_straight_line_on() -> None:
    path = np.array([[0.0, 0.0], [3.0, 4.0], [6.0, 4.0]])  # 5 m + 3 m
    assert cost_to_goal(path, (6.0, 4.0)) == pytest.approx(8.0)
    assert cost_to_goal(path, (6.0, 8.0)) == pytest.approx(12.0)


def test_cut_at_ends_a_path_exactly_at_a_length() -> None:
    path = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 3.0]])
    np.testing.assert_allclose(cut_at(path, 1.0), [[0.0, 0.0], [1.0, 0.0]])
    np.testing.assert_allclose(cut_at(path, 3.5), [[0.0, 0.0], [2.0, 0.0], [2.0, 1.5]])
    assert cut_at(path, 9.0) is path


def _around_a_wall(side_tries: int, seed: int):
    """Continuous mode from the origin to (12, 0) past an 8 m wall across the way at x = 6
    (never committing to its plans as a stuck robot does: the side alone is tested)."""
    barrier = wall((6.0, -4.0), (6.0, 4.0))
    settings = {"mode": "continuous", "side_tries": side_tries, "commit_after_s": 1000.0}
    ctx = context([(12.0, 0.0)], navigator=settings)
    ctx = dataclasses.replace(ctx, scenario=dataclasses.replace(ctx.scenario, seed=seed))
    policy = navigator(ctx)
    run = drive(policy, SyntheticWorld(barrier), Pose2D(0.0, 0.0, 0.0), 150.0)
    lateral = run.track()[:, 1]
    sides = np.sign(lateral[np.abs(lateral) > 0.5])
    return policy, run, int(np.sum(sides[1:] != sides[:-1])), min_distance(run.track(), barrier)


def test_continuous_mode_keeps_to_the_side_its_detour_takes() -> None:
    """Without the hysteresis every re-plan is a fresh random tree. Over seeds 1-10 the robot
    took the other side of the wall 9 times in all (up to 3 on one seed) and was through in
    769 s; with it, once (seed 8), in 733 s. (A single seed no longer shows it alone: driven at
    the speed of the path left, most detours are done before a fresh tree turns them round.)"""
    switches, seconds, plans = {0: 0, 3: 0}, {0: 0.0, 3: 0.0}, 0
    for seed in range(1, 11):
        for tries in (0, 3):
            policy, run, crossings, clearance = _around_a_wall(tries, seed)
            assert run.done and not policy.skips
            switches[tries] += policy.side_switches
            seconds[tries] += run.times[-1]
            if tries:
                plans += policy.side_plans
                assert crossings <= 1 and clearance > 0.6
                # metrics.json carries both counters.
                outcome = policy.outcome()
                assert outcome["side_plans"] == policy.side_plans
                assert outcome["side_switches"] == policy.side_switches
    assert switches[0] >= 6 and switches[3] <= 2 and plans >= 1
    assert seconds[3] < seconds[0]


def test_a_stuck_continuous_robot_commits_to_its_plans() -> None:
    """A goal walled in on all sides: the robot gets no closer. Once commit_after_s has passed
    without coming 1 m closer it stops revising its clear paths every replan_period_s (it
    follows each to its end, as stop_and_plan does) until the stall timeout skips; it still
    checks each on the fresh sweep, as stop_and_plan's guard does (none is blocked here)."""
    corners = [(3.0, -3.5), (10.0, -3.5), (10.0, 3.5), (3.0, 3.5), (3.0, -3.5)]
    walls = np.vstack([wall(a, b) for a, b in zip(corners[:-1], corners[1:], strict=True)])
    checks, plans = {}, {}
    for commit_after_s in (1000.0, 4.0):
        settings = {"mode": "continuous", "commit_after_s": commit_after_s, "max_attempts": 100}
        policy = navigator(context([(6.5, 0.0)], navigator=settings))
        run = drive(policy, SyntheticWorld(walls), Pose2D(0.0, 0.0, 0.0), 30.0)
        checks[commit_after_s], plans[commit_after_s] = policy.checks, len(policy.plans)
        assert not policy.skips and min_distance(run.track(), walls) > 0.8
        assert policy.blocked == 0
    assert min(checks.values()) >= 8  # a check every replan_period_s, committed or not
    assert plans[4.0] <= 2 * plans[1000.0] // 3  # 7 against 12: fewer revisions
