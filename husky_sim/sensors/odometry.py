"""The Husky's wheel odometry from its drive encoders -> `OdometryReading`.

Each side of the A200 is one motor driving its two wheels through a chain, read by a quadrature
encoder (78,000 pulses per metre on the datasheet). The sensor reads the wheel joints' angles
(MuJoCo qpos: the physics' own wheel turns, so slip and skid show as they would on the robot),
turns each side's mean angle into metres at the configured wheel radius, scaled by a per-run
radius error (tyre pressure and wear: `radius_error`, 1-sigma), and counts whole encoder pulses.
A reading is the distance each side has rolled since the run began and the speeds over the last
sample period, as the diff-drive controller publishes them (nav_msgs/Odometry's twist):
forward speed (m/s) and the yaw rate the track width implies (rad/s; skid-steer turns make it
a poor yaw rate, which is why the estimator takes the yaw from the gyro and only the distance
from the wheels).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from husky_sim.config import constrained
from husky_sim.errors import InputError


@dataclass(frozen=True)
class OdometryConfig:
    """YAML section `odometry`: the drive encoders, sampled at `rate_hz`."""

    enabled: bool = constrained(True)
    rate_hz: float = constrained(50.0, positive=True, max=500.0)
    latency_s: float = constrained(0.0, nonnegative=True)
    left_joints: tuple[str, ...] = constrained(("front_left_wheel", "rear_left_wheel"))
    right_joints: tuple[str, ...] = constrained(("front_right_wheel", "rear_right_wheel"))
    wheel_radius_m: float = constrained(0.1651, positive=True)
    # The skid-steer's effective track for the yaw rate: the 0.555 m wheel separation times
    # 1.875 (husky_control's multiplier; 1.88 measured on a rough course here).
    track_m: float = constrained(1.04, positive=True)
    pulses_per_m: float = constrained(78000.0, nonnegative=True)  # 0: no quantisation
    radius_error: float = constrained(0.01, min=0.0, max=0.2)  # 1-sigma share, drawn per run

    def __post_init__(self) -> None:
        for field_name in ("left_joints", "right_joints"):
            if not getattr(self, field_name):
                raise InputError(f"{field_name}: expected at least one wheel joint, got []")


@dataclass(frozen=True)
class OdometryReading:
    """One sample. left_m, right_m: the distance each side has rolled since the run began (m,
    whole encoder pulses); linear_velocity (m/s, forward) and angular_velocity (rad/s) over the
    period since the previous sample (zero at the first)."""

    stamp: float
    left_m: float
    right_m: float
    linear_velocity: float
    angular_velocity: float
    frame_id: str = "base_link"

    @property
    def distance_m(self) -> float:
        """The distance the body centre has rolled since the run began (m)."""
        return 0.5 * (self.left_m + self.right_m)


class WheelOdometry:
    """The drive encoders; `sample(data)` returns the reading at data.time. `data`: the state
    the distances count from (the settled start; None: the first sample's)."""

    def __init__(
        self,
        config: OdometryConfig,
        model: mujoco.MjModel,
        rng: np.random.Generator,
        data: mujoco.MjData | None = None,
    ) -> None:
        self.config = config
        self._left = _qpos_addresses(model, config.left_joints, "left_joints")
        self._right = _qpos_addresses(model, config.right_joints, "right_joints")
        self.radius_scale = 1.0 + config.radius_error * float(rng.standard_normal())
        self._metres_per_rad = config.wheel_radius_m * self.radius_scale
        self._origin = None if data is None else self._angles(data)
        self._previous: OdometryReading | None = None

    def _angles(self, data: mujoco.MjData) -> tuple[float, float]:
        """The mean wheel angle (rad) of the left and of the right side."""
        qpos = data.qpos
        left = sum(float(qpos[address]) for address in self._left) / len(self._left)
        right = sum(float(qpos[address]) for address in self._right) / len(self._right)
        return left, right

    def sample(self, data: mujoco.MjData) -> OdometryReading:
        left, right = self._angles(data)
        if self._origin is None:
            self._origin = (left, right)
        left_m = self._counted((left - self._origin[0]) * self._metres_per_rad)
        right_m = self._counted((right - self._origin[1]) * self._metres_per_rad)
        stamp = float(data.time)
        previous = self._previous
        v = w = 0.0
        if previous is not None and stamp > previous.stamp:
            dt = stamp - previous.stamp
            d_left, d_right = left_m - previous.left_m, right_m - previous.right_m
            v = 0.5 * (d_left + d_right) / dt
            w = (d_right - d_left) / (self.config.track_m * dt)
        reading = OdometryReading(stamp, left_m, right_m, v, w)
        self._previous = reading
        return reading

    def _counted(self, metres: float) -> float:
        """`metres` in whole encoder pulses (toward zero)."""
        pulses = self.config.pulses_per_m
        if pulses <= 0:
            return metres
        return math.trunc(metres * pulses) / pulses


def _qpos_addresses(model: mujoco.MjModel, joints: tuple[str, ...], field_name: str) -> list[int]:
    addresses = []
    for name in joints:
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if joint < 0:
            raise InputError(f"odometry.{field_name}: no joint named {name!r} in the model")
        if model.jnt_type[joint] != mujoco.mjtJoint.mjJNT_HINGE:
            raise InputError(f"odometry.{field_name}: joint {name!r} is not a hinge (a wheel)")
        addresses.append(int(model.jnt_qposadr[joint]))
    return addresses
