"""`husky-sim goto`: name a destination; the robot plans over the OSM roads and drives there.

The robot is placed at the origin (a building's road access point or local X,Y). Once its first
GNSS fix arrives it plans from that fix (Dijkstra over the road graph, snapped to the nearest
road edge), resamples the path to waypoints and follows them with the configured controller —
the thesis' Rviz clicked-point flow without the click.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from husky_sim.errors import InputError
from husky_sim.geo import LocalFrame
from husky_sim.maps.osm import OsmMap, load_osm
from husky_sim.navigation.mission import WaypointPolicy
from husky_sim.navigation.mission_config import MissionConfig
from husky_sim.planning.roadgraph import (
    GlobalPath,
    RoadGraph,
    RoadGraphConfig,
    build_road_graph,
    snap_target,
    write_path_csv,
)
from husky_sim.planning.routes import Route, interpolate_route
from husky_sim.policy import Action, Event, Observation, PolicyContext
from husky_sim.recording.map_plot import plot_map
from husky_sim.resources import worlds_dir
from husky_sim.results import RunResult
from husky_sim.scenario import ScenarioConfig
from husky_sim.sensors.lidar_config import LidarConfig
from husky_sim.sensors.sensors_config import SensorsConfig
from husky_sim.sim.simulation import StartPose
from husky_sim.sim.world_config import WorldConfig, load_world

DEFAULT_WORLD = worlds_dir() / "campus" / "campus.yaml"
SAMPLING_DISTANCE_M = 2.0  # waypoint spacing along the planned path
PRECISION_M = 0.5
PLANNING_SPEED_M_S = 0.15  # for the time budget: the Lyapunov band averages ~0.2 m/s


@dataclass(frozen=True)
class CampusMap:
    """The world's OSM map and its road graph."""

    world: WorldConfig
    osm: OsmMap
    roads: RoadGraph


def load_campus(world_path: str | Path) -> CampusMap:
    """A world YAML that names an OSM extract, with its parsed map and road graph."""
    world = load_world(world_path)
    if not world.osm:
        raise InputError(f"{world_path}: osm: this world has no OSM extract to plan over")
    frame = LocalFrame(world.reference.latitude, world.reference.longitude)
    osm_map = load_osm(Path(world.base_dir) / world.osm, frame)
    return CampusMap(world, osm_map, build_road_graph(osm_map))


def plan_path(campus: CampusMap, origin, goal, max_snap: float) -> GlobalPath:
    """Dijkstra from origin to goal (building names or local (x, y) metres)."""
    start = snap_target(campus.roads, campus.osm, origin, max_snap, "origin")
    end = snap_target(campus.roads, campus.osm, goal, max_snap, "goal")
    return campus.roads.path_between(start, end)


def goto_scenario(campus: CampusMap, origin, goal, max_snap: float, seed: int) -> ScenarioConfig:
    """Where the robot starts (on the road at the origin, facing along the path) and the budget."""
    preview = plan_path(campus, origin, goal, max_snap)
    if preview.length_m < PRECISION_M:
        raise InputError("goal: the goal is where the robot already is (path shorter than 0.5 m)")
    first, second = preview.points_xy[0], preview.points_xy[min(1, len(preview.points_xy) - 1)]
    yaw = math.atan2(second[1] - first[1], second[0] - first[0])
    duration = 120.0 + preview.length_m / PLANNING_SPEED_M_S
    return ScenarioConfig(
        name="goto",
        seed=seed,
        duration=duration,
        world=campus.world,
        start=StartPose(float(first[0]), float(first[1]), yaw),
        mission=MissionConfig(precision=PRECISION_M, stuck_time_s=30.0),
        sensors=SensorsConfig(lidar=LidarConfig(enabled=False)),
    )


class GotoPolicy(WaypointPolicy):
    """The waypoint mission over a route planned on the road graph from the first fix; shows
    the road map (a `map` event) and reports the planned path's length."""

    def __init__(self, campus: CampusMap, goal, max_snap: float) -> None:
        super().__init__(route_from_fix=self._plan_from)
        self.campus = campus
        self.goal = goal
        self.max_snap = max_snap
        self.planned: GlobalPath | None = None
        self._map_shown = False

    def reset(self, context: PolicyContext) -> None:
        self.planned = None
        self._map_shown = False
        super().reset(context)

    def _plan_from(self, x: float, y: float) -> Route:
        campus = self.campus
        path = plan_path(campus, (x, y), self.goal, self.max_snap)
        self.planned = path
        waypoints = interpolate_route(path.points_xy, SAMPLING_DISTANCE_M)
        latitudes, longitudes = campus.osm.frame.to_latlon(waypoints[:, 0], waypoints[:, 1])
        return Route(waypoints[1:], np.asarray(latitudes)[1:], np.asarray(longitudes)[1:])

    def act(self, observation: Observation) -> Action:
        action = super().act(observation)
        if self._map_shown:
            return action
        self._map_shown = True
        shown = Event(observation.t, "map", "road map", self.campus.osm)
        return replace(action, events=(shown, *action.events))

    def outcome(self) -> dict[str, Any]:
        figures = super().outcome()
        if self.planned is not None:
            figures["global_path_length_m"] = self.planned.length_m
        return figures


def run_goto(
    campus: CampusMap,
    origin,
    goal,
    out_dir: Path,
    seed: int = 0,
    record: bool = True,
    max_snap: float = RoadGraphConfig().max_snap_distance_m,
) -> RunResult:
    """Drive from origin to goal; writes the run outputs plus global_path.csv and route.png."""
    from husky_sim.runner import Runner

    out_dir = Path(out_dir)
    scenario = goto_scenario(campus, origin, goal, max_snap, seed)
    policy = GotoPolicy(campus, goal, max_snap)
    result = Runner(scenario, policy, out_dir=out_dir, record=record).run()
    if policy.planned is not None:
        write_path_csv(policy.planned, out_dir / "global_path.csv")
        track = np.column_stack([result.trajectory["x"], result.trajectory["y"]])
        plot_map(
            campus.osm,
            out_dir / "route.png",
            path=policy.planned,
            track_xy=track,
            title=f"goto: planned {policy.planned.length_m:.0f} m, driven track",
        )
    return result
