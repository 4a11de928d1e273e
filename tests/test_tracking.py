"""Waypoint tracker and cross-track error geometry (thesis 5.2.3, eq. 5.10)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from husky_sim.control.controllers import ControllerConfig, make_controller
from husky_sim.control.kinematic import run_kinematic_tracking, step_unicycle
from husky_sim.control.tracking import (
    CrossTrackStatistics,
    WaypointTracker,
    cross_track_distance,
    cross_track_errors,
    point_segment_distance,
)
from husky_sim.errors import InputError
from husky_sim.types import Pose2D, Twist


def test_point_segment_distance_inside_beyond_and_degenerate() -> None:
    assert point_segment_distance((1.0, 2.0), (0.0, 0.0), (4.0, 0.0)) == pytest.approx(2.0)
    assert point_segment_distance((-3.0, 4.0), (0.0, 0.0), (4.0, 0.0)) == pytest.approx(5.0)
    assert point_segment_distance((7.0, -4.0), (0.0, 0.0), (4.0, 0.0)) == pytest.approx(5.0)
    assert point_segment_distance((1.0, 1.0), (2.0, 2.0), (2.0, 2.0)) == pytest.approx(math.sqrt(2))
    diagonal = point_segment_distance((0.0, 2.0), (0.0, 0.0), (2.0, 2.0))
    assert diagonal == pytest.approx(math.sqrt(2))


def test_cross_track_distance_is_perpendicular_short_of_the_start_and_clamped_past_the_end() -> (
    None
):
    start, end = (0.0, 0.0), (4.0, 0.0)
    assert cross_track_distance((2.0, -0.3), start, end) == pytest.approx(0.3)
    # 0.5 m short of the start on the track's line (just after reaching it within 0.5 m): on track.
    assert cross_track_distance((-0.5, 0.0), start, end) == pytest.approx(0.0)
    assert cross_track_distance((-0.5, 0.2), start, end) == pytest.approx(0.2)
    assert cross_track_distance((5.0, 0.0), start, end) == pytest.approx(1.0)  # overshoot counts
    assert cross_track_distance((1.0, 1.0), (2.0, 2.0), (2.0, 2.0)) == pytest.approx(math.sqrt(2))


def test_tracker_advances_within_precision_and_reports_the_index() -> None:
    tracker = WaypointTracker(np.array([[1.0, 0.0], [1.0, 1.0]]), start=(0.0, 0.0), precision=0.1)
    assert (tracker.target_index, tracker.target, tracker.segment_start) == (
        0,
        (1.0, 0.0),
        (0.0, 0.0),
    )
    assert tracker.update(0.85, 0.0) == 0
    assert tracker.cross_track_error(0.5, 0.3) == pytest.approx(0.3)
    assert tracker.update(0.91, 0.0) == 1
    assert (tracker.target_index, tracker.segment_start) == (1, (1.0, 0.0))
    # Now the segment is (1, 0)-(1, 1): the robot 0.2 m east of it.
    assert tracker.cross_track_error(1.2, 0.5) == pytest.approx(0.2)
    assert tracker.update(1.0, 0.95) == 1
    assert tracker.finished and tracker.target is None
    assert tracker.cross_track_error(1.0, 2.0) == pytest.approx(1.0)  # last segment when finished


def test_tracker_skips_every_waypoint_already_within_precision() -> None:
    tracker = WaypointTracker(np.array([[0.0, 0.0], [0.05, 0.0], [3.0, 0.0]]), start=(0.0, 0.0))
    assert tracker.update(0.0, 0.0) == 2
    assert tracker.target_index == 2


def test_advance_when_passed_counts_a_missed_waypoint() -> None:
    points = np.array([[2.0, 0.0], [2.0, 2.0]])
    strict = WaypointTracker(points, start=(0.0, 0.0), precision=0.1)
    passing = WaypointTracker(points, start=(0.0, 0.0), precision=0.1, advance_when_passed=True)
    for tracker in (strict, passing):
        tracker.update(1.9, 0.5)  # short of the target's perpendicular: nobody advances
    assert strict.target_index == 0 and passing.target_index == 0
    for tracker in (strict, passing):
        tracker.update(2.05, 0.5)  # beyond it, 0.5 m to the side
    assert strict.target_index == 0 and passing.target_index == 1


def test_statistics_mean_and_max() -> None:
    statistics = CrossTrackStatistics()
    assert statistics.mean == 0.0
    for value in (0.1, 0.3, 0.2):
        statistics.add(value)
    assert (statistics.count, statistics.mean, statistics.maximum) == (3, pytest.approx(0.2), 0.3)


def test_tracker_rejects_bad_waypoints() -> None:
    with pytest.raises(InputError, match="waypoints: expected an"):
        WaypointTracker(np.zeros((0, 2)), start=(0.0, 0.0))
    with pytest.raises(InputError, match="NaN"):
        WaypointTracker(np.array([[0.0, math.nan]]), start=(0.0, 0.0))
    with pytest.raises(InputError, match="precision: expected a positive number, got 0"):
        WaypointTracker(np.array([[1.0, 0.0]]), start=(0.0, 0.0), precision=0)


def test_logged_cross_track_errors_match_the_live_tracker() -> None:
    targets = np.array([[3.0, 0.0], [3.0, 3.0], [0.0, 3.0]])
    run = run_kinematic_tracking(
        targets, Pose2D(0.0, 0.0, 0.0), make_controller(ControllerConfig())
    )
    assert run.completed and run.waypoints_reached == 3
    recomputed = cross_track_errors(run.x, run.y, run.target_index, targets)
    np.testing.assert_allclose(recomputed, run.cross_track_error, atol=1e-12)
    assert run.xte_mean == pytest.approx(float(np.mean(run.cross_track_error)))
    assert 0.0 < run.xte_mean < run.xte_max < 1.0


def test_unicycle_step_is_exact_for_a_constant_twist() -> None:
    pose = Pose2D(0.0, 0.0, 0.0)
    for _ in range(10):
        pose = step_unicycle(pose, Twist(0.5 * math.pi, 0.5 * math.pi), 0.1)
    # A quarter circle of radius 1 m, counter-clockwise, in 1 s.
    assert (pose.x, pose.y, pose.yaw) == pytest.approx((1.0, 1.0, math.pi / 2))
    straight = step_unicycle(Pose2D(1.0, 1.0, math.pi / 2), Twist(0.3, 0.0), 0.1)
    assert (straight.x, straight.y) == pytest.approx((1.0, 1.03))
