"""The Husky A200 model file and its skid-steer drive: Twist -> left/right wheel speeds."""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from husky_sim.config import constrained
from husky_sim.resources import assets_dir
from husky_sim.types import Twist

HUSKY_DIR = assets_dir() / "husky"
HUSKY_XML = HUSKY_DIR / "husky.xml"
SCENE_XML = HUSKY_DIR / "scene.xml"

ROOT_BODY = "base"
LEFT_WHEELS = ("front_left_wheel", "rear_left_wheel")
RIGHT_WHEELS = ("front_right_wheel", "rear_right_wheel")


@dataclass(frozen=True)
class DriveConfig:
    """Skid-steer drive parameters (Clearpath husky_control defaults, thesis Table 4.1).

    `wheel_separation_multiplier` is Clearpath's correction for skid-steer slip: the wheel speed
    difference is computed for an effective track of track * multiplier. With Coulomb friction
    and the Husky's wheelbase/track, rigid-body statics give b^2 / (a^2 + b^2) = 0.536 of the
    no-slip yaw rate in place (a, b half wheelbase and half track), i.e. a multiplier of 1.87.
    """

    wheel_radius: float = constrained(0.1651, positive=True)  # m, Clearpath URDF
    track: float = constrained(0.55, positive=True)  # m, thesis Table 4.1
    wheel_separation_multiplier: float = constrained(1.875, positive=True)
    max_linear_speed: float = constrained(1.0, positive=True)  # m/s
    max_angular_speed: float = constrained(2.0, positive=True)  # rad/s
    max_linear_acceleration: float = constrained(3.0, positive=True)  # m/s^2, husky_control
    max_angular_acceleration: float = constrained(6.0, positive=True)  # rad/s^2, husky_control
    update_rate_hz: float = constrained(50.0, positive=True)  # diff-drive controller rate


class SkidSteerDrive:
    """Turns Twist commands into wheel velocity targets, with speed and acceleration limits."""

    def __init__(self, config: DriveConfig, model: mujoco.MjModel) -> None:
        self.config = config
        self._left = np.array([model.actuator(f"{name}_velocity").id for name in LEFT_WHEELS])
        self._right = np.array([model.actuator(f"{name}_velocity").id for name in RIGHT_WHEELS])
        self._v = 0.0
        self._w = 0.0

    @property
    def period_s(self) -> float:
        """Seconds between drive-controller updates."""
        return 1.0 / self.config.update_rate_hz

    @property
    def current(self) -> Twist:
        """The rate-limited twist the wheels are commanded to now."""
        return Twist(self._v, self._w)

    def reset(self) -> None:
        """Forget the ramp state (robot at rest)."""
        self._v = 0.0
        self._w = 0.0

    def clip(self, twist: Twist) -> Twist:
        """The twist clipped to the speed limits; NaN commands become a stop."""
        config = self.config
        v = twist.v if math.isfinite(twist.v) else 0.0
        w = twist.w if math.isfinite(twist.w) else 0.0
        return Twist(
            _clamp(v, config.max_linear_speed),
            _clamp(w, config.max_angular_speed),
        )

    def wheel_speeds(self, twist: Twist) -> tuple[float, float]:
        """Left and right wheel angular speeds (rad/s) for a twist (differential kinematics)."""
        config = self.config
        separation = config.track * config.wheel_separation_multiplier
        left = (twist.v - twist.w * separation / 2.0) / config.wheel_radius
        right = (twist.v + twist.w * separation / 2.0) / config.wheel_radius
        return left, right

    def apply(self, data: mujoco.MjData, command: Twist) -> None:
        """One drive-controller update: ramp toward `command` and write the wheel targets."""
        config = self.config
        target = self.clip(command)
        dt = self.period_s
        dv = config.max_linear_acceleration * dt
        dw = config.max_angular_acceleration * dt
        self._v += _clamp(target.v - self._v, dv)
        self._w += _clamp(target.w - self._w, dw)
        left, right = self.wheel_speeds(Twist(self._v, self._w))
        data.ctrl[self._left] = left
        data.ctrl[self._right] = right


def _clamp(value: float, limit: float) -> float:
    """value within [-limit, limit]: the drive's per-tick clip on plain floats (np.clip on a
    scalar cost more than the rest of the drive update)."""
    return min(max(float(value), -limit), limit)
