"""Small value types shared by the controllers, heading estimators and trackers.

Frames: `Pose2D` is a planar pose in the local ENU world frame (x east, y north, metres; yaw
counter-clockwise from east, radians). `Twist` is a body-frame command (v forward m/s, w yaw rate
rad/s, counter-clockwise positive), the Husky's `cmd_vel` (linear.x, angular.z).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Pose2D:
    """Planar pose: x, y in metres (local ENU), yaw in radians (0 = east, CCW positive)."""

    x: float
    y: float
    yaw: float


@dataclass(frozen=True)
class Twist:
    """Velocity command: v forward speed (m/s), w yaw rate (rad/s, CCW positive), body frame."""

    v: float = 0.0
    w: float = 0.0


def wrap_angle(angle: float) -> float:
    """Wrap an angle in radians to [-pi, pi) (the thesis' ((a + pi) mod 2pi) - pi).

    Angles already in range come back unchanged (no rounding from the modulo).
    """
    if -math.pi <= angle < math.pi:
        return angle
    wrapped = (angle + math.pi) % (2.0 * math.pi) - math.pi
    return wrapped if wrapped < math.pi else -math.pi
