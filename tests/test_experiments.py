"""Experiments from the CLI: the controllers table, the route variants, the physics runner."""

import json
import math

import numpy as np
import pytest

from husky_sim.cli import main
from husky_sim.control.controllers import ControllerConfig
from husky_sim.experiments.physics import physics_runner
from husky_sim.experiments.route import SCENARIO, _variants
from husky_sim.scenario import load_scenario


def test_controllers_experiment_kinematic_from_the_cli(tmp_path, capsys):
    out = tmp_path / "controllers"
    assert main(["experiment", "controllers", "--modes", "kinematic", "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["checks"]["kinematic"]["lyapunov_beats_pd_everywhere"]
    assert (out / "table.md").read_text().count("\n") >= 11
    assert "lyapunov" in capsys.readouterr().out


def test_unknown_experiment_and_mode_exit_2(tmp_path):
    with pytest.raises(SystemExit) as error:
        main(["experiment", "gazebo"])
    assert error.value.code == 2
    assert main(["experiment", "controllers", "--modes", "dynamic", "--out", str(tmp_path)]) == 2


def test_physics_runner_follows_a_short_path():
    path = np.array([[0.0, 0.0], [2.0, 0.0], [4.0, 0.5], [6.0, 1.5]])
    log = physics_runner(
        path,
        ControllerConfig(type="lyapunov"),
        reach_precision=0.2,
        advance_when_passed=False,
        time_limit=60.0,
    )
    assert log["completed"]
    assert log["target_index"][0] == 1 and log["target_index"][-1] == 3
    assert math.hypot(log["x"][-1] - 6.0, log["y"][-1] - 1.5) < 0.3
    assert np.all((log["v"] >= 0.0) & (log["v"] <= 0.3 + 1e-9))
    assert np.all(np.abs(log["w"]) <= 0.35 + 1e-9)


def test_route_variants_reverse_recover_and_heading_sources():
    base = load_scenario(SCENARIO)
    variants = _variants(base)
    assert base.mission.route.sampling_distance == pytest.approx(1.2)
    assert base.mission.precision == pytest.approx(0.5)
    assert variants["follow_reverse"].mission.route.follow_reverse
    assert variants["recover_route"].mission.route.recover_route
    assert {v.heading.source for v in variants.values()} == {"gnss", "fused", "imu"}


@pytest.mark.slow
def test_obstacles_experiment_on_a_small_course_over_jittered_seeds(tmp_path, capsys):
    scenario = tmp_path / "course.yaml"
    scenario.write_text(
        "name: small_course\nduration: 200\n"
        "world: {size: [30, 30], obstacles: [{type: wall, pos: [0, 0], yaw: 90, "
        "size: [4, 0.3, 1.5]}]}\n"
        "start: {x: -6, y: 0, yaw: 0}\n"
        "mission: {route: {waypoints_xy: [[6, 0]]}, precision: 0.5, stuck_time_s: 30}\n"
        "heading: {source: gnss}\n"
        "navigator: {classifier: ground_truth}\n"
    )
    out = tmp_path / "obstacles"
    argv = ["experiment", "obstacles", "--scenario", str(scenario), "--out", str(out)]
    assert main([*argv, "--modes", "continuous", "--seeds", "2"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["success_rate"] == {"continuous": 1.0} and len(metrics["rows"]) == 2
    assert all(row["collisions"] == 0 and row["waypoints"] == "1/1" for row in metrics["rows"])
    first, second = metrics["rows"]
    assert first["time_s"] != second["time_s"]  # seed 1: other noise, the wall jittered
    for name in ("table.md", "table.csv", "continuous_loop.png", "continuous_rrt_tree.png"):
        assert (out / name).is_file(), name
    assert "success rate, continuous: 100 % of 2 seed(s)" in capsys.readouterr().out
    assert main([*argv, "--modes", "teleport"]) == 2
    assert main([*argv[:2], "--scenario", str(tmp_path / "missing.yaml")]) == 2
