"""Honest outcomes of a navigation run: every skip checked against the world's ground truth.

A navigator skips a waypoint when it believes the goal is inside an obstacle or cannot reach it
(husky_sim.navigation.navigator). That belief comes from a classified LiDAR cloud; the world
knows better. Each skip is judged on the ground-truth occupancy (husky_sim.sim.occupancy):

    inside_obstacle   the goal lies in an obstacle's footprint
    unreachable       no collision-free path for the robot from where it was to within the
                      mission's precision of the goal
    reachable         a false skip: the goal was free and reachable

A run succeeds only when the route was finished, with no collision, and every skipped waypoint
was truly unreachable (`false_skips` == 0); its reason says what was reached, skipped and
skipped falsely. The benchmark figures navigation papers report come with it: the path-length
ratio (distance driven over the shortest collision-free path through the reachable waypoints,
on the ground truth), the time ratio (mission time over that path at the controller's top
speed) and the minimum clearance between the robot's footprint and any obstacle footprint.

Pure: numpy and an Occupancy; the runner (husky_sim.runner) calls `judge` when a navigator
run ends.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from husky_sim.sim.occupancy import ROBOT_RADIUS, Occupancy

INSIDE, UNREACHABLE, REACHABLE = "inside_obstacle", "unreachable", "reachable"


@dataclass(frozen=True)
class Footprint:
    """The robot's outline in its base frame (m): x from `back` to `front`, y from `right`
    to `left` (read from its geoms, husky_sim.sim.occupancy.robot_footprint)."""

    back: float
    front: float
    right: float
    left: float

    def outline(self, spacing: float = 0.1) -> np.ndarray:
        """Points (N, 2) along the rectangle's edge, at most `spacing` m apart."""
        corners = np.array(
            [
                [self.back, self.right],
                [self.front, self.right],
                [self.front, self.left],
                [self.back, self.left],
                [self.back, self.right],
            ]
        )
        points = []
        for a, b in zip(corners[:-1], corners[1:], strict=True):
            count = max(1, int(math.ceil(math.hypot(*(b - a)) / spacing)))
            points.append(a + np.linspace(0.0, 1.0, count, endpoint=False)[:, None] * (b - a))
        return np.vstack(points)


@dataclass(frozen=True)
class Judgement:
    """What `judge` found: the fields it sets in metrics.json."""

    skips: tuple[Mapping[str, Any], ...]
    false_skips: int
    success: bool
    reason: str
    shortest_path_m: float | None
    path_length_ratio: float | None
    time_ratio: float | None
    min_clearance_m: float | None

    def fields(self) -> dict[str, Any]:
        return {
            "skips": self.skips,
            "false_skips": self.false_skips,
            "success": self.success,
            "reason": self.reason,
            "shortest_path_m": self.shortest_path_m,
            "path_length_ratio": self.path_length_ratio,
            "time_ratio": self.time_ratio,
            "min_clearance_m": self.min_clearance_m,
        }


def judge(
    occupancy: Occupancy,
    waypoints: np.ndarray,
    start: tuple[float, float],
    trajectory: np.ndarray,
    skips: Sequence[Mapping[str, Any]],
    *,
    finished: bool,
    success: bool,
    reason: str,
    reached: int,
    distance_m: float,
    precision_m: float,
    top_speed: float,
    footprint: Footprint,
    mission_time_s: float,
) -> Judgement:
    """Judge a navigator run.

    waypoints (K, 2) m; start: where the mission began; trajectory: rows with `t`, `x`, `y`,
    `yaw` (ground truth); skips: the navigator's records ({"waypoint": 1-based, "t", "why"});
    finished: the route ended (every waypoint reached or skipped); success / reason: the
    runner's verdict before this judgement (a collision or a stall already failed the run);
    reached: waypoints reached; distance_m: driven; precision_m: how near counts as reached;
    top_speed: the controller's v_max (m/s); mission_time_s: sim time of the run.
    """
    waypoints = np.asarray(waypoints, dtype=float).reshape(-1, 2)
    judged = tuple(
        _judge_skip(occupancy, waypoints, start, trajectory, skip, precision_m) for skip in skips
    )
    false_skips = sum(1 for skip in judged if skip["truth"] == REACHABLE)
    summary = _summary(len(waypoints), reached, judged)
    if success and false_skips:
        success = False
    if not judged:  # nothing to judge: the runner's words stand (`timeout`, `collision ...`)
        text = reason
    elif finished and success:
        text = f"all reachable waypoints reached: {summary}"
    elif finished:
        text = summary
    else:
        text = f"{reason}; {summary}" if reason else summary
    shortest = None
    ratio = time_ratio = None
    if finished:
        unreachable = {int(skip["waypoint"]) for skip in judged if skip["truth"] != REACHABLE}
        shortest = _route_length(occupancy, start, waypoints, unreachable, precision_m)
        if math.isfinite(shortest) and shortest > 0:
            ratio = distance_m / shortest
            if top_speed > 0:
                time_ratio = mission_time_s / (shortest / top_speed)
        else:
            shortest = None
    return Judgement(
        skips=judged,
        false_skips=false_skips,
        success=success,
        reason=text,
        shortest_path_m=shortest,
        path_length_ratio=ratio,
        time_ratio=time_ratio,
        min_clearance_m=_finite(min_clearance(occupancy, trajectory, footprint)),
    )


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def _judge_skip(
    occupancy: Occupancy,
    waypoints: np.ndarray,
    start: tuple[float, float],
    trajectory: np.ndarray,
    skip: Mapping[str, Any],
    precision_m: float,
) -> dict[str, Any]:
    """The skip record with `truth` (INSIDE / UNREACHABLE / REACHABLE) and `false` added."""
    number = int(skip["waypoint"])
    goal = tuple(waypoints[number - 1])
    where = position_at(trajectory, float(skip["t"]), start)
    if occupancy.occupied_at(*goal):
        truth = INSIDE
    elif occupancy.reachable(where, goal, ROBOT_RADIUS, precision_m) or (
        # A robot wedged against an obstacle (no free cell near it) is judged from the start.
        not occupancy.free_near(where)
        and occupancy.reachable(start, goal, ROBOT_RADIUS, precision_m)
    ):
        truth = REACHABLE
    else:
        truth = UNREACHABLE
    return {**skip, "truth": truth, "false": truth == REACHABLE}


def position_at(trajectory: np.ndarray, t: float, default: tuple[float, float]) -> tuple:
    """The true (x, y) m of the last trajectory row at or before `t` (default if none)."""
    if len(trajectory) == 0:
        return default
    index = int(np.searchsorted(trajectory["t"], t + 1e-9, side="right")) - 1
    if index < 0:
        return default
    return float(trajectory["x"][index]), float(trajectory["y"][index])


def _summary(total: int, reached: int, skips: Sequence[Mapping[str, Any]]) -> str:
    """'5 of 6 waypoints reached, 1 skipped (waypoint 4: unreachable)'-style words."""
    text = f"{reached} of {total} waypoints reached"
    if not skips:
        return text
    parts = []
    for skip in skips:
        truth = skip["truth"]
        label = "FALSE SKIP, reachable" if truth == REACHABLE else truth.replace("_", " ")
        parts.append(f"waypoint {skip['waypoint']}: {label} ({skip.get('why', '')})")
    false_skips = sum(1 for skip in skips if skip["truth"] == REACHABLE)
    text += f", {len(skips)} skipped, {false_skips} false skip{'s' if false_skips != 1 else ''}"
    return f"{text} [{'; '.join(parts)}]"


def _route_length(
    occupancy: Occupancy,
    start: tuple[float, float],
    waypoints: np.ndarray,
    unreachable: set[int],
    precision_m: float,
) -> float:
    """Shortest collision-free length (m) from `start` through the waypoints in order, leaving
    out the truly unreachable ones (1-based numbers); each leg ends at the point nearest its
    goal that the robot's centre can reach."""
    total = 0.0
    here = tuple(start)
    for number, goal in enumerate(waypoints, start=1):
        if number in unreachable:
            continue
        path = occupancy.shortest_path(here, tuple(goal), ROBOT_RADIUS, precision_m)
        if path is None:
            return math.inf
        total += float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
        here = tuple(path[-1])
    return total


def min_clearance(occupancy: Occupancy, trajectory: np.ndarray, footprint: Footprint) -> float:
    """The smallest distance (m) between the robot's outline, at every trajectory pose, and
    any obstacle footprint (None-free: inf in a world without obstacles)."""
    if len(trajectory) == 0:
        return math.inf
    outline = footprint.outline()
    cos, sin = np.cos(trajectory["yaw"]), np.sin(trajectory["yaw"])
    x = trajectory["x"][:, None] + cos[:, None] * outline[:, 0] - sin[:, None] * outline[:, 1]
    y = trajectory["y"][:, None] + sin[:, None] * outline[:, 0] + cos[:, None] * outline[:, 1]
    points = np.column_stack([x.ravel(), y.ravel()])
    finite = np.isfinite(points).all(axis=1)
    if not finite.any():
        return math.inf
    return float(occupancy.clearance(points[finite]).min())
