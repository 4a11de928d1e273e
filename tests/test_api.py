"""husky_sim.run: scenarios from dicts, names and paths; overrides; a user's own policy."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import husky_sim
from husky_sim.errors import InputError
from husky_sim.overrides import apply_overrides
from husky_sim.policy import Action, BasePolicy, Observation
from husky_sim.recording.outputs import TRAJECTORY_COLUMNS
from husky_sim.results import RunMetrics
from husky_sim.types import Twist, wrap_angle

STRAIGHT = {
    "name": "straight",
    "duration": 3.0,
    "world": {"size": [20, 20]},
    "sensors": {"lidar": {"enabled": False}},
    "commands": [[0.0, 0.5, 0.0]],
}


def test_an_open_loop_run_from_a_dict_returns_metrics_and_a_trajectory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = husky_sim.run(STRAIGHT)
    metrics = result.metrics
    assert result.success and metrics.reason == "schedule complete"
    assert metrics.scenario == "straight" and metrics.seed == 0
    assert metrics.sim_time_s == pytest.approx(3.0)
    assert metrics.distance_m == pytest.approx(1.45, abs=0.05)  # 3 s at 0.5 m/s less the ramp
    assert metrics.collisions == 0 and metrics.xte_mean_m is None
    trajectory = result.trajectory
    assert trajectory.dtype.names == TRAJECTORY_COLUMNS
    assert len(trajectory) == 31  # 30 ticks and the state at the end
    np.testing.assert_allclose(trajectory["t"], np.arange(31) * 0.1, atol=1e-9)
    assert np.all(trajectory["v_cmd"] == 0.5) and np.all(trajectory["target_index"] == -1)
    assert trajectory["x"][-1] == pytest.approx(metrics.distance_m, abs=0.01)
    assert np.all(np.isnan(trajectory["xte"]))
    assert result.out_dir is None and list(tmp_path.iterdir()) == []  # nothing written


def test_a_run_to_out_writes_metrics_with_every_field(tmp_path):
    result = husky_sim.run(STRAIGHT, seed=4, out=tmp_path / "out")
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert list(metrics) == sorted(RunMetrics.field_names())
    assert metrics["seed"] == 4 and metrics["success"] is True
    assert metrics["distance_m"] == round(result.metrics.distance_m, 6)
    assert metrics["collision_classes"] == [] and metrics["xte_mean_m"] is None
    lines = (tmp_path / "out" / "trajectory.csv").read_text().splitlines()
    assert lines[0] == ",".join(TRAJECTORY_COLUMNS) and len(lines) == 32
    assert not (tmp_path / "out" / "run.rrd").exists()
    assert result.metrics["distance_m"] == result.metrics.distance_m  # read as a mapping too


def test_set_overrides_a_built_in_scenario_by_dotted_key():
    result = husky_sim.run(
        "open_field",
        set={"duration": 2, "commands": [[0, 0.3, 0]], "sensors.lidar.enabled": False},
    )
    assert result.metrics.sim_time_s == pytest.approx(2.0)
    assert result.trajectory["v_cmd"][0] == pytest.approx(0.3)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"navigator.mood": "calm"}, "navigator.mood: unknown key"),
        ({"duration": "long"}, "duration: expected a positive number, got 'long'"),
        ({"world.scatter[0].count": -5}, "world.scatter[0].count: expected a non-negative"),
        ({"world.scatter[9].count": 5}, "world.scatter[9].count: no item [9]"),
        ({"mission..precision": 1}, "'mission..precision': expected a dotted key"),
    ],
)
def test_a_bad_override_raises_an_input_error_naming_the_key(overrides, message):
    with pytest.raises(InputError) as error:
        husky_sim.run("obstacle_navigation", set=overrides)
    assert message in str(error.value)


def test_apply_overrides_creates_sections_indexes_lists_and_copies():
    mapping = {"world": {"scatter": [{"type": "tree", "count": 3}]}, "duration": 10}
    changed = apply_overrides(
        mapping,
        {"world.scatter[0].count": 5, "navigator.mode": "continuous", "start.yaw": 90},
    )
    assert changed["world"]["scatter"][0] == {"type": "tree", "count": 5}
    assert changed["navigator"] == {"mode": "continuous"} and changed["start"] == {"yaw": 90}
    assert mapping["world"]["scatter"][0]["count"] == 3  # the input is left as it was
    with pytest.raises(InputError, match="set: duration.s: .duration. holds a value"):
        apply_overrides(mapping, {"duration.s": 1})


def test_a_world_file_can_be_overridden_through_the_scenario():
    from husky_sim.api import load_scenario_input

    scenario = load_scenario_input(
        "obstacle_navigation", {"world.scatter[0].count": 5, "navigator.mode": "continuous"}
    )
    assert scenario.world.scatter[0].count == 5 and scenario.world.name == "obstacle_course"
    assert scenario.navigator.mode == "continuous"


class GoToGoal(BasePolicy):
    """The README's example: a naive go-to-goal controller on the GNSS estimate."""

    def __init__(self, goal: tuple[float, float], tolerance: float = 0.3) -> None:
        self.goal, self.tolerance = goal, tolerance

    def act(self, observation: Observation) -> Action:
        estimate = observation.estimate
        if not estimate.valid(observation.t, timeout_s=0.5):
            return Action(Twist(0.0, 0.0))  # no fresh fix: wait
        dx, dy = self.goal[0] - estimate.x, self.goal[1] - estimate.y
        distance = math.hypot(dx, dy)
        if distance < self.tolerance:
            return Action(Twist(0.0, 0.0), done=True)
        heading_error = wrap_angle(math.atan2(dy, dx) - estimate.yaw)
        v = min(0.5, 0.5 * distance) if abs(heading_error) < 0.5 else 0.0
        return Action(Twist(v, max(-1.0, min(1.0, 1.5 * heading_error))))


def test_a_user_policy_reaches_a_goal_five_metres_away():
    policy = GoToGoal((3.0, 4.0))
    result = husky_sim.run(
        "open_field", set={"duration": 60, "sensors.lidar.enabled": False}, policy=policy
    )
    assert result.success and result.metrics.reason == "done"
    assert result.metrics.collisions == 0
    end = result.trajectory[-1]
    assert math.hypot(end["x"] - 3.0, end["y"] - 4.0) < 0.3 + 0.1
    assert end["t"] < 30.0
    assert np.isfinite(end["est_x"])  # the estimate it drove on is logged beside the truth


def test_bad_arguments_are_input_errors(tmp_path):
    with pytest.raises(InputError, match="record: needs out"):
        husky_sim.run(STRAIGHT, record=True)
    with pytest.raises(InputError, match="seed: expected a non-negative integer"):
        husky_sim.run(STRAIGHT, seed=-1)
    with pytest.raises(InputError, match="no built-in scenario named 'atlantis'"):
        husky_sim.run("atlantis")
    with pytest.raises(InputError, match="policy: expected a Policy with reset"):
        husky_sim.run(STRAIGHT, policy=object())


def test_import_husky_sim_stays_light():
    import subprocess
    import sys

    probe = (
        "import husky_sim, sys; husky_sim.__version__; "
        "print(sorted(m for m in ('mujoco', 'numpy', 'husky_sim.api') if m in sys.modules))"
    )
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"
