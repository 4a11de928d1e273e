"""The navigator (Fig 8.6) on small synthetic worlds: detour, unreachable goal, bad config."""

import json
from pathlib import Path

import pytest

import husky_sim
from husky_sim.cli import main


def write(tmp_path: Path, obstacles: str, waypoints: str, extra: str = "") -> Path:
    path = tmp_path / "scenario.yaml"
    path.write_text(
        "name: detour\nduration: 200\n"
        f"world: {{size: [30, 30], obstacles: [{obstacles}]}}\n"
        "start: {x: -6, y: 0, yaw: 0}\n"
        f"mission: {{route: {{waypoints_xy: {waypoints}}}, precision: 0.5, stuck_time_s: 30}}\n"
        "heading: {source: gnss}\n"
        "navigator: {classifier: ground_truth, path_spacing_m: 1.5, path_precision_m: 0.5}\n"
        f"{extra}"
    )
    return path


@pytest.mark.slow
def test_detour_around_a_wall_without_collision(tmp_path):
    wall = "{type: wall, pos: [0, 0], yaw: 90, size: [4, 0.3, 1.5]}"
    out = tmp_path / "out"
    assert main(["run", str(write(tmp_path, wall, "[[6, 0]]")), "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["success"] and metrics["collisions"] == 0
    assert metrics["waypoints_reached"] == 1 and metrics["plans"] >= 1
    assert sum(metrics["cases"].values()) == metrics["plans"]
    assert metrics["distance_m"] > 12.5  # longer than the 12 m straight line: it went around
    assert metrics["plan_time_mean_s"] > 0 and metrics["classify_time_mean_s"] > 0


@pytest.mark.slow
def test_goal_inside_an_obstacle_is_skipped(tmp_path):
    box = "{type: box, pos: [-2, 0], size: [2, 2, 1]}"
    out = tmp_path / "out"
    code = main(
        ["run", str(write(tmp_path, box, "[[-2, 0], [-2, 4]]")), "--out", str(out), "--no-record"]
    )
    metrics = json.loads((out / "metrics.json").read_text())
    assert code == 0 and metrics["collisions"] == 0
    assert metrics["waypoints_skipped"] == 1 and metrics["cases"]["unreachable"] >= 1


def test_navigator_needs_a_mission(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text("navigator: {mode: stop_and_plan}\n")
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "navigator: needs a mission" in capsys.readouterr().err


@pytest.mark.slow
def test_continuous_mode_keeps_a_clear_path_and_detours_without_collision(tmp_path):
    wall = "{type: wall, pos: [0, 0], yaw: 90, size: [4, 0.3, 1.5]}"
    out = tmp_path / "out"
    extra = "navigator: {mode: continuous, classifier: ground_truth, replan_period_s: 2.0}\n"
    scenario = (
        write(tmp_path, wall, "[[6, 0]]")
        .read_text()
        .replace(
            "navigator: {classifier: ground_truth, path_spacing_m: 1.5, path_precision_m: 0.5}\n",
            extra,
        )
    )
    (tmp_path / "continuous.yaml").write_text(scenario)
    assert main(["run", str(tmp_path / "continuous.yaml"), "--out", str(out), "--no-record"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["success"] and metrics["collisions"] == 0 and metrics["mode"] == "continuous"
    assert metrics["distance_m"] > 12.5
    # Every 2 s either a clear-path check of the kept path or a new plan: far fewer plans
    # than re-plan periods once a path reaches the goal.
    periods = metrics["sim_time_s"] / 2.0
    assert metrics["path_checks"] >= 3 and metrics["plans"] < 0.5 * periods
    assert metrics["path_checks"] + metrics["plans"] >= 0.8 * periods
    # lidar_on_demand: a sweep for each check or plan (and the first), not 10 per second.
    assert metrics["lidar_sweeps"] <= metrics["path_checks"] + metrics["plans"] + 2


def test_escape_path_heads_for_the_far_node_nearest_the_goal():
    from types import SimpleNamespace

    import numpy as np

    from husky_sim.navigation.local_paths import escape_path

    # A start tree along a wall (y = 0 side) and a second root (a goal tree) nearer the goal.
    nodes = np.array([[0, 0], [1, 0], [2, 0], [3.5, 0], [0.5, 0.5], [3.2, 2.9], [3.0, 3.0]])
    parents = np.array([-1, 0, 1, 2, 0, -1, 5])
    tree = SimpleNamespace(nodes=nodes.astype(float), parents=parents)
    goal = (3.0, 4.0)
    path = escape_path(tree, goal, 3.0, np.zeros((1, 2)))
    np.testing.assert_allclose(path, nodes[[0, 1, 2, 3]])  # not the goal tree's nodes
    fallback = np.array([[9.0, 9.0]])
    assert escape_path(tree, goal, 10.0, fallback) is fallback


def test_escape_path_moves_on_from_where_the_visit_already_looked():
    """Along a wide obstacle (y = 0 its face, the goal behind it): the far node nearest the
    goal is where the robot looked from before, so the node beyond the other end is taken; when
    every far node is near an earlier look, the nearest to the goal again."""
    from types import SimpleNamespace

    import numpy as np

    from husky_sim.navigation.local_paths import escape_path

    nodes = np.array([[0, 0], [1.5, 0], [3, 0], [4.5, 0], [6.5, 0], [-1.5, 0], [-3.5, 0]])
    parents = np.array([-1, 0, 1, 2, 3, 0, 5])
    tree = SimpleNamespace(nodes=nodes.astype(float), parents=parents)
    goal, fallback = (1.0, 5.0), np.zeros((1, 2))
    np.testing.assert_allclose(escape_path(tree, goal, 3.0, fallback), nodes[[0, 1, 2]])
    looked = np.array([[3.2, 0.1]])
    np.testing.assert_allclose(escape_path(tree, goal, 3.0, fallback, looked), nodes[[0, 5, 6]])
    everywhere = np.array([[3.2, 0.1], [-3.0, 0.0], [6.0, 0.0]])
    np.testing.assert_allclose(escape_path(tree, goal, 3.0, fallback, everywhere), nodes[[0, 1, 2]])


@pytest.mark.slow
def test_a_target_behind_the_robot_is_turned_to_on_the_spot(tmp_path):
    import numpy as np

    scenario = (
        write(tmp_path, "", "[[-10, 0]]")
        .read_text()
        .replace("heading: {source: gnss}", "heading: {source: fused}")
    )
    (tmp_path / "behind.yaml").write_text(scenario)
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "behind.yaml"), "--out", str(out), "--no-record"]) == 0
    track = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    assert track["x"].max() < -6.0 + 0.15  # v = 0 while it turns round, then straight back
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["distance_m"] < 4.0 + 0.5


def test_truncate_keeps_the_first_metres_of_a_path():
    import numpy as np

    from husky_sim.navigation.local_paths import truncate

    path = np.column_stack([np.arange(0.0, 10.5, 1.5), np.zeros(7)])  # vertices every 1.5 m
    np.testing.assert_allclose(truncate(path, 6.0)[:, 0], [0.0, 1.5, 3.0, 4.5, 6.0])
    np.testing.assert_allclose(truncate(path, 0.5)[:, 0], [0.0, 1.5])  # start + one kept


@pytest.mark.slow
def test_a_waypoint_walled_in_is_skipped_when_the_robot_gets_no_closer(tmp_path):
    """Continuous mode: the periodic plans around a walled-in waypoint are not attempts, so
    the stall timeout is what ends the circling; the next waypoint is then reached. (The skip
    comes at about 71 s, the robot 8-10 m from the next waypoint: 160 s leave room for that.)"""
    walls = ", ".join(
        f"{{type: wall, pos: [{x}, {y}], yaw: {yaw}, size: [7.3, 0.3, 1.5]}}"
        for x, y, yaw in ((5, 3.5, 0), (5, -3.5, 0), (1.5, 0, 90), (8.5, 0, 90))
    )
    text = (
        write(tmp_path, walls, "[[5, 0], [-6, 6]]")
        .read_text()
        .replace("duration: 200", "duration: 160")
        .replace(
            "navigator: {classifier: ground_truth,",
            "navigator: {mode: continuous, stall_timeout_s: 20, classifier: ground_truth,",
        )
    )
    (tmp_path / "walled.yaml").write_text(text)
    result = husky_sim.run(tmp_path / "walled.yaml")
    metrics = result.metrics
    assert metrics.success and metrics.collisions == 0
    assert metrics.waypoints_skipped == 1 and metrics.waypoints_reached == 1
    skips = [event for event in result.events if event.kind == "skip"]
    assert len(skips) == 1 and skips[0].data["waypoint"] == 1
    why = skips[0].data["why"]
    assert why.startswith("not 1 m closer in ")
    stalled_s = float(why.split(" closer in ")[1].split(" s")[0])
    assert 20.0 <= stalled_s < 25.0  # the first plan after the 20 s timeout
    assert skips[0].data["t"] == round(skips[0].t, 2)
    # metrics.json keeps the navigator's record and adds the ground truth's verdict on it.
    judged = dict(metrics.skips[0])
    assert judged.pop("truth") == "unreachable" and judged.pop("false") is False
    assert [judged] == [skips[0].data]
    states = [event.text for event in result.events if event.kind == "state"]
    assert f"navigator: plan skipped waypoint 1: {why}" in states


@pytest.mark.slow
def test_from_inside_a_margin_the_robot_turns_to_its_way_out_before_moving(tmp_path):
    """A crate 0.7 m ahead, the waypoint behind: it turns on the spot to within 15 deg of the
    way out (not 60 deg, then an arc that swings the bumper into the crate)."""
    import numpy as np

    crate = "{type: box, pos: [-4.3, 0], size: [2, 3, 1]}"  # face at x = -5.3, 0.7 m ahead
    scenario = (
        write(tmp_path, crate, "[[-12, 0]]")
        .read_text()
        .replace("heading: {source: gnss}", "heading: {source: fused}")
        .replace("start: {x: -6, y: 0, yaw: 0}", "start: {x: -6, y: 0, yaw: 0.3}")
    )
    (tmp_path / "margin.yaml").write_text(scenario)
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "margin.yaml"), "--out", str(out), "--no-record"]) == 0
    track = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    moving = np.flatnonzero(track["v_cmd"] > 0)[0]
    # When it first drives, it faces the way out (west, yaw pi) within 15 deg plus the turn
    # of one control period.
    heading_error = np.angle(np.exp(1j * (track["yaw"][moving] - np.pi)))
    assert abs(np.degrees(heading_error)) < 15 + 3
    assert np.all(track["v_cmd"][:moving] == 0) and moving > 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["success"] and metrics["collisions"] == 0
