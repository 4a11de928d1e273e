"""The dm_env environment (husky_sim.env): specs, dm_env's own contract checks, determinism,
equivalence with husky_sim.run, reward and endings, the LiDAR range image, the headless viewer."""

from __future__ import annotations

import math
import unittest

import dm_env
import numpy as np
import pytest
from dm_env import test_utils

import husky_sim
import husky_sim.env as husky_env
from husky_sim.errors import InputError
from husky_sim.policy import Action, BasePolicy
from husky_sim.types import Twist

# A 20 m flat field, two waypoints ahead, no LiDAR: cheap steps for the long rollouts.
SMALL = {
    "name": "small",
    "duration": 20.0,
    "world": {"size": [20, 20]},
    "mission": {"route": {"waypoints_xy": [[3, 0], [3, 3]]}, "precision": 0.4},
}


def random_actions(env: dm_env.Environment, count: int, seed: int) -> list[np.ndarray]:
    spec = env.action_spec()
    rng = np.random.default_rng(seed)
    return [rng.uniform(spec.minimum, spec.maximum) for _ in range(count)]


class SmallFieldContract(test_utils.EnvironmentTestMixin, unittest.TestCase):
    """dm_env's own checks (reset, step types, every TimeStep against the specs), on a 2 s
    scenario so that the action sequences reach its end, and a 1000-step random rollout."""

    def make_object_under_test(self) -> dm_env.Environment:
        return husky_env.load(dict(SMALL, duration=2.0), seed=0, lidar=False)

    def test_a_random_rollout_of_1000_steps_matches_the_specs(self) -> None:
        env = husky_env.load(SMALL, seed=1, lidar=False)
        self.object_under_test = env
        lasts = 0
        self.reset_environment()
        for action in random_actions(env, 1000, seed=1):
            step = self.step_environment(action)  # assertValidStep: spec.validate of all
            lasts += step.last()
        assert lasts >= 1  # 20 s episodes: timeouts (or a waypoint race won) came by


def test_the_specs_follow_the_scenario():
    env = husky_env.load(dict(SMALL, drive={"max_linear_speed": 0.8}), lidar=False)
    action = env.action_spec()
    assert isinstance(action, dm_env.specs.BoundedArray) and action.shape == (2,)
    assert action.dtype == np.float64
    np.testing.assert_allclose(action.minimum, [-0.8, -2.0])
    np.testing.assert_allclose(action.maximum, [0.8, 2.0])
    spec = env.observation_spec()
    assert list(spec) == ["gnss", "heading", "imu", "odometry", "goal"]
    assert [spec[key].shape for key in spec] == [(4,), (1,), (10,), (2,), (2,)]
    assert env.control_timestep() == pytest.approx(0.1)
    assert env.discount_spec().minimum == 0.0 and env.discount_spec().maximum == 1.0
    first = env.reset().observation
    np.testing.assert_array_equal(first["imu"], [0, 0, 0, 0, 0, 0, 1, 0, 0, 0])
    np.testing.assert_array_equal(first["odometry"], [0.0, 0.0])
    np.testing.assert_array_equal(first["goal"], [0.0, 0.0])  # no fix yet
    observation = env.step(np.zeros(2)).observation
    assert observation["gnss"][3] >= 1  # a fix with a quality
    distance, bearing = observation["goal"]
    assert distance == pytest.approx(3.0, abs=0.1) and abs(bearing) < 0.1  # straight ahead
    assert abs(observation["imu"][5] - 9.81) < 0.2  # the accelerometer feels gravity
    for _ in range(20):  # 2 s at full speed ahead: the wheels read the speed
        observation = env.step(np.array([0.8, 0.0])).observation
    speed, turn = observation["odometry"]
    assert speed == pytest.approx(0.8, abs=0.05) and abs(turn) < 0.05


def test_same_seed_same_actions_same_observations():
    episodes = []
    for _ in range(2):
        env = husky_env.load(SMALL, seed=4, lidar=False)
        steps = [env.reset()]
        steps += [env.step(action) for action in random_actions(env, 30, seed=9)]
        episodes.append(steps)
    for first, second in zip(*episodes, strict=True):
        assert first.step_type == second.step_type and first.reward == second.reward
        for key in first.observation:
            np.testing.assert_array_equal(first.observation[key], second.observation[key])
    other = husky_env.load(SMALL, seed=5, lidar=False)
    other.reset()
    for action in random_actions(other, 30, seed=9):
        last = other.step(action)
    assert not np.array_equal(last.observation["gnss"], episodes[0][-1].observation["gnss"])


class Replay(BasePolicy):
    """Gives the commands in order; done after the last."""

    def __init__(self, commands: list[np.ndarray]) -> None:
        self.commands = commands

    def reset(self, context) -> None:
        super().reset(context)
        self.tick = 0

    def act(self, observation) -> Action:
        if self.tick == len(self.commands):
            return Action(done=True)
        v, w = self.commands[self.tick]
        self.tick += 1
        return Action(Twist(float(v), float(w)))


def test_an_episode_is_the_run_of_the_same_commands():
    env = husky_env.load(SMALL, seed=2, lidar=False)
    env.reset()
    commands = random_actions(env, 25, seed=3)
    for action in commands:
        env.step(action)
    truth = env.physics.runner.truth
    result = husky_sim.run(
        dict(SMALL, sensors={"lidar": {"enabled": False}}), seed=2, policy=Replay(commands)
    )
    last = result.trajectory[-1]
    assert last["t"] == pytest.approx(2.5)
    assert (last["x"], last["y"], last["yaw"]) == (truth.x, truth.y, truth.yaw)
    # Episode k runs seed + k: a second episode is another noise draw.
    env.reset()
    assert env.physics.runner.scenario.seed == 3


def test_reaching_every_waypoint_is_a_success_and_progress_is_the_reward():
    env = husky_env.load(SMALL, seed=0, lidar=False, time_penalty=0.0)
    step = env.reset()
    total = 0.0
    while not step.last():
        step = env.step(husky_env.seek_goal(step))
        total += step.reward
    assert env.task.target == 2 and step.discount == 0.0
    assert env.physics.runner.truth.t < 15.0
    # The reward adds up to the distances closed: 3 m, then 3 m, less what was left at each.
    assert 6.0 - 2 * 0.4 - 0.1 <= total <= 6.0


def test_a_collision_ends_the_episode_with_its_penalty():
    scenario = dict(
        SMALL, world={"size": [20, 20], "obstacles": [{"type": "wall", "pos": [2.5, 0], "yaw": 90}]}
    )
    env = husky_env.load(scenario, lidar=False, collision_penalty=5.0, time_penalty=0.01)
    step = env.reset()
    while not step.last():
        step = env.step(np.array([1.0, 0.0]))
    assert env.physics.ended.startswith("collision with wall")
    assert step.discount == 0.0
    assert step.reward < -5.0 + 0.2  # the penalty, plus this step's few cm of progress


def test_the_scenario_duration_is_a_truncation():
    env = husky_env.load(dict(SMALL, duration=1.0), lidar=False)
    steps = [env.reset()] + [env.step(np.zeros(2)) for _ in range(10)]
    assert [step.step_type for step in steps[1:]].count(dm_env.StepType.LAST) == 1
    assert steps[-1].last() and steps[-1].discount == 1.0
    assert steps[-1].reward == pytest.approx(-0.01, abs=1e-3)  # standing still: the time cost
    assert env.step(np.zeros(2)).first()


def test_the_range_image_is_the_sweep_of_the_same_step():
    env = husky_env.load("obstacle_navigation", lidar=True, classified=True, classifier="geometric")
    spec = env.observation_spec()
    assert spec["lidar"].shape == (128, 1024) and spec["lidar"].dtype == np.float32
    assert spec["classified"].dtype == np.uint8
    step = env.reset()
    np.testing.assert_array_equal(step.observation["lidar"], 0.0)
    for _ in range(2):
        step = env.step(np.array([0.5, 0.0]))
    cloud = env.physics.observation.latest["lidar"]
    assert cloud.stamp == pytest.approx(env.physics.time())
    image, mask = step.observation["lidar"], step.observation["classified"]
    spec["lidar"].validate(image)
    spec["classified"].validate(mask)
    points = cloud.points
    assert np.count_nonzero(image) == len(points) > 10000
    np.testing.assert_array_equal(image[points["ring"], points["column"]], points["range"])
    assert np.count_nonzero(mask) == len(points)
    classes = mask[points["ring"], points["column"]]
    assert 0.5 < np.mean(classes == husky_env.TRAVERSABLE) < 1.0  # mostly ground, some obstacles


def test_without_lidar_no_sweep_is_cast():
    env = husky_env.load("obstacle_navigation", lidar=False)
    env.reset()
    env.step(np.zeros(2))
    assert "lidar" not in env.observation_spec()
    assert not env.physics.runner.scenario.sensors.lidar.enabled
    assert "lidar" not in env.physics.observation.latest


def test_bad_options_name_the_field():
    with pytest.raises(InputError, match="collision_penalty"):
        husky_env.load(SMALL, lidar=False, collision_penalty=-1.0)
    with pytest.raises(InputError, match="rewards"):
        husky_env.load(SMALL, lidar=False, rewards=1)
    with pytest.raises(InputError, match="classified"):
        husky_env.load(SMALL, lidar=False, classified=True)
    with pytest.raises(InputError, match="seed"):
        husky_env.load(SMALL, seed=-1)


def test_the_viewer_needs_a_display(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(InputError, match="DISPLAY"):
        husky_env.view(husky_env.load(dict(SMALL, duration=1.0), lidar=False))
    assert husky_env.main(["five_waypoints"]) == 2
    error = capsys.readouterr().err
    assert error.startswith("husky_sim.env: error: DISPLAY") and error.count("\n") == 1


def test_the_goal_bearing_is_measured_from_the_heading():
    env = husky_env.load(dict(SMALL, start={"x": 0, "y": 0, "yaw": 90}), lidar=False)
    env.reset()
    observation = env.step(np.zeros(2)).observation
    assert observation["heading"][0] == pytest.approx(math.pi / 2, abs=0.05)
    assert observation["goal"][1] == pytest.approx(-math.pi / 2, abs=0.05)  # on the right


def test_the_physics_is_a_view_of_the_simulated_data():
    env = husky_env.load(SMALL, lidar=False)
    env.reset()
    for _ in range(5):
        env.step(np.array([1.0, 0.5]))
    physics = env.physics
    data = physics.runner.simulation.data
    assert physics.data.ptr is data and physics.time() == pytest.approx(0.5)
    assert np.shares_memory(physics.data.qpos, data.qpos)
    env.step(np.zeros(2))  # a second episode: a new run, and the physics follows it
    env.reset()
    assert physics.data.ptr is physics.runner.simulation.data is not data
    try:
        image = physics.render(48, 64, camera_id="chase_camera")
    except Exception as error:  # noqa: BLE001 - no GL context on this machine
        pytest.skip(f"no offscreen rendering here: {error}")
    assert image.shape == (48, 64, 3) and image.std() > 1.0
