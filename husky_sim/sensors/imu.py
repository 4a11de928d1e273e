"""Redshift Labs UM7 IMU/AHRS from MuJoCo gyro, accelerometer and framequat sensors -> `ImuReading`.

The three MuJoCo sensors sit on the `imu` site (found by type and site, e.g. `imu_gyro`,
`imu_accelerometer`, `imu_orientation`). Readings are in the site frame; the orientation is the
site's attitude in the world (ENU) frame as a (w, x, y, z) quaternion, as MuJoCo writes it.

Error model: gyro and accelerometer white noise per sample plus a bias that starts random and
walks (random walk per sqrt(second)); the EKF attitude carries Gauss-Markov roll/pitch/yaw
errors whose size switches between the UM7's static and moving figures (1-sigma = a third of
the sheet's bound), and the yaw also drifts at a constant rate drawn once per run: the reason
the thesis steered on GNSS heading instead of IMU yaw.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from husky_sim.config import constrained
from husky_sim.errors import InputError

STANDARD_GRAVITY = 9.80665  # m/s^2, to convert milli-g


@dataclass(frozen=True)
class ImuConfig:
    """YAML section `imu`. Degree-based fields are degrees (per s) in YAML, radians here."""

    enabled: bool = constrained(True)
    rate_hz: float = constrained(100.0, positive=True, max=500.0)
    latency_s: float = constrained(0.0, nonnegative=True)
    site: str = constrained("imu")
    gyro_noise: float = constrained(math.radians(0.06), unit="deg", nonnegative=True)  # /s
    gyro_bias: float = constrained(math.radians(0.05), unit="deg", nonnegative=True)  # /s
    gyro_bias_walk: float = constrained(math.radians(0.002), unit="deg", nonnegative=True)
    accel_noise_mg: float = constrained(4.0, nonnegative=True)
    accel_bias_mg: float = constrained(2.0, nonnegative=True)
    accel_bias_walk_mg: float = constrained(0.05, nonnegative=True)  # mg / sqrt(s)
    roll_pitch_error_static: float = constrained(math.radians(1.0 / 3.0), unit="deg", min=0.0)
    roll_pitch_error_moving: float = constrained(math.radians(1.0), unit="deg", min=0.0)
    yaw_error_static: float = constrained(math.radians(1.0), unit="deg", min=0.0)
    yaw_error_moving: float = constrained(math.radians(5.0 / 3.0), unit="deg", min=0.0)
    attitude_error_time_s: float = constrained(5.0, positive=True)
    yaw_drift_deg_per_min: float = constrained(0.3, nonnegative=True)  # 1-sigma drift rate
    moving_rate: float = constrained(0.05, nonnegative=True)  # rad/s: above counts as moving
    moving_acceleration: float = constrained(0.3, nonnegative=True)  # m/s^2 off gravity


@dataclass(frozen=True)
class ImuReading:
    """One sample (like sensor_msgs/Imu). Covariances are 3x3, diagonal.

    orientation: (w, x, y, z), world-from-site; orientation_covariance over roll, pitch, yaw
    (rad^2). angular_velocity: rad/s, site frame. linear_acceleration: m/s^2, site frame,
    including the reaction to gravity (+9.81 up at rest).
    """

    stamp: float
    orientation: np.ndarray
    orientation_covariance: np.ndarray
    angular_velocity: np.ndarray
    angular_velocity_covariance: np.ndarray
    linear_acceleration: np.ndarray
    linear_acceleration_covariance: np.ndarray
    frame_id: str = "imu"

    def roll_pitch_yaw(self) -> np.ndarray:
        """Orientation as Z-Y-X Euler angles (roll, pitch, yaw), rad."""
        return quaternion_to_euler(self.orientation)


class Imu:
    """UM7 at the `imu` site; `sample(data)` returns the reading at data.time."""

    def __init__(self, config: ImuConfig, model: mujoco.MjModel, rng: np.random.Generator) -> None:
        self.config = config
        self.rng = rng
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, config.site)
        if site < 0:
            raise InputError(f"imu.site: no site named {config.site!r} in the model")
        self._gyro = _sensor_slice(model, mujoco.mjtSensor.mjSENS_GYRO, site, config.site)
        self._accel = _sensor_slice(model, mujoco.mjtSensor.mjSENS_ACCELEROMETER, site, config.site)
        self._quat = _sensor_slice(model, mujoco.mjtSensor.mjSENS_FRAMEQUAT, site, config.site)
        milli_g = 1e-3 * STANDARD_GRAVITY
        self._accel_noise = config.accel_noise_mg * milli_g
        self._accel_walk = config.accel_bias_walk_mg * milli_g
        self.gyro_bias = config.gyro_bias * rng.standard_normal(3)  # rad/s
        self.accel_bias = config.accel_bias_mg * milli_g * rng.standard_normal(3)  # m/s^2
        self.yaw_drift_rate = (
            math.radians(config.yaw_drift_deg_per_min) / 60.0 * float(rng.standard_normal())
        )  # rad/s
        self._attitude_state = rng.standard_normal(3)  # unit-variance Gauss-Markov
        self._start_time: float | None = None
        self._last_time: float | None = None

    def sample(self, data: mujoco.MjData) -> ImuReading:
        """Noisy reading from the MuJoCo sensors in data.sensordata (computed by mj_step)."""
        config = self.config
        time = float(data.time)
        elapsed = self._advance(time)
        rate = data.sensordata[self._gyro].copy()
        acceleration = data.sensordata[self._accel].copy()
        orientation = data.sensordata[self._quat].copy()
        moving = (
            np.linalg.norm(rate) > config.moving_rate
            or abs(np.linalg.norm(acceleration) - STANDARD_GRAVITY) > config.moving_acceleration
        )
        if elapsed > 0.0:
            root = math.sqrt(elapsed)
            self.gyro_bias += config.gyro_bias_walk * root * self.rng.standard_normal(3)
            self.accel_bias += self._accel_walk * root * self.rng.standard_normal(3)
        gyro_noise = config.gyro_noise * self.rng.standard_normal(3)
        accel_noise = self._accel_noise * self.rng.standard_normal(3)
        roll_pitch = config.roll_pitch_error_moving if moving else config.roll_pitch_error_static
        yaw = config.yaw_error_moving if moving else config.yaw_error_static
        attitude_sigma = np.array([roll_pitch, roll_pitch, yaw])
        euler = quaternion_to_euler(orientation) + attitude_sigma * self._attitude_state
        euler[2] += self.yaw_drift_rate * (time - self._start_time)
        gyro_variance = config.gyro_noise**2
        accel_variance = self._accel_noise**2
        return ImuReading(
            stamp=time,
            orientation=euler_to_quaternion(euler),
            orientation_covariance=np.diag(attitude_sigma**2),
            angular_velocity=rate + self.gyro_bias + gyro_noise,
            angular_velocity_covariance=np.eye(3) * gyro_variance,
            linear_acceleration=acceleration + self.accel_bias + accel_noise,
            linear_acceleration_covariance=np.eye(3) * accel_variance,
        )

    def _advance(self, time: float) -> float:
        """Step the attitude error to `time`; returns the seconds since the last sample."""
        if self._last_time is None or time < self._last_time:
            self._start_time = time
            self._last_time = time
            return 0.0
        elapsed = time - self._last_time
        decay = math.exp(-elapsed / self.config.attitude_error_time_s)
        self._attitude_state = decay * self._attitude_state + math.sqrt(
            1.0 - decay * decay
        ) * self.rng.standard_normal(3)
        self._last_time = time
        return elapsed


def _sensor_slice(model: mujoco.MjModel, kind: mujoco.mjtSensor, site: int, name: str) -> slice:
    """sensordata slice of the first sensor of `kind` attached to `site`."""
    for sensor in range(model.nsensor):
        if (
            model.sensor_type[sensor] == kind
            and model.sensor_objtype[sensor] == mujoco.mjtObj.mjOBJ_SITE
            and model.sensor_objid[sensor] == site
        ):
            start = int(model.sensor_adr[sensor])
            return slice(start, start + int(model.sensor_dim[sensor]))
    label = kind.name.removeprefix("mjSENS_").lower()
    raise InputError(f"imu.site: the model has no {label} sensor on site {name!r}")


def quaternion_to_euler(quaternion: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) rad, Z-Y-X convention, of a (w, x, y, z) unit quaternion."""
    w, x, y, z = quaternion
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.array([roll, pitch, yaw])


def euler_to_quaternion(euler: np.ndarray) -> np.ndarray:
    """(w, x, y, z) unit quaternion of Z-Y-X Euler angles (roll, pitch, yaw), rad."""
    half_roll, half_pitch, half_yaw = 0.5 * np.asarray(euler, dtype=np.float64)
    cr, sr = math.cos(half_roll), math.sin(half_roll)
    cp, sp = math.cos(half_pitch), math.sin(half_pitch)
    cy, sy = math.cos(half_yaw), math.sin(half_yaw)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )
