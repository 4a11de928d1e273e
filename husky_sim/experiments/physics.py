"""Physics-mode runs for the experiments: the MuJoCo Husky with RTK GNSS and a heading estimator.

`physics_runner` implements the controllers experiment's PhysicsRunner protocol: it drives the
simulated robot through a waypoint path on open grass and returns the per-tick log.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace

import numpy as np

from husky_sim.control.controllers import ControllerConfig
from husky_sim.control.heading import HeadingConfig
from husky_sim.navigation.mission import WaypointPolicy
from husky_sim.navigation.mission_config import MissionConfig
from husky_sim.planning.routes import Route, RouteConfig
from husky_sim.results import RunResult
from husky_sim.runner import Runner
from husky_sim.scenario import WORLDS_DIR, ScenarioConfig
from husky_sim.sensors.lidar_config import LidarConfig
from husky_sim.sensors.sensors_config import SensorsConfig
from husky_sim.sim.simulation import StartPose
from husky_sim.sim.world_config import load_world

NO_LIDAR = SensorsConfig(lidar=LidarConfig(enabled=False))


def mission_log(result: RunResult) -> dict[str, np.ndarray]:
    """The run's trajectory columns as float arrays keyed by name (empty cells NaN)."""
    trajectory = result.trajectory
    return {name: trajectory[name].astype(float) for name in trajectory.dtype.names}


def mission_route(result: RunResult) -> Route | None:
    """The route the mission followed (its last `route` event)."""
    routes = [event.data for event in result.events if event.kind == "route"]
    return routes[-1] if routes else None


def run_physics_mission(scenario: ScenarioConfig) -> RunResult:
    """Run a scenario's waypoint mission without writing files."""
    return Runner(scenario, WaypointPolicy()).run()


def physics_runner(
    path_waypoints: np.ndarray,
    controller_config: ControllerConfig,
    *,
    reach_precision: float,
    advance_when_passed: bool,
    time_limit: float,
    heading: HeadingConfig | None = None,
    seed: int = 0,
) -> Mapping[str, np.ndarray]:
    """Drive `path_waypoints[1:]` from `path_waypoints[0]` (facing row 1) on open grass."""
    path = np.asarray(path_waypoints, dtype=float)
    start_yaw = math.atan2(path[1, 1] - path[0, 1], path[1, 0] - path[0, 0])
    scenario = ScenarioConfig(
        name="controllers-physics",
        seed=seed,
        duration=time_limit,
        world=load_world(WORLDS_DIR / "open_field.yaml"),
        start=StartPose(float(path[0, 0]), float(path[0, 1]), start_yaw),
        mission=MissionConfig(
            route=RouteConfig(waypoints_xy=tuple(map(tuple, path[1:].tolist()))),
            precision=reach_precision,
            advance_when_passed=advance_when_passed,
            stuck_time_s=time_limit,
        ),
        controller=replace(controller_config),
        heading=heading or HeadingConfig(),
        sensors=NO_LIDAR,
    )
    result = run_physics_mission(scenario)
    log = mission_log(result)
    return {
        "t": log["t"],
        "x": log["x"],
        "y": log["y"],
        "yaw": log["yaw"],
        "v": log["v_cmd"],
        "w": log["w_cmd"],
        "target_index": log["target_index"].astype(int) + 1,
        "completed": result.success,
    }
