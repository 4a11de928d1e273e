"""The run loop: one for every policy (open-loop schedule, waypoint mission, navigator, a user's).

`Runner(scenario, policy, observers, out_dir, record).run()` builds the world and the
simulation, attaches the sensor suite, reads the robot's mounts from the model's configured
sites (`robot_geometry`, the one source of them), resets the policy, then every control tick:

1. the policy acts on an `Observation` (time, the pose estimate, the latest measurement of each
   sensor it wanted); its command is clipped to the drive's limits;
2. the tick's trajectory row is logged (truth, command, estimate, the policy's `score` of the
   true position) and shown to the observers with the policy's events;
3. the simulation steps one control period; its measurements go to the observers, and those the
   policy wanted to the pose estimator (GNSS, IMU) and the policy.

It stops when the policy is done (success), on a collision, when stuck (the scenario's
mission.stuck_time_s / stuck_distance_m; only with a mission), at the scenario's duration
(timeout), or on Ctrl-C (reason `interrupted`); the outputs are written in every case.

The loop can also be driven from outside, one tick at a time: `start()` (the first
Observation), `step(twist)` (the next one and why the run ends there, if it does), `finish()`
(the RunResult); `run()` is that loop with the policy's `act` in it. The dm_env environment
(husky_sim.env) steps a Runner so.

On-demand sensors (those with `skip`, the LiDAR): a sample is cast when the policy or an
observer wants it, and given to the policy only if the policy wanted it, so what the observers
(the recording) ask for never changes the run.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import fields, is_dataclass, replace
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from husky_sim.control.heading import heading_for_imu
from husky_sim.control.tracking import CrossTrackStatistics
from husky_sim.errors import InputError
from husky_sim.navigation.estimator import PoseEstimator
from husky_sim.observers import Observer, RecordingObserver
from husky_sim.policy import (
    HUSKY_FOOTPRINT,
    Event,
    Observation,
    Policy,
    PolicyContext,
    RobotGeometry,
)
from husky_sim.progress import progress_bar
from husky_sim.recording.outputs import TrajectoryLog, write_metrics
from husky_sim.results import RunMetrics, RunResult, check_outcome, trajectory_array
from husky_sim.scenario import ScenarioConfig
from husky_sim.sensors.sensors_config import SensorsConfig
from husky_sim.sensors.suite import SensorSuite, attach_sensors
from husky_sim.sim.husky import ROOT_BODY
from husky_sim.sim.occupancy import robot_footprint
from husky_sim.sim.simulation import GroundTruth, Simulation
from husky_sim.sim.world import build_world
from husky_sim.types import Twist

# Fields of an event's data left out of RunResult.events (a plan's clouds and RRT tree):
# observers get them as they come; only one that asks (PlanKeeper) keeps them.
BULKY_FIELDS = ("traversable", "obstacles", "result")
# Endings a policy's outcome() cannot re-word: they are the runner's to judge.
_HARD_ENDINGS = ("collision", "stuck", "interrupted")


def site_in_base(model: mujoco.MjModel, name: str) -> tuple[float, float, float]:
    """Position (m) of site `name` in the root body's frame at the model's reference pose:
    the static body offsets composed from the site's body up to the root (NaN if no such
    site)."""
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
    if site < 0:
        return (math.nan, math.nan, math.nan)
    root = model.body(ROOT_BODY).id
    position = np.array(model.site_pos[site], dtype=float)
    body = int(model.site_bodyid[site])
    while body not in (root, 0):
        rotated = np.zeros(3)
        mujoco.mju_rotVecQuat(rotated, position, model.body_quat[body])
        position = rotated + model.body_pos[body]
        body = int(model.body_parentid[body])
    return (float(position[0]), float(position[1]), float(position[2]))


def robot_geometry(
    model: mujoco.MjModel, sensors: SensorsConfig, sim: Simulation | None = None
) -> RobotGeometry:
    """The sensor mounts from the sites the sensors' configs name (lidar.site, gnss.site,
    imu.site), in the base frame; with `sim` (kinematics current), the footprint of the
    robot's colliding geoms (occupancy.robot_footprint; else the Husky's)."""
    footprint = HUSKY_FOOTPRINT
    if sim is not None:
        footprint = robot_footprint(sim.model, sim.data, sim.semantics, ROOT_BODY)
    return RobotGeometry(
        lidar=site_in_base(model, sensors.lidar.site),
        gnss_antenna=site_in_base(model, sensors.gnss.site),
        imu=site_in_base(model, sensors.imu.site),
        footprint=footprint,
    )


def light_event(event: Event) -> Event:
    """The event as RunResult keeps it: a dataclass payload without its BULKY_FIELDS."""
    data = event.data
    if data is None or not is_dataclass(data) or isinstance(data, type):
        return event
    names = {item.name for item in fields(data)}
    bulky = {name: None for name in BULKY_FIELDS if name in names}
    return replace(event, data=replace(data, **bulky)) if bulky else event


def moved_in(window: deque) -> float:
    """The farthest (m) the positions in `window` got from its first one."""
    points = np.asarray(window)
    first, last = points[0], points[-1]
    return float(max(np.hypot(*(last - first)), np.max(np.hypot(*(points - first).T))))


class Runner:
    """One run of `policy` in `scenario`. out_dir: where trajectory.csv, metrics.json (and with
    record, run.rrd) go; None writes nothing. observers: extra observers (husky_sim.observers).

    `run()` runs it to the end. The same run can be stepped from outside (the dm_env
    environment, husky_sim.env, does): `start()` gives the first Observation, each
    `step(twist)` one control period, `finish()` the RunResult. run() is exactly
    start, then `step(act(observation))` until a step ends the run, then finish. A Runner runs
    once.
    """

    def __init__(
        self,
        scenario: ScenarioConfig,
        policy: Policy,
        observers: Sequence[Observer] = (),
        out_dir: str | Path | None = None,
        record: bool = False,
    ) -> None:
        for method in ("reset", "act", "wants", "outcome", "score"):
            if not callable(getattr(policy, method, None)):
                raise InputError(f"policy: expected a Policy with {method}(), got {policy!r}")
        self.scenario = scenario
        self.policy = policy
        self.observers = list(observers)
        self.out_dir = None if out_dir is None else Path(out_dir)
        self.record = record and self.out_dir is not None
        self.ticks = int(math.ceil(scenario.duration / scenario.simulation.control_period - 1e-9))
        self._loop: _Loop | None = None
        self._suite: SensorSuite | None = None
        self._active: list[Observer] = []  # the observers of the started run, recorder included
        self._wall_start = 0.0
        self._closed = False

    def run(self) -> RunResult:
        """Run to the end (see the module docstring); write the outputs; return the result."""
        observation = self.start()
        policy = self.policy
        try:  # Ctrl-C ends the run cleanly: outputs are still written, reason `interrupted`
            for _ in progress_bar(
                range(self.ticks), total=self.ticks, desc=self.scenario.name, unit="tick"
            ):
                action = policy.act(observation)
                observation, ended = self.step(action.twist, action.events, done=action.done)
                if ended is not None:
                    break
            else:  # no tick at all (a duration shorter than one control period)
                self._started().reason = self._started().reason or "timeout"
        except KeyboardInterrupt:
            self._started().interrupt()
        except BaseException:
            self.close()
            raise
        return self.finish()

    @property
    def simulation(self) -> Simulation:
        """The started run's simulation (its model and MjData)."""
        return self._started().sim

    @property
    def truth(self) -> GroundTruth:
        """The robot's true state after the latest step (at start: the settled start pose)."""
        return self._started().truth

    def start(self) -> Observation:
        """Build the world, the simulation, the sensor suite and the pose estimator; reset the
        policy; start the observers. Returns the first Observation (t = 0, no measurement)."""
        if self._loop is not None or self._closed:
            raise RuntimeError("start: this Runner has run already (a Runner runs once)")
        self._wall_start = time.perf_counter()
        scenario = self.scenario
        sim = Simulation(
            build_world(scenario.world), scenario.simulation, scenario.drive, scenario.start
        )
        suite = attach_sensors(sim, scenario.sensors, scenario.seed)
        observers = list(self.observers)
        self._suite, self._active = suite, observers
        try:
            geometry = robot_geometry(sim.model, scenario.sensors, sim)
            context = PolicyContext(
                scenario, geometry, sim.frame, scenario.simulation.control_period
            )
            self.policy.reset(context)  # a bad route or missing sensor fails before any output
            if self.out_dir is not None:
                self.out_dir.mkdir(parents=True, exist_ok=True)
            if self.record:
                recording_id = f"{scenario.name}-{scenario.seed}"
                observers.append(RecordingObserver(self.out_dir / "run.rrd", recording_id))
            loop = _Loop(scenario, sim, self.policy, observers, geometry, suite.sensors)
            for observer in observers:
                observer.on_start(sim, scenario)
        except BaseException:
            self.close()
            raise
        self._loop = loop
        return loop.observe()

    def step(
        self, twist: Twist, events: Iterable[Event] = (), done: bool = False
    ) -> tuple[Observation, str | None]:
        """One control tick: log its trajectory row (the command, clipped to the drive's limits,
        and `events`), then, unless `done` (the policy's mission is over: the run ends here),
        step the simulation one control period, deliver its measurements and check the stop
        conditions. Returns the next Observation and why the run ends at this tick (None: it
        goes on): `all waypoints reached` / `done`, `collision with ...`, `stuck: ...`,
        `timeout` (the scenario's duration). Stepping on after an ending is allowed (the
        environment does after `stuck`); the run keeps the first reason."""
        loop = self._started()
        return loop.observation_after(loop.tick(twist, events, done, self.ticks))

    def finish(self) -> RunResult:
        """Log the state the run ended in, build the metrics, write the outputs (out_dir),
        tell the observers and close them and the sensors. Before any ending the reason is
        `stopped`."""
        loop = self._started()
        try:
            loop.log_end_state()
            metrics = loop.metrics(self.scenario, time.perf_counter() - self._wall_start)
            if self.out_dir is not None:
                loop.trajectory.write(self.out_dir / "trajectory.csv")
                write_metrics(self.out_dir / "metrics.json", metrics.to_json_dict())
            for observer in self._active:
                observer.on_end(metrics)
        finally:
            self.close()
        return RunResult(metrics, trajectory_array(loop.trajectory.rows), loop.events, self.out_dir)

    def close(self) -> None:
        """Close the observers and the sensor suite (finish does; idempotent). For a run left
        unfinished, e.g. an environment reset mid-episode."""
        if self._closed:
            return
        self._closed = True
        try:
            for observer in self._active:
                observer.close()
        finally:
            if self._suite is not None:
                self._suite.close()

    def _started(self) -> _Loop:
        if self._loop is None:
            raise RuntimeError("Runner: call start() first")
        return self._loop


class _Loop:
    """The state of one run's control loop."""

    def __init__(
        self,
        scenario: ScenarioConfig,
        sim: Simulation,
        policy: Policy,
        observers: list[Observer],
        geometry: RobotGeometry,
        sensors: dict[str, object],
    ) -> None:
        self.scenario = scenario
        self.sim = sim
        self.policy = policy
        self.observers = observers
        start = sim.start
        antenna = geometry.gnss_antenna
        lever_arm = (0.0, 0.0, 0.0) if not math.isfinite(antenna[0]) else tuple(antenna)
        self.estimator = PoseEstimator(
            heading_for_imu(scenario.heading, scenario.sensors.imu),
            lever_arm,
            start.yaw,
            scenario.position,
        )
        self.trajectory = TrajectoryLog()
        self.events: list[Event] = []
        self.statistics = CrossTrackStatistics()
        self.latest: dict[str, Any] = {}
        self.fresh: set[str] = set()
        self.delivered_to_policy = {name: 0 for name in sensors}
        # Per sensor, for each sample cast and not yet delivered: whether the policy wanted it.
        self._decisions: dict[str, deque[bool]] = {name: deque() for name in sensors}
        for name, sensor in sensors.items():
            sim.set_demand(name, self._demand(name, hasattr(sensor, "skip")))
        self.distance = 0.0
        self.reason = ""
        self.ended_by_policy = False
        self.ticks_done = 0
        mission = scenario.mission
        self.window: deque | None = None
        if mission is not None:
            period = scenario.simulation.control_period
            self.window = deque(maxlen=max(2, int(round(mission.stuck_time_s / period)) + 1))
        self.truth = sim.ground_truth()
        self.logged: GroundTruth | None = None
        self.command = Twist(0.0, 0.0)

    def _demand(self, name: str, skippable: bool) -> Callable[[float], bool]:
        decisions = self._decisions[name]
        policy, observers = self.policy, self.observers

        def wanted(t: float) -> bool:
            for_policy = bool(policy.wants(name, t))
            cast = for_policy or not skippable or any(o.wants(name, t) for o in observers)
            if cast:
                decisions.append(for_policy)
            return cast

        return wanted

    def observe(self) -> Observation:
        """The Observation of the coming tick; the measurements in it are no longer fresh."""
        observation = Observation(
            t=self.sim.time,
            estimate=self.estimator.estimate,
            latest=dict(self.latest),
            fresh=frozenset(self.fresh),
        )
        self.fresh.clear()
        return observation

    def observation_after(self, ended: str | None) -> tuple[Observation, str | None]:
        if ended is not None and not self.reason:
            self.reason = ended
        return self.observe(), ended

    def tick(self, twist: Twist, events: Iterable[Event], done: bool, ticks: int) -> str | None:
        """One tick (Runner.step); why the run ends at it, or None."""
        sim = self.sim
        self.command = sim.drive.clip(twist)
        self._log(self.ticks_done, self.truth, self.command, events)
        self.ticks_done += 1
        self.logged = self.truth
        if done:
            self.ended_by_policy = self.ended_by_policy or not self.reason
            return _done_reason(self.scenario)
        self._deliver(sim.step(self.command))
        previous, self.truth = self.truth, sim.ground_truth()
        truth = self.truth
        self.distance += math.hypot(truth.x - previous.x, truth.y - previous.y)
        if sim.collisions:
            event = sim.collisions[0]
            return f"collision with {event.obstacle_class} ({event.obstacle_geom})"
        window, mission = self.window, self.scenario.mission
        if window is not None:
            window.append((truth.x, truth.y))
            if len(window) == window.maxlen and moved_in(window) < mission.stuck_distance_m:
                return (
                    f"stuck: moved less than {mission.stuck_distance_m:g} m "
                    f"in {mission.stuck_time_s:g} s"
                )
        return "timeout" if self.ticks_done >= ticks else None

    def interrupt(self) -> None:
        """Ctrl-C: the run ends in the state the simulation is in."""
        self.reason = "interrupted"
        self.truth = self.sim.ground_truth()

    def log_end_state(self) -> None:
        """Log the state the run ended in, unless the last row already shows it."""
        if not self.reason:
            self.reason = "stopped"
        truth = self.truth
        if self.logged is None or truth.t > self.logged.t + 1e-9:
            self._log(len(self.trajectory.rows), truth, self.command, ())
            self.logged = truth

    def _log(self, tick: int, truth: GroundTruth, command: Twist, events: Iterable[Event]) -> None:
        estimate = self.estimator.estimate
        columns: dict[str, Any] = {
            "t": truth.t,
            "x": truth.x,
            "y": truth.y,
            "yaw": truth.yaw,
            "lat": truth.latitude,
            "lon": truth.longitude,
            "v_cmd": command.v,
            "w_cmd": command.w,
            "target_index": -1,
            "est_x": estimate.x,
            "est_y": estimate.y,
            "est_yaw": estimate.yaw,
            "v": truth.v,
            "w": truth.w,
        }
        columns.update(self.policy.score(truth.x, truth.y))
        xte = columns.get("xte")
        if xte is not None and math.isfinite(xte):
            self.statistics.add(float(xte))
        self.trajectory.append(**columns)
        for observer in self.observers:
            observer.on_tick(truth.t, tick, truth, command, columns)
        for event in events:
            self.events.append(light_event(event))
            for observer in self.observers:
                observer.on_event(event)

    def _deliver(self, measurements: list[tuple[str, Any]]) -> None:
        for name, measurement in measurements:
            for_policy = self._decisions[name].popleft()
            for observer in self.observers:
                observer.on_measurement(name, measurement)
            if for_policy:
                self.estimator.on_measurement(name, measurement)
                self.latest[name] = measurement
                self.fresh.add(name)
                self.delivered_to_policy[name] += 1

    def metrics(self, scenario: ScenarioConfig, wall_s: float) -> RunMetrics:
        sim = self.sim
        outcome = dict(self.policy.outcome())
        check_outcome(outcome)
        success = self.ended_by_policy
        reason = self.reason
        judged = outcome.pop("success", None), outcome.pop("reason", None)
        if not reason.startswith(_HARD_ENDINGS):  # done or timeout: the policy may judge
            success = success if judged[0] is None else bool(judged[0])
            reason = reason if judged[1] is None else str(judged[1])
        statistics = self.statistics
        values: dict[str, Any] = {
            "scenario": scenario.name,
            "seed": scenario.seed,
            "success": success,
            "reason": reason,
            "sim_time_s": sim.time,
            "wall_time_s": wall_s,
            "real_time_factor": sim.time / wall_s if wall_s > 0 else 0.0,
            "distance_m": self.distance,
            "collisions": len(sim.collisions),
            "collision_classes": tuple(sorted({event.obstacle_class for event in sim.collisions})),
            "xte_mean_m": statistics.mean if statistics.count else None,
            "xte_max_m": statistics.maximum if statistics.count else None,
            "controller": scenario.controller.type if scenario.mission is not None else None,
            "heading": scenario.heading.source,
            "lidar_sweeps": self.delivered_to_policy.get("lidar", 0),
        }
        values.update(outcome)
        if values.get("skips") is not None:
            values["skips"] = tuple(values["skips"])
        route = getattr(self.policy, "route", None)
        if scenario.navigator is not None and route is not None and "skips" in outcome:
            values.update(self._judgement(scenario, values, route.waypoints))
        return RunMetrics(**values)

    def _judgement(
        self, scenario: ScenarioConfig, values: dict[str, Any], waypoints: np.ndarray
    ) -> dict[str, Any]:
        """A navigator run's skips, success and reason judged on the world's ground truth
        (husky_sim.outcomes), with the benchmark figures."""
        from husky_sim.outcomes import Footprint, judge
        from husky_sim.sim.occupancy import model_occupancy, robot_footprint

        sim = self.sim
        static = mujoco.MjData(sim.model)  # the world's geoms where they were built
        mujoco.mj_forward(sim.model, static)
        occupancy = model_occupancy(sim.world, sim.model, static, sim.semantics)
        footprint = Footprint(*robot_footprint(sim.model, static, sim.semantics, ROOT_BODY))
        return judge(
            occupancy,
            waypoints,
            (scenario.start.x, scenario.start.y),
            trajectory_array(self.trajectory.rows),
            values.get("skips") or (),
            finished=self.ended_by_policy,
            success=bool(values["success"]),
            reason=str(values["reason"]),
            reached=int(values.get("waypoints_reached") or 0),
            distance_m=self.distance,
            precision_m=scenario.mission.precision,
            top_speed=scenario.controller.limits.v_max,
            footprint=footprint,
            mission_time_s=sim.time,
        ).fields()


def _done_reason(scenario: ScenarioConfig) -> str:
    return "all waypoints reached" if scenario.mission is not None else "done"
