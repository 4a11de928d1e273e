"""Waypoint missions: GNSS (+ IMU) -> pose estimate -> waypoint tracker -> controller -> drive.

The robot sees only its sensors: the position is the latest GNSS fix moved from the antenna to
the body centre (lever arm through the estimated heading), the heading comes from the
configured estimator (GNSS course, IMU yaw, or both fused). The cross-track error is scored on
the ground-truth body position against the tracker's current segment (thesis eq. 5.10).
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from husky_sim.control.controllers import make_controller
from husky_sim.control.heading import make_heading_estimator
from husky_sim.control.tracking import CrossTrackStatistics, WaypointTracker
from husky_sim.errors import InputError
from husky_sim.navigation.mission_config import MissionConfig
from husky_sim.navigation.open_loop import RunResult, base_metrics, log_tick
from husky_sim.planning.routes import Route, load_route
from husky_sim.recording.outputs import TrajectoryLog, write_metrics
from husky_sim.recording.rerun import RerunRecorder
from husky_sim.sensors.gnss import FixStatus, NavSatFix
from husky_sim.sensors.imu import ImuReading
from husky_sim.sensors.suite import attach_sensors
from husky_sim.sim.simulation import GroundTruth, Simulation
from husky_sim.sim.world import build_world
from husky_sim.types import Pose2D, Twist


@dataclass
class _Estimate:
    """What the robot believes: position of the body centre (m) and heading (rad)."""

    x: float = math.nan
    y: float = math.nan
    yaw: float = 0.0
    fix_time: float = -math.inf
    imu: ImuReading | None = None

    def valid(self, now: float, timeout: float) -> bool:
        return math.isfinite(self.x) and now - self.fix_time <= timeout + 1e-9


class WaypointMission:
    """One waypoint mission on a simulation with sensors; `run()` returns the metrics dict."""

    def __init__(
        self,
        scenario,
        sim: Simulation,
        recorder: RerunRecorder,
        route_from_fix: Callable[[float, float], Route] | None = None,
    ) -> None:
        """route_from_fix: plan the route from the first GNSS position (x, y m) instead of
        loading the scenario's route (goal-directed runs: `husky-sim goto`)."""
        mission: MissionConfig = scenario.mission
        self.scenario = scenario
        self.mission = mission
        self.sim = sim
        self.recorder = recorder
        self.suite = attach_sensors(sim, scenario.sensors, scenario.seed)
        if "gnss" not in self.suite.sensors:
            raise InputError("sensors.gnss.enabled: a waypoint mission needs the GNSS")
        start = scenario.start
        self.heading = make_heading_estimator(scenario.heading, initial_yaw=start.yaw)
        antenna = sim.model.site("gnss_antenna").id
        self._lever_arm = np.array(sim.model.site_pos[antenna][:2], dtype=float)  # body frame
        self.estimate = _Estimate(yaw=start.yaw)
        self.statistics = CrossTrackStatistics()
        self.trajectory = TrajectoryLog()
        self.route: Route | None = None
        self.tracker: WaypointTracker | None = None
        self._route_from_fix = route_from_fix
        if route_from_fix is None:
            base_dir = scenario.base_dir or None
            self._set_route(
                load_route(mission.route, sim.frame, (start.x, start.y), base_dir),
                (start.x, start.y),
            )

    def _set_route(self, route: Route, start_xy: tuple[float, float]) -> None:
        mission = self.mission
        check_inside_world(route.waypoints, self.scenario.world)
        self.route = route
        self.tracker = WaypointTracker(
            route.waypoints, start_xy, mission.precision, mission.advance_when_passed
        )
        path = np.vstack([start_xy, route.waypoints])
        self.controller = make_controller(self.scenario.controller, path)
        self.recorder.log_route(route.waypoints, route.latitudes, route.longitudes)

    def _on_fix(self, fix: NavSatFix) -> None:
        if fix.status == FixStatus.NO_FIX or not math.isfinite(fix.x):
            return
        imu = self.estimate.imu
        imu_yaw = float(imu.roll_pitch_yaw()[2]) if imu is not None else None
        imu_rate = float(imu.angular_velocity[2]) if imu is not None else None
        # The estimator's GNSS course is the antenna's: the same as the body's on a rigid robot.
        horizontal_std = math.sqrt(
            0.5 * (fix.position_covariance[0, 0] + fix.position_covariance[1, 1])
        )
        yaw = self.heading.update(fix.stamp, fix.x, fix.y, imu_yaw, imu_rate, horizontal_std)
        cos, sin = math.cos(yaw), math.sin(yaw)
        arm_x, arm_y = self._lever_arm
        self.estimate.x = fix.x - (cos * arm_x - sin * arm_y)
        self.estimate.y = fix.y - (sin * arm_x + cos * arm_y)
        self.estimate.yaw = yaw
        self.estimate.fix_time = fix.stamp

    def _on_measurement(self, name: str, measurement) -> None:
        """Subclasses take the measurements they need (the navigator keeps the LiDAR sweep)."""

    def _command(self) -> Twist:
        estimate = self.estimate
        if not estimate.valid(self.sim.time, self.mission.fix_timeout_s):
            return Twist(0.0, 0.0)
        if self.tracker is None:  # goal-directed: plan from the first fix
            self._set_route(self._route_from_fix(estimate.x, estimate.y), (estimate.x, estimate.y))
        if self.tracker.finished:
            return Twist(0.0, 0.0)
        pose = Pose2D(estimate.x, estimate.y, estimate.yaw)
        self.tracker.update(pose.x, pose.y)
        if self.tracker.finished:
            return Twist(0.0, 0.0)
        return self.controller.command(pose, self.tracker.target, self.sim.config.control_period)

    def run(self) -> dict[str, Any]:
        """Drive until the last waypoint, a collision, being stuck, or the scenario duration."""
        sim, mission = self.sim, self.mission
        period = sim.config.control_period
        ticks = int(math.ceil(self.scenario.duration / period - 1e-9))
        window = deque(maxlen=max(2, int(round(mission.stuck_time_s / period)) + 1))
        truth = sim.ground_truth()
        distance, reason, success = 0.0, "timeout", False
        try:  # Ctrl-C ends the run cleanly: outputs are still written, reason `interrupted`
            for tick in tqdm(
                range(ticks), desc=self.scenario.name, unit="tick", leave=False, disable=None
            ):
                command = self._command()
                self._log(tick, truth, command)
                if self.tracker is not None and self.tracker.finished:
                    reason, success = "all waypoints reached", True
                    break
                for name, measurement in sim.step(command):
                    if name == "gnss":
                        self._on_fix(measurement)
                    elif name == "imu":
                        self.estimate.imu = measurement
                    self._on_measurement(name, measurement)
                    self.recorder.log_measurement(name, measurement)
                previous, truth = truth, sim.ground_truth()
                distance += math.hypot(truth.x - previous.x, truth.y - previous.y)
                window.append((truth.x, truth.y))
                if sim.collisions:
                    event = sim.collisions[0]
                    reason = f"collision with {event.obstacle_class} ({event.obstacle_geom})"
                    break
                if len(window) == window.maxlen and _moved(window) < mission.stuck_distance_m:
                    reason = (
                        f"stuck: moved less than {mission.stuck_distance_m:g} m "
                        f"in {mission.stuck_time_s:g} s"
                    )
                    break
            else:
                self._log(ticks, truth, Twist(0.0, 0.0))
        except KeyboardInterrupt:
            reason, success = "interrupted", False
        self.suite.close()
        return {
            "success": success,
            "reason": reason,
            "distance_m": distance,
            "waypoints_total": 0 if self.route is None else len(self.route.waypoints),
            "waypoints_reached": 0 if self.tracker is None else int(self.tracker.target_index),
            "xte_mean_m": self.statistics.mean if self.statistics.count else None,
            "xte_max_m": self.statistics.maximum if self.statistics.count else None,
        }

    def _log(self, tick: int, truth: GroundTruth, command: Twist) -> None:
        xte, index = math.nan, -1
        if self.tracker is not None:
            xte = self.tracker.cross_track_error(truth.x, truth.y)
            self.statistics.add(xte)
            index = min(self.tracker.target_index, len(self.route.waypoints) - 1)
        estimate = self.estimate
        log_tick(
            self.recorder,
            self.trajectory,
            self.sim,
            truth,
            command,
            tick,
            xte=xte,
            target_index=index,
            est_x=estimate.x,
            est_y=estimate.y,
            est_yaw=estimate.yaw,
        )
        self.recorder.log_scalar("plots/xte", xte)


def _moved(window: deque) -> float:
    first, last = np.asarray(window[0]), np.asarray(window[-1])
    points = np.asarray(window)
    return float(max(np.hypot(*(last - first)), np.max(np.hypot(*(points - first).T))))


def check_inside_world(waypoints: np.ndarray, world) -> None:
    """InputError naming the first waypoint outside the world."""
    for index, (x, y) in enumerate(np.asarray(waypoints)):
        if not world.contains(float(x), float(y), margin=0.5):
            half_x, half_y = world.half_extent
            raise InputError(
                f"mission.route: waypoint {index} at ({x:.2f}, {y:.2f}) m is outside the world "
                f"(|x| <= {half_x:g}, |y| <= {half_y:g})"
            )


def run_mission(
    scenario,
    out_dir: Path,
    record: bool = True,
    route_from_fix: Callable[[float, float], Route] | None = None,
    log_static: Callable[[RerunRecorder], None] | None = None,
    make_mission: Callable[..., WaypointMission] | None = None,
):
    """Build the world, run the scenario's waypoint mission, write the outputs.

    log_static: adds the caller's own static content (e.g. the road map) to the recording."""
    wall_start = time.perf_counter()
    sim = Simulation(
        build_world(scenario.world), scenario.simulation, scenario.drive, scenario.start
    )
    recorder = RerunRecorder(None, "")  # replaced once the mission validated its route
    if make_mission is None:
        mission = WaypointMission(scenario, sim, recorder, route_from_fix)
    else:
        mission = make_mission(scenario, sim, recorder)
    out_dir.mkdir(parents=True, exist_ok=True)
    mission.recorder = RerunRecorder(
        out_dir / "run.rrd" if record else None, f"{scenario.name}-{scenario.seed}"
    )
    mission.recorder.log_world(sim.model, sim.data, sim.semantics)
    if log_static is not None:
        log_static(mission.recorder)
    if mission.route is not None:
        route = mission.route
        mission.recorder.log_route(route.waypoints, route.latitudes, route.longitudes)
    mission.recorder.set_lidar_mount(sim.model.site("lidar").pos)
    outcome = mission.run()
    if hasattr(mission, "summary"):
        outcome.update(mission.summary())
    wall = time.perf_counter() - wall_start
    metrics = base_metrics(scenario)
    metrics.update(outcome)
    metrics.update(
        sim_time_s=sim.time,
        wall_time_s=wall,
        real_time_factor=sim.time / wall if wall > 0 else 0.0,
        collisions=len(sim.collisions),
        collision_classes=sorted({event.obstacle_class for event in sim.collisions}),
        controller=scenario.controller.type,
        heading=scenario.heading.source,
    )
    mission.trajectory.write(out_dir / "trajectory.csv")
    write_metrics(out_dir / "metrics.json", metrics)
    mission.recorder.close()
    return RunResult(metrics, out_dir)
