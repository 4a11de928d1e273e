"""The `mission` section of a scenario (kept apart so configs load without the simulator)."""

from __future__ import annotations

from dataclasses import dataclass

from husky_sim.config import constrained
from husky_sim.planning.routes import RouteConfig


@dataclass(frozen=True)
class MissionConfig:
    """The `mission` section: a route of waypoints and when the mission ends.

    precision: reach radius (m). stuck_time_s / stuck_distance_m: failure when the robot moves
    less than stuck_distance_m in stuck_time_s. fix_timeout_s: stop when the last GNSS fix is
    older than this (NO_FIX or an outage) and resume when fixes return.
    """

    route: RouteConfig = RouteConfig()
    precision: float = constrained(0.5, positive=True)
    advance_when_passed: bool = False
    stuck_time_s: float = constrained(20.0, positive=True)
    stuck_distance_m: float = constrained(0.3, positive=True)
    fix_timeout_s: float = constrained(0.5, positive=True)
