"""The robot's pose estimate from its sensors: GNSS fixes, wheel odometry, the heading estimator
and the antenna lever arm.

Pure (no MuJoCo, no simulation): the runner feeds it the GNSS fixes, IMU and odometry readings
the policy receives, in the order they arrive, and hands `estimate` to the policy every tick.

Each fix is moved from the antenna to the body centre through the estimated heading and the
IMU's roll and pitch at the fix (the antenna on the Husky's mast is 0.8 m up: a 5 deg tilt on
rough ground moves it 7 cm; a tilt within the AHRS's own error is mostly taken for level). The
heading comes from the configured estimator (husky_sim.control.heading: GNSS course, IMU yaw,
or both fused), fed the fixes with the tilt's share of the lever arm taken out, so that the
mast's sway is no course. Every IMU sample moves the heading on (`predict`: the fused filter
integrates its gyro rate, `imu` takes its yaw); every fix corrects it with its course
(`update`). The position (`position.source`): `fused` (default), a Kalman filter that rolls the
body on with each odometry reading along the heading and corrects it with each body fix by the
fix's covariance (under an RTK-float fix the fixes jump 0.1-0.2 m from one to the next; the
filter keeps a few millimetres of that); `gnss`, the latest body fix, which the lever arm
turns about the antenna between fixes. Frames: local ENU metres, yaw counter-clockwise from
east (rad); the lever arm is in the base frame.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

from husky_sim.config import constrained
from husky_sim.control.heading import HeadingConfig, make_heading_estimator
from husky_sim.policy import Estimate

POSITION_SOURCES = ("gnss", "fused")
_HISTORY_S = 2.0  # how far back odometry is kept for a late fix (s)


@dataclass(frozen=True)
class PositionConfig:
    """YAML section `position`: where the body position comes from.

    source: `gnss`, the latest fix moved to the body (as the thesis did); `fused`, a Kalman
    filter that rolls the position on with the wheel odometry's distance along the estimated
    heading and corrects it with every fix by the fix's covariance (without odometry readings it
    is `gnss`). The rest tune `fused`: slip_std, the odometry's distance error per metre driven
    (the wheels slip and skid; 1.2 +- 0.9 % over 1 s windows measured on a rough course);
    heading_std (rad), the heading's error that turns a metre driven sideways; walk_std
    (m/sqrt(s)), what moves the body without turning its wheels (sway, a push);
    fix_correlated_share, the share of a fix's stated variance that is slow (multipath, the
    float solution's drift: 0.7 for the simulated receiver, correlated over 30-60 s): the
    filter cannot average it away, so the estimate states it in `Estimate.position_std`.
    """

    source: str = constrained("fused", choices=POSITION_SOURCES)
    slip_std: float = constrained(0.03, positive=True)
    heading_std: float = constrained(math.radians(2.0), positive=True, unit="deg")
    walk_std: float = constrained(0.01, positive=True)
    fix_correlated_share: float = constrained(0.7, min=0.0, max=1.0)


class PoseEstimator:
    """GNSS + IMU -> Estimate. lever_arm: the antenna's (x, y) or (x, y, z) offset (m) from the
    body origin in the base frame (RobotGeometry.gnss_antenna); initial_yaw: the heading before
    any fix."""

    def __init__(
        self,
        heading: HeadingConfig,
        lever_arm: tuple[float, ...],
        initial_yaw: float = 0.0,
        position: PositionConfig | None = None,
    ) -> None:
        self._heading = make_heading_estimator(heading, initial_yaw=initial_yaw)
        position = position or PositionConfig()
        self._filter = PositionFilter(position) if position.source == "fused" else None
        # Only the `imu` source reads the IMU's yaw: the others are spared its Euler angles at
        # every sample.
        self._reads_imu_yaw = heading.source == "imu"
        self._arm = (
            float(lever_arm[0]),
            float(lever_arm[1]),
            float(lever_arm[2]) if len(lever_arm) > 2 else 0.0,
        )
        self._imu: Any = None
        self._fix_variance = 0.0  # the latest fix's stated horizontal variance (m^2, trace)
        self._antenna: tuple[float, float] = (math.nan, math.nan)  # the latest valid fix, m
        # The arm's horizontal part (forward, left: m) at that fix's roll and pitch: only the
        # yaw turns it between fixes.
        self._level_arm: tuple[float, float] = self._arm[:2]
        self.estimate = Estimate(yaw=initial_yaw)

    def on_measurement(self, name: str, measurement: Any) -> None:
        """Take a sensor's measurement by sensor name (gnss and imu; others are ignored)."""
        if name == "gnss":
            self.on_fix(measurement)
        elif name == "imu":
            self.on_imu(measurement)
        elif name == "odometry":
            self.on_odometry(measurement)

    def on_odometry(self, reading: Any) -> None:
        """An OdometryReading: the position filter rolls the body on by the distance since the
        previous reading, along the heading between the two (`gnss` position: ignored)."""
        if self._filter is None:
            return
        self._filter.roll(reading.stamp, reading.distance_m, self.estimate.yaw)
        if self._filter.ready:
            self._set(self.estimate.yaw, self.estimate.fix_time)

    def on_imu(self, reading: Any) -> None:
        """An ImuReading (stamp s, angular_velocity rad/s site frame, orientation): the heading
        moves on to its stamp, and the body position (from the same fix) with it."""
        self._imu = reading
        imu_yaw = float(reading.roll_pitch_yaw()[2]) if self._reads_imu_yaw else None
        yaw = self._heading.predict(reading.stamp, imu_yaw, float(reading.angular_velocity[2]))
        if yaw != self.estimate.yaw:
            self._set(yaw, self.estimate.fix_time)

    def on_fix(self, fix: Any) -> None:
        """A NavSatFix: update the heading and move the fix to the body centre. A fix without a
        position (NO_FIX, an outage) leaves the estimate as it was (it ages: Estimate.valid)."""
        if int(fix.status) == 0 or not math.isfinite(
            fix.x
        ):  # FixStatus.NO_FIX (sensors.gnss imports mujoco)
            return
        imu = self._imu
        imu_yaw = imu_rate = None
        tilt = (0.0, 0.0)
        if imu is not None:
            roll, pitch, imu_yaw = (float(angle) for angle in imu.roll_pitch_yaw())
            imu_rate = float(imu.angular_velocity[2])
            attitude = imu.orientation_covariance
            tilt = (_shrunk(roll, attitude[0, 0]), _shrunk(pitch, attitude[1, 1]))
        # The heading's course is the antenna's as if the robot stood level (the same as the
        # body's on a rigid robot that does not turn): the tilt's share of the arm comes off.
        level_arm = _level_arm(self._arm, tilt)
        level = _rotated(self._arm[:2], self.estimate.yaw)
        tilted = _rotated(level_arm, self.estimate.yaw)
        x, y = fix.x - (tilted[0] - level[0]), fix.y - (tilted[1] - level[1])
        covariance = fix.position_covariance
        self._fix_variance = float(covariance[0, 0] + covariance[1, 1])
        horizontal_std = math.sqrt(0.5 * self._fix_variance)
        yaw = self._heading.update(fix.stamp, x, y, imu_yaw, imu_rate, horizontal_std)
        self._antenna, self._level_arm = (fix.x, fix.y), level_arm
        if self._filter is not None:
            arm_x, arm_y = _rotated(level_arm, yaw)
            self._filter.correct(
                fix.stamp,
                fix.x - arm_x,
                fix.y - arm_y,
                covariance[0, 0],
                covariance[0, 1],
                covariance[1, 1],
            )
        self._set(yaw, fix.stamp)

    def _set(self, yaw: float, fix_time: float) -> None:
        """The estimate for heading `yaw` (rad) and the latest fix (stamped fix_time s)."""
        position = self._filter
        if position is not None and position.ready:
            # The filter's own uncertainty, and the slow part of the fix's that passes through.
            slow = position.config.fix_correlated_share * self._fix_variance
            std = math.sqrt(position.variance + slow)
            self.estimate = Estimate(position.x, position.y, yaw, fix_time, position_std=std)
            return
        x, y = self._antenna  # NaN before the first fix: the estimate stays invalid
        arm_x, arm_y = _rotated(self._level_arm, yaw)
        std = math.sqrt(self._fix_variance)
        self.estimate = Estimate(x - arm_x, y - arm_y, yaw, fix_time, position_std=std)


class PositionFilter:
    """The body position (x, y: m, local ENU) and its 2x2 covariance, rolled on by wheel
    odometry and corrected by GNSS fixes (PositionConfig `fused`).

    `ready` once a fix and an odometry reading have both arrived: before, the estimator uses
    the fix alone. The state's uncertainty grows with the distance rolled (slip along the
    heading, the heading's error across it) and with time (walk_std); a fix corrects it by its
    own covariance. A fix stamped before the latest odometry (a latency) is compared with the
    position at its stamp: the odometry rolled since is kept for `_HISTORY_S`.
    """

    def __init__(self, config: PositionConfig) -> None:
        self.config = config
        self.x = self.y = math.nan
        self._cov = (0.0, 0.0, 0.0)  # xx, xy, yy (m^2)
        self._odometry: tuple[float, float, float] | None = None  # stamp, distance, yaw
        # (stamp, the east and north odometry has rolled since the filter began): for late fixes
        self._rolled: deque[tuple[float, float, float]] = deque()
        self._total = (0.0, 0.0)

    @property
    def ready(self) -> bool:
        return math.isfinite(self.x) and self._odometry is not None

    @property
    def variance(self) -> float:
        """The position's variance (m^2): the trace of its covariance."""
        return self._cov[0] + self._cov[2]

    def roll(self, stamp: float, distance: float, yaw: float) -> None:
        """Odometry: the body has rolled to `distance` (m since the run began) at `stamp`, with
        the heading now `yaw` (rad)."""
        previous = self._odometry
        self._odometry = (stamp, distance, yaw)
        if previous is None:
            return
        last_stamp, last_distance, last_yaw = previous
        step = distance - last_distance
        heading = last_yaw + 0.5 * math.remainder(yaw - last_yaw, math.tau)
        cos, sin = math.cos(heading), math.sin(heading)
        east, north = self._total
        self._total = (east + step * cos, north + step * sin)
        history = self._rolled
        history.append((stamp, *self._total))
        while history and history[0][0] < stamp - _HISTORY_S:
            history.popleft()
        if not math.isfinite(self.x):
            return
        config = self.config
        self.x += step * cos
        self.y += step * sin
        along = (config.slip_std * step) ** 2
        across = (config.heading_std * step) ** 2
        walk = config.walk_std**2 * max(0.0, stamp - last_stamp)
        xx, xy, yy = self._cov
        self._cov = (
            xx + along * cos * cos + across * sin * sin + walk,
            xy + (along - across) * cos * sin,
            yy + along * sin * sin + across * cos * cos + walk,
        )

    def correct(self, stamp: float, x: float, y: float, rxx: float, rxy: float, ryy: float) -> None:
        """A fix of the body position (x, y: m) at `stamp` with covariance [[rxx, rxy], [rxy,
        ryy]] (m^2)."""
        since_x, since_y = self._rolled_since(stamp)
        if not math.isfinite(self.x):
            self.x, self.y, self._cov = x + since_x, y + since_y, (rxx, rxy, ryy)
            return
        innovation_x = x - (self.x - since_x)
        innovation_y = y - (self.y - since_y)
        xx, xy, yy = self._cov
        sxx, sxy, syy = xx + rxx, xy + rxy, yy + ryy
        determinant = sxx * syy - sxy * sxy
        if not determinant > 0.0:
            return
        # K = P S^-1 (both symmetric)
        kxx = (xx * syy - xy * sxy) / determinant
        kxy = (xy * sxx - xx * sxy) / determinant
        kyx = (xy * syy - yy * sxy) / determinant
        kyy = (yy * sxx - xy * sxy) / determinant
        self.x += kxx * innovation_x + kxy * innovation_y
        self.y += kyx * innovation_x + kyy * innovation_y
        # P = (I - K) P
        self._cov = (
            (1.0 - kxx) * xx - kxy * xy,
            (1.0 - kxx) * xy - kxy * yy,
            -kyx * xy + (1.0 - kyy) * yy,
        )

    def _rolled_since(self, stamp: float) -> tuple[float, float]:
        """The east and north the odometry rolled after `stamp` (m)."""
        east, north = self._total
        for when, then_east, then_north in reversed(self._rolled):
            if when <= stamp + 1e-9:
                return east - then_east, north - then_north
        if not self._rolled:
            return 0.0, 0.0
        _, first_east, first_north = self._rolled[0]  # older than the history: all of it
        return east - first_east, north - first_north


def _shrunk(angle: float, variance: float) -> float:
    """A measured tilt (rad) shrunk toward level by its error `variance` (rad^2): angle *
    angle^2 / (angle^2 + variance). A tilt well above the AHRS's error is kept; one within it
    (flat ground, where the reading is mostly the error) is mostly dropped, so that on level
    ground the mast's 0.8 m does not turn the attitude error into centimetres of position."""
    square = angle * angle
    return angle * square / (square + variance) if square + variance > 0.0 else angle


def _level_arm(arm: tuple[float, float, float], tilt: tuple[float, float]) -> tuple[float, float]:
    """The lever arm (x, y, z: m, base frame) turned by roll, pitch = `tilt` (rad), Ry(pitch)
    Rx(roll) arm: its horizontal part (forward, left) in the frame the yaw turns."""
    arm_x, arm_y, arm_z = arm
    roll, pitch = tilt
    cos_roll, sin_roll = math.cos(roll), math.sin(roll)
    rolled_y = cos_roll * arm_y - sin_roll * arm_z
    rolled_z = sin_roll * arm_y + cos_roll * arm_z
    return math.cos(pitch) * arm_x + math.sin(pitch) * rolled_z, rolled_y


def _rotated(vector: tuple[float, float], yaw: float) -> tuple[float, float]:
    """`vector` (m) turned by `yaw` (rad) about z: Rz(yaw) vector."""
    cos, sin = math.cos(yaw), math.sin(yaw)
    return cos * vector[0] - sin * vector[1], sin * vector[0] + cos * vector[1]
