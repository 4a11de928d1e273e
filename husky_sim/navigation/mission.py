"""The waypoint mission as a policy: pose estimate -> waypoint tracker -> controller -> Twist.

The robot sees only its sensors: the runner's pose estimator (GNSS position moved to the body
centre, heading from the configured estimator) gives `Observation.estimate`; the policy stops
while that estimate is older than `mission.fix_timeout_s` and resumes when fixes return. The
cross-track error is scored on the ground-truth body position against the tracker's current
segment (thesis eq. 5.10) through `score`, which never changes what the policy does.

Pure: imports nothing from MuJoCo or husky_sim.sim (see husky_sim.policy).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from husky_sim.control.controllers import Controller, make_controller
from husky_sim.control.tracking import CrossTrackStatistics, WaypointTracker
from husky_sim.errors import InputError
from husky_sim.navigation.mission_config import MissionConfig
from husky_sim.planning.routes import Route, load_route
from husky_sim.policy import Action, BasePolicy, Event, Observation, PolicyContext
from husky_sim.types import Pose2D, Twist


class WaypointPolicy(BasePolicy):
    """Follow the scenario's route (`mission` section) with its controller; done at the end.

    route_from_fix: plan the route from the first valid position estimate (x, y m) instead of
    loading the scenario's route (goal-directed runs: `husky-sim goto`).
    """

    def __init__(self, route_from_fix: Callable[[float, float], Route] | None = None) -> None:
        self._route_from_fix = route_from_fix

    def reset(self, context: PolicyContext) -> None:
        super().reset(context)
        scenario = context.scenario
        if scenario.mission is None:
            raise InputError("mission: a waypoint policy needs a mission (its route), got none")
        if not scenario.sensors.gnss.enabled:
            raise InputError("sensors.gnss.enabled: a waypoint mission needs the GNSS")
        self.mission: MissionConfig = scenario.mission
        self.statistics = CrossTrackStatistics()
        self.route: Route | None = None
        self.tracker: WaypointTracker | None = None
        self.controller: Controller | None = None
        # This tick's events as (kind, text, data), stamped with its time when it is answered
        # (the route set here is recorded at the first tick).
        self._events: list[tuple[str, str, Any]] = []
        self._now = 0.0  # s, the time of the tick being answered
        if self._route_from_fix is None:
            start = (scenario.start.x, scenario.start.y)
            base_dir = scenario.base_dir or None
            self._set_route(load_route(self.mission.route, context.frame, start, base_dir), start)

    # --- the tick ---------------------------------------------------------------------------
    def act(self, observation: Observation) -> Action:
        """The command for the next control period; done once the last waypoint is reached."""
        self._now = observation.t
        self._observe(observation)
        twist = self._command(observation)
        done = self.tracker is not None and self.tracker.finished
        events = tuple(Event(observation.t, *event) for event in self._events)
        self._events = []
        return Action(twist, events, done)

    def _observe(self, observation: Observation) -> None:
        """Subclasses take the measurements they need (the navigator keeps the LiDAR sweep)."""

    def _command(self, observation: Observation) -> Twist:
        estimate = observation.estimate
        if not estimate.valid(observation.t, self.mission.fix_timeout_s):
            return Twist(0.0, 0.0)
        if self.tracker is None:  # goal-directed: plan from the first fix
            self._set_route(self._route_from_fix(estimate.x, estimate.y), (estimate.x, estimate.y))
        if self.tracker.finished:
            return Twist(0.0, 0.0)
        pose = Pose2D(estimate.x, estimate.y, estimate.yaw)
        self.tracker.update(pose.x, pose.y)
        if self.tracker.finished:
            return Twist(0.0, 0.0)
        return self.controller.command(pose, self.tracker.target, self.context.control_period_s)

    def _set_route(self, route: Route, start_xy: tuple[float, float]) -> None:
        check_inside_world(route.waypoints, self.context.scenario.world)
        self.route = route
        self.tracker = WaypointTracker(
            route.waypoints, start_xy, self.mission.precision, self.mission.advance_when_passed
        )
        path = np.vstack([start_xy, route.waypoints])
        self.controller = make_controller(self.context.scenario.controller, path)
        self._emit("route", data=route)

    def _emit(self, kind: str, text: str = "", data: Any = None) -> None:
        """An event of the tick being answered (see husky_sim.policy.Event for the kinds)."""
        self._events.append((kind, text, data))

    # --- scoring and the outcome --------------------------------------------------------------
    def score(self, x: float, y: float) -> dict[str, float]:
        """xte: cross-track error (m) of the true body position (x, y m) on the current
        segment (NaN before a route); target_index: the current waypoint (-1 before a route).
        Each call adds the error to the run's statistics (one call per trajectory row)."""
        if self.tracker is None:
            return {"xte": math.nan, "target_index": -1}
        xte = self.tracker.cross_track_error(x, y)
        self.statistics.add(xte)
        index = min(self.tracker.target_index, len(self.route.waypoints) - 1)
        return {"xte": xte, "target_index": index}

    def outcome(self) -> dict[str, Any]:
        """waypoints_total, waypoints_reached, xte_mean_m and xte_max_m (None before a score)."""
        statistics = self.statistics
        return {
            "waypoints_total": 0 if self.route is None else len(self.route.waypoints),
            "waypoints_reached": 0 if self.tracker is None else int(self.tracker.target_index),
            "xte_mean_m": statistics.mean if statistics.count else None,
            "xte_max_m": statistics.maximum if statistics.count else None,
        }


def check_inside_world(waypoints: np.ndarray, world) -> None:
    """InputError naming the first waypoint outside the world (a WorldConfig: `contains`,
    `half_extent`), 0.5 m margin."""
    for index, (x, y) in enumerate(np.asarray(waypoints)):
        if not world.contains(float(x), float(y), margin=0.5):
            half_x, half_y = world.half_extent
            raise InputError(
                f"mission.route: waypoint {index} at ({x:.2f}, {y:.2f}) m is outside the world "
                f"(|x| <= {half_x:g}, |y| <= {half_y:g})"
            )
