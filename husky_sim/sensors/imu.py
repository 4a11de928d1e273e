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
    including the reaction to gravity (+9.81 up at rest). The covariance arrays are shared
    between readings and read-only.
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
    """UM7 at the `imu` site; `sample(data)` returns the reading at data.time.

    The Imu owns its generator: it draws its standard normals ahead in blocks (`NormalDraws`),
    the same values in the same order as one draw per use, so the generator's state runs ahead
    of the samples taken. Per sample the arithmetic is on Python floats (three-vectors cost more
    as numpy arrays than as scalars), in the same IEEE operations and order as the vector form.
    """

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
        self._gyro_bias = (config.gyro_bias * rng.standard_normal(3)).tolist()  # rad/s
        self._accel_bias = (config.accel_bias_mg * milli_g * rng.standard_normal(3)).tolist()
        self.yaw_drift_rate = (
            math.radians(config.yaw_drift_deg_per_min) / 60.0 * float(rng.standard_normal())
        )  # rad/s
        self._attitude_state = rng.standard_normal(3).tolist()  # unit-variance Gauss-Markov
        self._draws = NormalDraws(rng)
        self._start_time: float | None = None
        self._last_time: float | None = None
        # The orientation covariance is one of two (static, moving), the rate and acceleration
        # covariances are fixed: arrays shared by all readings, read-only.
        self._attitude_sigma = {
            moving: (
                config.roll_pitch_error_moving if moving else config.roll_pitch_error_static,
                config.roll_pitch_error_moving if moving else config.roll_pitch_error_static,
                config.yaw_error_moving if moving else config.yaw_error_static,
            )
            for moving in (False, True)
        }
        self._orientation_covariance = {
            moving: _read_only(np.diag(np.array(sigma) ** 2))
            for moving, sigma in self._attitude_sigma.items()
        }
        self._rate_covariance = _read_only(np.eye(3) * config.gyro_noise**2)
        self._acceleration_covariance = _read_only(np.eye(3) * self._accel_noise**2)

    @property
    def gyro_bias(self) -> np.ndarray:
        """The gyro bias now (rad/s, site frame), a copy."""
        return np.array(self._gyro_bias)

    @property
    def accel_bias(self) -> np.ndarray:
        """The accelerometer bias now (m/s^2, site frame), a copy."""
        return np.array(self._accel_bias)

    def sample(self, data: mujoco.MjData) -> ImuReading:
        """Noisy reading from the MuJoCo sensors in data.sensordata (computed by mj_step)."""
        config = self.config
        time = float(data.time)
        elapsed = self._advance(time)
        sensordata = data.sensordata
        gx, gy, gz = sensordata[self._gyro].tolist()
        ax, ay, az = sensordata[self._accel].tolist()
        w, x, y, z = sensordata[self._quat].tolist()
        moving = (
            math.sqrt(gx * gx + gy * gy + gz * gz) > config.moving_rate
            or abs(math.sqrt(ax * ax + ay * ay + az * az) - STANDARD_GRAVITY)
            > config.moving_acceleration
        )
        draws = self._draws
        gyro_bias, accel_bias = self._gyro_bias, self._accel_bias
        if elapsed > 0.0:
            root = math.sqrt(elapsed)
            gyro_step, accel_step = config.gyro_bias_walk * root, self._accel_walk * root
            for axis, draw in enumerate(draws.take(3)):
                gyro_bias[axis] += gyro_step * draw
            for axis, draw in enumerate(draws.take(3)):
                accel_bias[axis] += accel_step * draw
        gyro_noise, accel_noise = config.gyro_noise, self._accel_noise
        nx, ny, nz = draws.take(3)
        rate = (
            gx + gyro_bias[0] + gyro_noise * nx,
            gy + gyro_bias[1] + gyro_noise * ny,
            gz + gyro_bias[2] + gyro_noise * nz,
        )
        nx, ny, nz = draws.take(3)
        acceleration = (
            ax + accel_bias[0] + accel_noise * nx,
            ay + accel_bias[1] + accel_noise * ny,
            az + accel_bias[2] + accel_noise * nz,
        )
        sigma = self._attitude_sigma[moving]
        state = self._attitude_state
        roll, pitch, yaw = _euler(w, x, y, z)
        yaw = yaw + sigma[2] * state[2]
        yaw += self.yaw_drift_rate * (time - self._start_time)
        orientation = _quaternion(roll + sigma[0] * state[0], pitch + sigma[1] * state[1], yaw)
        return ImuReading(
            stamp=time,
            orientation=np.array(orientation),
            orientation_covariance=self._orientation_covariance[moving],
            angular_velocity=np.array(rate),
            angular_velocity_covariance=self._rate_covariance,
            linear_acceleration=np.array(acceleration),
            linear_acceleration_covariance=self._acceleration_covariance,
        )

    def _advance(self, time: float) -> float:
        """Step the attitude error to `time`; returns the seconds since the last sample."""
        if self._last_time is None or time < self._last_time:
            self._start_time = time
            self._last_time = time
            return 0.0
        elapsed = time - self._last_time
        decay = math.exp(-elapsed / self.config.attitude_error_time_s)
        spread = math.sqrt(1.0 - decay * decay)
        self._attitude_state = [
            decay * state + spread * draw
            for state, draw in zip(self._attitude_state, self._draws.take(3), strict=True)
        ]
        self._last_time = time
        return elapsed


class NormalDraws:
    """Standard normal draws of `rng`, taken a few at a time but drawn `block` at a time.

    numpy's Generator fills an array in the order of successive calls, so `take(n)` returns the
    values that `rng.standard_normal(n)` would have at this point of the stream.
    """

    def __init__(self, rng: np.random.Generator, block: int = 1500) -> None:
        self.rng = rng
        self.block = block
        self._values: list[float] = []
        self._next = 0

    def take(self, count: int) -> list[float]:
        """The next `count` draws, as Python floats."""
        start, stop = self._next, self._next + count
        if stop > len(self._values):
            fresh = self.rng.standard_normal(max(self.block, count)).tolist()
            self._values = self._values[start:] + fresh
            start, stop = 0, count
        self._next = stop
        return self._values[start:stop]


def _read_only(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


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
    w, x, y, z = (float(value) for value in quaternion)
    return np.array(_euler(w, x, y, z))


def euler_to_quaternion(euler: np.ndarray) -> np.ndarray:
    """(w, x, y, z) unit quaternion of Z-Y-X Euler angles (roll, pitch, yaw), rad."""
    roll, pitch, yaw = (float(value) for value in np.asarray(euler, dtype=np.float64))
    return np.array(_quaternion(roll, pitch, yaw))


def _euler(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """quaternion_to_euler on scalars."""
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def _quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """euler_to_quaternion on scalars."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )
