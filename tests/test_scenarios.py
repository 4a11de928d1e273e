"""The project's scenario tests, written through its own pytest plugin (husky_sim.testing).

Each drives the simulator headless through the `husky_run` fixture (outputs in tmp_path; keep
them with `--husky-keep`, record run.rrd with `--husky-record`); `-m "not husky_scenario"`
leaves them out.
"""

from __future__ import annotations

import pytest

from husky_sim.testing import (
    assert_no_collision,
    assert_reached,
    assert_success,
    assert_within,
    assert_xte,
)

# The cross-track error the Lyapunov controller keeps on five_waypoints with the RTK heading
# (seed 0 measures a mean of 0.070 m and a maximum of 0.211 m).
FIVE_WAYPOINTS_XTE_MEAN_M = 0.10
FIVE_WAYPOINTS_XTE_MAX_M = 0.30
# A short leg of the obstacle course from its start (18, 0), facing north: two waypoints on
# the first leg of the loop, clear of the obstacles (the whole loop takes minutes).
OBSTACLE_LEG = [[17.5, 3.0], [16.79, 4.5]]


@pytest.mark.husky_scenario
def test_five_waypoints_are_reached_within_the_cross_track_tolerance(husky_run):
    result = husky_run("five_waypoints", seed=0)
    assert_reached(result)
    assert_no_collision(result)
    assert_xte(result, mean_below=FIVE_WAYPOINTS_XTE_MEAN_M, max_below=FIVE_WAYPOINTS_XTE_MAX_M)
    assert result.metrics.waypoints_reached == 5 and result.metrics.waypoints_skipped == 0
    last = result.trajectory[-1]
    assert (last["x"], last["y"]) == pytest.approx((6.0, 8.0), abs=0.3)  # precision 0.3 m
    assert (result.out_dir / "metrics.json").exists()
    assert not (result.out_dir / "run.rrd").exists()  # recorded only with --husky-record


@pytest.mark.husky_scenario
def test_the_open_field_schedule_completes_without_collision(husky_run):
    result = husky_run("open_field", seed=0)
    assert_success(result)
    assert_no_collision(result)
    assert result.metrics.reason == "schedule complete"
    assert result.metrics.sim_time_s == pytest.approx(40.0)
    # 10 s straight at 0.5 m/s, 10 s turning in place, 20 s on a 1 m circle at 0.3 m/s.
    assert result.metrics.distance_m == pytest.approx(5.0 + 6.0, abs=0.6)


@pytest.mark.husky_scenario
def test_a_short_obstacle_course_leg_is_planned_and_driven(husky_run):
    result = husky_run(
        "obstacle_navigation", seed=0, duration=40, mission__route__waypoints_xy=OBSTACLE_LEG
    )
    assert_reached(result, waypoints=2)
    assert_no_collision(result)
    assert_within(result, seconds=40)
    assert result.metrics.plans >= 1 and result.metrics.skips == ()
    assert_xte(result, max_below=0.3)
