"""A dm_env environment of a scenario: `husky_sim.env.load(scenario, seed, ...)`.

    import husky_sim.env

    env = husky_sim.env.load("obstacle_navigation", seed=0)
    time_step = env.reset()
    while not time_step.last():
        time_step = env.step(husky_sim.env.seek_goal(time_step))

Built on dm-control: a `dm_control.rl.control.Environment` with a `NavigationTask` over a
`HuskyPhysics`, a `dm_control.mujoco.Physics` whose MjData *is* the one the simulation steps
(wrapped, not copied). Why this shape: the Runner (husky_sim.runner) already is the one run
loop, with the sensors scheduled inside the control period, the pose estimator and the stop
conditions; the physics' `step` advances one control period through it, so an episode is
exactly a run under the agent's commands (same seed, same commands: the same trajectory as
`husky_sim.run`). The task keeps only what is the environment's own: specs, observations,
reward, termination. And because `env.physics` is a real dm_control Physics of the live model,
`dm_control.viewer.launch(env)` renders the robot as it moves, and named indexing
(`env.physics.named.data.qpos`) works. An own dm_env subclass would have needed all that
again; a Physics of a second MjData would have had to be kept in sync.

Spec (OrderedDict, in this order):
- gnss (4,) float64: the latest fix's antenna position x, y, z (m, local ENU) and its quality
  (FixStatus: 0 none ... 4 RTK fixed); zeros before the first fix and when it has no position.
- heading (1,) float64: the estimated yaw (rad, counter-clockwise from east, in [-pi, pi]).
- imu (10,) float64: angular velocity (rad/s, 3), linear acceleration (m/s^2, 3), orientation
  quaternion (w, x, y, z); zeros and (1, 0, 0, 0) before the first reading.
- odometry (2,) float64: the wheel odometry's forward speed (m/s) and the yaw rate its sides
  imply (rad/s) over its latest period; zeros before the first reading (and with
  sensors.odometry disabled).
- goal (2,) float64: the current waypoint of the scenario's mission route from the estimated
  pose: distance (m) and bearing (rad, from the heading, counter-clockwise, in [-pi, pi]);
  zeros without a mission, before the first fix and once every waypoint is reached.
- lidar (beams, columns) float32 (with lidar=True): the latest sweep as a range image, row =
  ring (0 the highest beam), column = firing column, measured range (m), 0 where no return.
  With lidar=False the key is absent and no sweep is cast (the LiDAR is disabled).
- classified (beams, columns) uint8 (with classified=True): the configured classifier's
  verdict per pixel: 0 no return, 1 traversable, 2 obstacle.

Action: [v, w], v forward speed (m/s), w yaw rate (rad/s), bounded by the scenario's drive
limits (drive.max_linear_speed, drive.max_angular_speed); the drive adds its acceleration
limits. One step is one control period (simulation.control_period, 0.1 s by default).

Reward, judged on the true pose: the distance (m) to the current waypoint gained since the last
step, minus `collision_penalty` on the step that collides and `time_penalty` every step. A
waypoint is reached within mission.precision (m); the goal then moves to the next. Episodes end
on success (every waypoint, discount 0), collision (discount 0) and timeout at the scenario's
duration (discount 1: a truncation). Being stuck is not an ending here (the run's stuck rule is
a mission's, not the agent's). Episode k (from 0) runs the scenario with seed `seed + k`, so
episode 0 is `husky_sim.run(scenario, seed)` under the same commands.

Viewer: where a display exists, `husky_sim.env.view(env)` (or `dm_control.viewer.launch(env,
policy=husky_sim.env.seek_goal)`), or from a shell `python -m husky_sim.env obstacle_navigation`.
Headless, view raises InputError and the command exits 2 with one line. Headless scripts set
MUJOCO_GL=egl (as the CLI does) before the import: else dm_control probes GLFW, which warns
at exit that $DISPLAY is missing; env.physics.render(...) then renders offscreen.

Speed: scripts/bench_env.py (random rollouts on the obstacle course). The LiDAR sweep is most
of a step when observed; lidar=False disables it.
"""

from __future__ import annotations

import math
import os
import sys
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import dm_env
import numpy as np
from dm_control.mujoco import Physics
from dm_control.mujoco.wrapper import MjData
from dm_control.rl import control
from dm_env import specs

from husky_sim.config import constrained, from_mapping
from husky_sim.errors import InputError
from husky_sim.policy import Action, BasePolicy, Observation
from husky_sim.runner import Runner
from husky_sim.scenario import ScenarioConfig
from husky_sim.sim.simulation import steps_per_period
from husky_sim.types import Twist

# Pixels of the classified mask.
NO_RETURN, TRAVERSABLE, OBSTACLE = 0, 1, 2


@dataclass(frozen=True)
class EnvOptions:
    """load()'s keyword options. classifier: the backend of the classified mask (empty: the
    scenario's navigator.classifier, or cnn without a navigator section)."""

    collision_penalty: float = constrained(10.0, nonnegative=True)
    time_penalty: float = constrained(0.01, nonnegative=True)  # per control step
    classifier: str = constrained("", choices=("", "cnn", "geometric", "ground_truth"))


class _AgentPolicy(BasePolicy):
    """The runner's policy in an environment: the commands come from env.step; it wants every
    sensor (the LiDAR is disabled when not observed)."""

    def act(self, observation: Observation) -> Action:
        raise RuntimeError("an environment's commands come from env.step(action)")


class HuskyPhysics(Physics):
    """A dm_control Physics over the MjData of a running husky_sim Runner.

    `step()` advances one control period through the runner (drive, sensors, estimator, stop
    conditions) under the command last given to `set_control([v, w])`. `start_episode(seed)`
    starts a new run (a new compiled model and MjData: dm_control's viewer follows the change).
    `reset()` alone does nothing: an episode begins in the task's initialize_episode.
    """

    def __init__(self, scenario: ScenarioConfig) -> None:
        self.scenario = scenario
        self.runner: Runner | None = None
        self.observation: Observation | None = None
        self.ended: str | None = None
        self.command = Twist(0.0, 0.0)
        self._warnings_cause_exception = True
        self._stepped = False
        self.start_episode(scenario.seed)

    def start_episode(self, seed: int) -> None:
        """A fresh run of the scenario with `seed` (the one built last is reused if it has not
        stepped yet and has that seed)."""
        if self.runner is not None and not self._stepped and self.runner.scenario.seed == seed:
            return
        self.close()
        runner = Runner(replace(self.scenario, seed=seed), _AgentPolicy())
        self.observation = runner.start()
        self.runner, self.ended, self.command, self._stepped = runner, None, Twist(0.0, 0.0), False
        self._reload_from_data(MjData(runner.simulation.data))

    def close(self) -> None:
        """Close the current run's sensors (idempotent)."""
        if self.runner is not None:
            self.runner.close()

    def set_control(self, control: np.ndarray) -> None:
        """The command [v m/s, w rad/s] of the next steps (clipped to the drive's limits)."""
        self.command = Twist(float(control[0]), float(control[1]))

    def step(self, nstep: int = 1) -> None:
        """One control period (nstep: the physics steps in it, as control.Environment asks)."""
        runner = self.runner
        expected = control_steps(self.scenario)
        if nstep != expected:
            raise ValueError(f"nstep: a step is one control period, {expected} steps, not {nstep}")
        self._stepped = True
        with self.check_invalid_state():
            self.observation, ended = runner.step(self.command)
        if self.ended is None and ended is not None and not ended.startswith("stuck"):
            self.ended = ended

    def reset(self, keyframe_id: int | None = None) -> None:
        """Nothing: see the class docstring."""

    def after_reset(self) -> None:
        """Nothing: the simulation has settled the robot and run mj_forward already (a
        forward with the actuation off would leave other derived values than a run's)."""


class NavigationTask(control.Task):
    """Reach the scenario's mission waypoints in order; see the module docstring."""

    def __init__(
        self,
        scenario: ScenarioConfig,
        waypoints: np.ndarray,
        options: EnvOptions,
        lidar: bool,
        classifier: Any = None,
    ) -> None:
        self.scenario = scenario
        self.waypoints = np.asarray(waypoints, dtype=float).reshape(-1, 2)
        self.precision = scenario.mission.precision if scenario.mission is not None else 0.0
        self.options = options
        self.lidar = lidar
        self.classifier = classifier
        self.episodes = 0
        self.target = 0
        self._distance = 0.0
        self._reward = 0.0
        self._classified: tuple[float, np.ndarray] | None = None

    # --- episode -------------------------------------------------------------------------
    def initialize_episode(self, physics: HuskyPhysics) -> None:
        physics.start_episode(self.scenario.seed + self.episodes)
        self.episodes += 1
        self.target = 0
        self._distance = self._target_distance(physics)
        self._reward = 0.0
        self._classified = None

    def before_step(self, action: np.ndarray, physics: HuskyPhysics) -> None:
        physics.set_control(action)

    def after_step(self, physics: HuskyPhysics) -> None:
        before = self._distance
        progress = before - self._target_distance(physics)
        while self.target < len(self.waypoints) and self._target_distance(physics) <= (
            self.precision
        ):
            self.target += 1
        self._distance = self._target_distance(physics)
        collided = physics.ended is not None and physics.ended.startswith("collision")
        self._reward = (
            progress
            - (self.options.collision_penalty if collided else 0.0)
            - self.options.time_penalty
        )

    def _target_distance(self, physics: HuskyPhysics) -> float:
        if self.target >= len(self.waypoints):
            return 0.0
        truth = physics.runner.truth
        goal = self.waypoints[self.target]
        return math.hypot(goal[0] - truth.x, goal[1] - truth.y)

    def get_reward(self, physics: HuskyPhysics) -> float:
        return float(self._reward)

    def get_termination(self, physics: HuskyPhysics) -> float | None:
        if len(self.waypoints) and self.target >= len(self.waypoints):
            return 0.0  # success
        ended = physics.ended
        if ended is None:
            return None
        return 0.0 if ended.startswith("collision") else 1.0  # timeout: a truncation

    # --- specs ---------------------------------------------------------------------------
    def action_spec(self, physics: HuskyPhysics) -> specs.BoundedArray:
        drive = self.scenario.drive
        limit = np.array([drive.max_linear_speed, drive.max_angular_speed])
        return specs.BoundedArray((2,), np.float64, -limit, limit, name="twist")

    def observation_spec(self, physics: HuskyPhysics) -> OrderedDict[str, specs.Array]:
        inf = np.inf
        result: OrderedDict[str, specs.Array] = OrderedDict()
        result["gnss"] = specs.BoundedArray(
            (4,), np.float64, [-inf, -inf, -inf, 0.0], [inf, inf, inf, 4.0], name="gnss"
        )
        result["heading"] = specs.BoundedArray((1,), np.float64, -math.pi, math.pi, "heading")
        result["imu"] = specs.Array((10,), np.float64, name="imu")
        result["odometry"] = specs.Array((2,), np.float64, name="odometry")
        result["goal"] = specs.BoundedArray(
            (2,), np.float64, [0.0, -math.pi], [inf, math.pi], name="goal"
        )
        lidar = self.scenario.sensors.lidar
        shape = (lidar.beams, lidar.columns)
        if self.lidar:
            result["lidar"] = specs.BoundedArray(
                shape, np.float32, 0.0, lidar.max_range_m, name="lidar"
            )
        if self.classifier is not None:
            result["classified"] = specs.BoundedArray(
                shape, np.uint8, NO_RETURN, OBSTACLE, name="classified"
            )
        return result

    # --- observation ---------------------------------------------------------------------
    def get_observation(self, physics: HuskyPhysics) -> OrderedDict[str, np.ndarray]:
        observation = physics.observation
        latest, estimate = observation.latest, observation.estimate
        result: OrderedDict[str, np.ndarray] = OrderedDict()
        fix = latest.get("gnss")
        gnss = np.zeros(4)
        if fix is not None:
            gnss[:] = (fix.x, fix.y, fix.z, int(fix.status))
            gnss = np.nan_to_num(gnss, nan=0.0, posinf=0.0, neginf=0.0)
        result["gnss"] = gnss
        result["heading"] = np.array([_wrap(estimate.yaw)])
        imu = latest.get("imu")
        reading = np.zeros(10)
        reading[6] = 1.0
        if imu is not None:
            reading[:3] = imu.angular_velocity
            reading[3:6] = imu.linear_acceleration
            reading[6:] = imu.orientation
        result["imu"] = reading
        odometry = latest.get("odometry")
        result["odometry"] = np.array(
            [0.0, 0.0]
            if odometry is None
            else [odometry.linear_velocity, odometry.angular_velocity]
        )
        result["goal"] = self._goal(estimate)
        if self.lidar:
            result["lidar"] = range_image(latest.get("lidar"), self.scenario.sensors.lidar)
        if self.classifier is not None:
            result["classified"] = self._classify(latest.get("lidar"))
        return result

    def _goal(self, estimate: Any) -> np.ndarray:
        if self.target >= len(self.waypoints) or not math.isfinite(estimate.x):
            return np.zeros(2)
        dx, dy = self.waypoints[self.target] - (estimate.x, estimate.y)
        return np.array([math.hypot(dx, dy), _wrap(math.atan2(dy, dx) - estimate.yaw)])

    def _classify(self, cloud: Any) -> np.ndarray:
        lidar = self.scenario.sensors.lidar
        if cloud is None:
            return np.zeros((lidar.beams, lidar.columns), np.uint8)
        if self._classified is None or self._classified[0] != cloud.stamp:
            mask = np.full((lidar.beams, lidar.columns), NO_RETURN, np.uint8)
            verdict = self.classifier.classify(cloud).traversable_mask
            points = cloud.points
            mask[points["ring"], points["column"]] = np.where(verdict, TRAVERSABLE, OBSTACLE)
            self._classified = (cloud.stamp, mask)
        return self._classified[1]


class HuskyEnvironment(control.Environment):
    """control.Environment that closes its run's sensors on close()."""

    def close(self) -> None:
        self.physics.close()


def range_image(cloud: Any, lidar: Any) -> np.ndarray:
    """A PointCloud as a (beams, columns) float32 range image (m; 0 where no return): pixel
    [ring, column] holds that ray's measured range. None gives zeros."""
    image = np.zeros((lidar.beams, lidar.columns), np.float32)
    if cloud is not None:
        points = cloud.points
        image[points["ring"], points["column"]] = points["range"]
    return image


def _wrap(angle: float) -> float:
    """The angle (rad) in [-pi, pi]."""
    return float(math.remainder(angle, 2.0 * math.pi))


def load(
    scenario: str | Path | Mapping[str, Any] | ScenarioConfig,
    seed: int = 0,
    *,
    lidar: bool = True,
    classified: bool = False,
    set: Mapping[str, Any] | None = None,  # noqa: A002  (husky_sim.run's keyword)
    **options: Any,
) -> HuskyEnvironment:
    """The dm_env environment of `scenario` (see the module docstring).

    scenario: as husky_sim.run takes it (a built-in name, a YAML path, a mapping, a
    ScenarioConfig), with `set` overrides ({"dotted.key": value}). seed: episode 0's (replaces
    the scenario's). lidar: observe the LiDAR range image (and enable the LiDAR; False disables
    it). classified: also the classifier's mask (needs lidar). options: EnvOptions fields
    (collision_penalty, time_penalty, classifier).
    """
    from husky_sim.api import load_scenario_input

    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"seed: expected a non-negative integer, got {seed!r}")
    if classified and not lidar:
        raise InputError("classified: the classified mask needs lidar=True")
    settings = from_mapping(EnvOptions, dict(options), where="options")
    config = load_scenario_input(scenario, set)
    sensors = config.sensors
    sensors = replace(sensors, lidar=replace(sensors.lidar, enabled=bool(lidar)))
    config = replace(config, seed=seed, sensors=sensors)
    physics = HuskyPhysics(config)
    waypoints = _mission_waypoints(config, physics)
    classifier = _classifier(config, settings) if classified else None
    task = NavigationTask(config, waypoints, settings, bool(lidar), classifier)
    return HuskyEnvironment(physics, task, n_sub_steps=control_steps(config))


def control_steps(scenario: ScenarioConfig) -> int:
    """Physics steps in one control period of the scenario."""
    simulation = scenario.simulation
    return steps_per_period(
        simulation.control_period, simulation.timestep, "simulation.control_period"
    )


def _mission_waypoints(config: ScenarioConfig, physics: HuskyPhysics) -> np.ndarray:
    """The mission's route waypoints (n, 2) m local, as the waypoint mission loads them."""
    if config.mission is None:
        return np.zeros((0, 2))
    from husky_sim.navigation.mission import check_inside_world
    from husky_sim.planning.routes import load_route

    start = (config.start.x, config.start.y)
    frame = physics.runner.simulation.frame
    route = load_route(config.mission.route, frame, start, config.base_dir or None)
    check_inside_world(route.waypoints, config.world)
    return np.asarray(route.waypoints, dtype=float)


def _classifier(config: ScenarioConfig, settings: EnvOptions) -> Any:
    from husky_sim.navigation.mission_config import NavigatorConfig
    from husky_sim.perception.traversability import TraversabilityClassifier

    navigator = config.navigator or NavigatorConfig()
    backend = settings.classifier or navigator.classifier
    return TraversabilityClassifier(navigator.model or None, backend)


def seek_goal(time_step: dm_env.TimeStep, speed: float = 0.8, gain: float = 1.5) -> np.ndarray:
    """A naive policy on the observations: turn toward the goal's bearing (w = gain * bearing,
    rad/s) and drive at `speed` (m/s) when it is within 45 degrees, slower near it. For the
    viewer and the tests; its [v, w] is clipped by the drive."""
    distance, bearing = time_step.observation["goal"]
    if distance <= 0.0:
        return np.zeros(2)
    forward = speed * min(1.0, distance) if abs(bearing) < math.pi / 4 else 0.0
    return np.array([forward, gain * bearing])


def view(env: control.Environment, policy: Any = seek_goal) -> None:
    """dm_control's interactive viewer over `env`, driven by `policy` (a TimeStep -> action
    callable; None: zero commands). InputError without a display."""
    require_display()
    from dm_control import viewer

    viewer.launch(env, policy=policy)


def require_display() -> None:
    """InputError (one line) unless $DISPLAY or $WAYLAND_DISPLAY names a screen."""
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        raise InputError(
            "DISPLAY: not set, and dm_control's viewer needs a screen; headless, step the "
            "environment from a script, or use `husky-sim run` and open its run.rrd in rerun"
        )


def main(argv: list[str] | None = None) -> int:
    """`python -m husky_sim.env SCENARIO [SEED]`: the viewer over the scenario's environment,
    driven by seek_goal. Exit 2 (one line on stderr) on bad input or without a display."""
    arguments = sys.argv[1:] if argv is None else argv
    try:
        if not 1 <= len(arguments) <= 2:
            raise InputError("usage: python -m husky_sim.env SCENARIO [SEED]")
        if len(arguments) == 2 and not arguments[1].isdigit():
            raise InputError(f"SEED: expected a non-negative integer, got {arguments[1]!r}")
        seed = int(arguments[1]) if len(arguments) == 2 else 0
        require_display()  # before anything is built
        view(load(arguments[0], seed))
    except InputError as error:
        print(f"husky_sim.env: error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
