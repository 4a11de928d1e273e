"""Kinematic unicycle model (thesis 4.1) and a closed-loop waypoint-tracking run on it.

This is the Simulink setting of thesis 5.2: exact pose feedback, a command held constant over
each control period (zero-order hold) and the unicycle x' = v cos(yaw), y' = v sin(yaw),
yaw' = w integrated exactly over that period. No physics, no sensors: a reference for the
controllers, and the `kinematic` mode of the `controllers` experiment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from husky_sim.control.controllers import Controller
from husky_sim.control.tracking import WaypointTracker
from husky_sim.types import Pose2D, Twist, wrap_angle


def step_unicycle(pose: Pose2D, twist: Twist, dt: float) -> Pose2D:
    """Pose after holding `twist` for dt seconds (exact arc; a straight line when w is ~0)."""
    heading_change = twist.w * dt
    if abs(heading_change) < 1e-9:
        x = pose.x + twist.v * dt * math.cos(pose.yaw)
        y = pose.y + twist.v * dt * math.sin(pose.yaw)
    else:
        radius = twist.v / twist.w
        x = pose.x + radius * (math.sin(pose.yaw + heading_change) - math.sin(pose.yaw))
        y = pose.y - radius * (math.cos(pose.yaw + heading_change) - math.cos(pose.yaw))
    return Pose2D(x, y, wrap_angle(pose.yaw + heading_change))


@dataclass(frozen=True)
class TrackingRun:
    """Per-tick log of a tracking run (SI units, local ENU) and its outcome.

    t (s), x, y (m), yaw (rad), v (m/s) and w (rad/s) as commanded at that tick,
    cross_track_error (m), target_index (index into the targets; len(targets) when finished).
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    v: np.ndarray
    w: np.ndarray
    cross_track_error: np.ndarray
    target_index: np.ndarray
    completed: bool
    waypoints_reached: int

    @property
    def xte_mean(self) -> float:
        """Mean cross-track error over all ticks (m), thesis eq. 5.10."""
        return float(np.mean(self.cross_track_error)) if len(self.cross_track_error) else 0.0

    @property
    def xte_max(self) -> float:
        """Largest cross-track error (m)."""
        return float(np.max(self.cross_track_error)) if len(self.cross_track_error) else 0.0


def run_kinematic_tracking(
    targets: np.ndarray,
    start: Pose2D,
    controller: Controller,
    *,
    precision: float = 0.10,
    control_period: float = 0.1,
    time_limit: float = 600.0,
    advance_when_passed: bool = False,
) -> TrackingRun:
    """Drive the unicycle from `start` through `targets` ((N, 2) metres) with `controller`.

    Each tick: advance the tracker, log the cross-track error, ask the controller for a command
    and hold it for one control period. Stops when the last target is reached (completed) or
    after `time_limit` seconds of simulated time.
    """
    tracker = WaypointTracker(
        np.asarray(targets, dtype=float),
        start=(start.x, start.y),
        precision=precision,
        advance_when_passed=advance_when_passed,
    )
    controller.reset()
    log: dict[str, list[float]] = {
        name: [] for name in ("t", "x", "y", "yaw", "v", "w", "xte", "target")
    }
    pose = start
    for tick in range(int(math.ceil(time_limit / control_period))):
        tracker.update(pose.x, pose.y)
        if tracker.finished:
            break
        twist = controller.command(pose, tracker.target, control_period)
        row = {
            "t": tick * control_period,
            "x": pose.x,
            "y": pose.y,
            "yaw": pose.yaw,
            "v": twist.v,
            "w": twist.w,
            "xte": tracker.cross_track_error(pose.x, pose.y),
            "target": tracker.target_index,
        }
        for name, value in row.items():
            log[name].append(value)
        pose = step_unicycle(pose, twist, control_period)
    return TrackingRun(
        t=np.asarray(log["t"]),
        x=np.asarray(log["x"]),
        y=np.asarray(log["y"]),
        yaw=np.asarray(log["yaw"]),
        v=np.asarray(log["v"]),
        w=np.asarray(log["w"]),
        cross_track_error=np.asarray(log["xte"]),
        target_index=np.asarray(log["target"], dtype=int),
        completed=tracker.finished,
        waypoints_reached=tracker.target_index,
    )
