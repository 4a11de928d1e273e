"""Honest outcomes: skips judged on the ground truth, success, reason and benchmark figures."""

from __future__ import annotations

import math

import numpy as np
import pytest

from husky_sim.outcomes import INSIDE, REACHABLE, UNREACHABLE, Footprint, judge, position_at
from husky_sim.results import trajectory_array
from husky_sim.sim.occupancy import Occupancy

HUSKY = Footprint(back=-0.495, front=0.495, right=-0.335, left=0.335)


def grid(boxes: list[tuple[float, float, float, float]], half: float = 10.0) -> Occupancy:
    """A 2 half x 2 half m world at 0.1 m with these (xmin, ymin, xmax, ymax) boxes occupied."""
    resolution = 0.1
    cells = int(round(2 * half / resolution))
    centres = -half + (np.arange(cells) + 0.5) * resolution
    x, y = np.meshgrid(centres, centres)
    occupied = np.zeros((cells, cells), dtype=bool)
    for xmin, ymin, xmax, ymax in boxes:
        occupied |= (x >= xmin) & (x <= xmax) & (y >= ymin) & (y <= ymax)
    return Occupancy(occupied, (-half, -half), resolution, (half, half))


def straight(points: list[tuple[float, float]], speed: float = 0.5, period: float = 0.1):
    """A trajectory array along the polyline at `speed` (rows t, x, y, yaw; others NaN)."""
    rows, t = [], 0.0
    for (ax, ay), (bx, by) in zip(points[:-1], points[1:], strict=True):
        length = math.hypot(bx - ax, by - ay)
        yaw = math.atan2(by - ay, bx - ax)
        for fraction in np.arange(0.0, 1.0, speed * period / length):
            rows.append((t, ax + fraction * (bx - ax), ay + fraction * (by - ay), yaw))
            t += period
    from husky_sim.recording.outputs import TRAJECTORY_COLUMNS

    table = []
    for t, x, y, yaw in rows:
        row = [None] * len(TRAJECTORY_COLUMNS)
        for name, value in (("t", t), ("x", x), ("y", y), ("yaw", yaw)):
            row[TRAJECTORY_COLUMNS.index(name)] = value
        table.append(tuple(row))
    return trajectory_array(table)


def run_judge(occupancy, waypoints, track, skips, **overrides):
    settings = dict(
        finished=True,
        success=True,
        reason="all waypoints reached",
        reached=len(waypoints) - len(skips),
        distance_m=float(np.sum(np.hypot(np.diff(track["x"]), np.diff(track["y"])))),
        precision_m=0.5,
        top_speed=1.0,
        footprint=HUSKY,
        mission_time_s=float(track["t"][-1]),
    )
    settings.update(overrides)
    return judge(occupancy, np.array(waypoints), (-8.0, 0.0), track, skips, **settings)


def test_a_run_without_skips_keeps_its_verdict_and_gets_the_benchmark_figures():
    occupancy = grid([(-1.0, 2.0, 1.0, 4.0)])  # a box 2 m beside the way
    track = straight([(-8.0, 0.0), (8.0, 0.0)])
    result = run_judge(occupancy, [(0.0, 0.0), (8.0, 0.0)], track, [])
    assert result.success and result.reason == "all waypoints reached"
    assert result.false_skips == 0 and result.skips == ()
    assert result.shortest_path_m == pytest.approx(15.5, abs=0.2)  # to within 0.5 m of (8, 0)
    assert result.path_length_ratio == pytest.approx(16.0 / 15.5, abs=0.02)
    assert result.time_ratio == pytest.approx(32.0 / 15.5, rel=0.02)  # 0.5 m/s against 1 m/s
    # The robot's left side (0.335 m) passes 2 m from the box: 1.665 m, to half a cell.
    assert result.min_clearance_m == pytest.approx(1.665, abs=0.06)


def test_a_skip_of_a_goal_inside_an_obstacle_is_honest_and_the_run_succeeds():
    occupancy = grid([(-1.0, -1.0, 1.0, 1.0)])
    track = straight([(-8.0, 0.0), (-2.0, 0.0), (-2.0, 5.0), (8.0, 5.0)])
    skips = [{"waypoint": 1, "t": 12.0, "why": "goal inside an obstacle"}]
    result = run_judge(occupancy, [(0.0, 0.0), (8.0, 5.0)], track, skips)
    assert result.skips[0]["truth"] == INSIDE and result.skips[0]["false"] is False
    assert result.skips[0]["why"] == "goal inside an obstacle"  # the navigator's words kept
    assert result.success and result.false_skips == 0
    assert result.reason.startswith("all reachable waypoints reached: 1 of 2 waypoints reached")
    assert "waypoint 1: inside obstacle" in result.reason
    # The shortest route leaves the unreachable waypoint out: straight to (8, 5).
    assert result.shortest_path_m == pytest.approx(math.hypot(16.0, 5.0) - 0.5, abs=0.25)


def test_a_skip_of_a_free_reachable_goal_is_a_false_skip_and_fails_the_run():
    occupancy = grid([(-1.0, -3.0, -0.6, 3.0)])  # a wall, with ways round it
    track = straight([(-8.0, 0.0), (-2.0, 0.0), (-2.0, 6.0), (8.0, 6.0)])
    skips = [{"waypoint": 1, "t": 12.0, "why": "not 1 m closer in 120 s"}]
    result = run_judge(occupancy, [(2.0, 0.0), (8.0, 6.0)], track, skips)
    assert result.skips[0]["truth"] == REACHABLE and result.skips[0]["false"] is True
    assert not result.success and result.false_skips == 1
    assert result.reason.startswith("1 of 2 waypoints reached, 1 skipped, 1 false skip")
    assert "waypoint 1: FALSE SKIP, reachable (not 1 m closer in 120 s)" in result.reason


def test_a_goal_walled_in_is_truly_unreachable():
    pen = [
        (1.0, -2.0, 5.0, -1.7),
        (1.0, 1.7, 5.0, 2.0),
        (1.0, -2.0, 1.3, 2.0),
        (4.7, -2.0, 5.0, 2.0),
    ]
    occupancy = grid(pen)
    track = straight([(-8.0, 0.0), (-1.0, 0.0), (-1.0, -6.0)])
    skips = [{"waypoint": 1, "t": 14.0, "why": "no progress after 6 plans"}]
    result = run_judge(occupancy, [(3.0, 0.0), (-1.0, -6.0)], track, skips)
    assert result.skips[0]["truth"] == UNREACHABLE and result.success
    assert result.false_skips == 0


def test_a_failed_run_keeps_its_reason_first_and_says_what_was_done():
    occupancy = grid([(-1.0, -3.0, -0.6, 3.0)])
    track = straight([(-8.0, 0.0), (-1.2, 0.0)])
    skips = [{"waypoint": 1, "t": 5.0, "why": "no tree node nearer the goal than the robot"}]
    result = run_judge(
        occupancy,
        [(2.0, 0.0), (8.0, 6.0), (8.0, -6.0)],
        track,
        skips,
        finished=False,
        success=False,
        reason="collision with wall (obstacle_001_wall)",
        reached=0,
    )
    assert not result.success
    assert result.reason.startswith("collision with wall (obstacle_001_wall); 0 of 3 waypoints")
    assert result.false_skips == 1
    assert result.path_length_ratio is None and result.shortest_path_m is None  # not finished
    assert result.min_clearance_m == pytest.approx(0.0, abs=0.06)  # it touched the wall


def test_position_at_reads_the_last_row_before_the_time():
    track = straight([(0.0, 0.0), (10.0, 0.0)], speed=1.0, period=1.0)
    assert position_at(track, 3.5, (9.0, 9.0)) == pytest.approx((3.0, 0.0))
    assert position_at(track, -1.0, (9.0, 9.0)) == (9.0, 9.0)
    assert position_at(track[:0], 3.0, (9.0, 9.0)) == (9.0, 9.0)


# --- the whole stack: a navigator run judged by the runner --------------------------------
def scenario(waypoints, obstacles, **navigator) -> dict:
    return {
        "name": "judged",
        "duration": 120,
        "world": {"size": [24, 24], "obstacles": obstacles},
        "start": {"x": -6.0, "y": 0.0, "yaw": 0},
        "mission": {"route": {"waypoints_xy": waypoints}, "precision": 0.5},
        "navigator": {"classifier": "ground_truth", **navigator},
    }


def test_a_navigator_run_that_skips_an_occupied_goal_succeeds_with_the_truth_said(tmp_path):
    import husky_sim

    box = {"type": "box", "pos": [0.0, 0.0], "size": [2.0, 2.0, 1.0]}
    # 260 s: the goal's unseen ground is judged only once no side is left that it could be
    # seen from: the robot looks from all four sides of the box, and the skip comes at 116 s
    # (74 s with two looks, 26 s with one).
    mapping = dict(scenario([[0.0, 0.0], [-6.0, 5.0]], [box]), duration=260)
    result = husky_sim.run(mapping, out=tmp_path)
    metrics = result.metrics
    assert [skip["truth"] for skip in metrics.skips] == [INSIDE]
    assert metrics.success and metrics.false_skips == 0 and metrics.collisions == 0
    assert metrics.reason.startswith("all reachable waypoints reached: 1 of 2 waypoints reached")
    # The driven distance counts the approach to the skipped goal and the looks from its
    # other sides: 30 m against 4.6 m.
    assert 1.0 <= metrics.path_length_ratio < 8.0 and metrics.time_ratio >= 1.0
    assert 0.3 < metrics.min_clearance_m < 5.0
    import json

    written = json.loads((tmp_path / "metrics.json").read_text())
    assert written["false_skips"] == 0 and written["skips"][0]["truth"] == INSIDE


def test_a_navigator_that_gives_up_on_a_free_goal_fails_with_a_false_skip():
    import husky_sim

    wall = {"type": "wall", "pos": [-2.0, 0.0], "yaw": 90, "size": [6.0, 0.3, 1.5]}
    # A 4 s stall limit: the goal behind the wall is given up long before the way round.
    # (narrow_robot_radius_m 0: no second, narrowed try either).
    gives_up = {"stall_timeout_s": 4.0, "max_attempts": 1, "narrow_robot_radius_m": 0.0}
    result = husky_sim.run(scenario([[2.0, 0.0]], [wall], **gives_up))
    metrics = result.metrics
    assert metrics.waypoints_skipped == 1 and metrics.false_skips == 1
    assert not metrics.success and not result.success
    assert "FALSE SKIP, reachable" in metrics.reason


def test_the_cli_exit_code_follows_the_judged_success(tmp_path):
    import yaml

    from husky_sim.cli import main

    wall = {"type": "wall", "pos": [-2.0, 0.0], "yaw": 90, "size": [6.0, 0.3, 1.5]}
    path = tmp_path / "false_skip.yaml"
    gives_up = {"stall_timeout_s": 4.0, "narrow_robot_radius_m": 0.0}
    path.write_text(yaml.safe_dump(scenario([[2.0, 0.0]], [wall], **gives_up)))
    assert main(["run", str(path), "--out", str(tmp_path / "run")]) == 1
