"""The robot's pose estimate from its sensors: GNSS fix + heading estimator + antenna lever arm.

Pure (no MuJoCo, no simulation): the runner feeds it the GNSS fixes and IMU readings the policy
receives, in the order they arrive, and hands `estimate` to the policy every tick.

The position is the latest valid fix moved from the antenna to the body centre through the
estimated heading and the IMU's roll and pitch at the fix (the antenna on the Husky's mast is
0.8 m up: a 5 deg tilt on rough ground moves it 7 cm); the heading comes from the configured
estimator (husky_sim.control.heading: GNSS course, IMU yaw, or both fused), fed the fixes with
that tilt's share of the lever arm taken out, so that the mast's sway is no course. Every IMU
sample moves the heading on (`predict`: the fused filter integrates its gyro rate, `imu` takes
its yaw) and the lever arm with it; every fix corrects the heading with its course (`update`)
and sets the position. Frames: local ENU metres, yaw counter-clockwise from east (rad); the
lever arm is in the base frame.
"""

from __future__ import annotations

import math
from typing import Any

from husky_sim.control.heading import HeadingConfig, make_heading_estimator
from husky_sim.policy import Estimate


class PoseEstimator:
    """GNSS + IMU -> Estimate. lever_arm: the antenna's (x, y) or (x, y, z) offset (m) from the
    body origin in the base frame (RobotGeometry.gnss_antenna); initial_yaw: the heading before
    any fix."""

    def __init__(
        self,
        heading: HeadingConfig,
        lever_arm: tuple[float, ...],
        initial_yaw: float = 0.0,
    ) -> None:
        self._heading = make_heading_estimator(heading, initial_yaw=initial_yaw)
        # Only the `imu` source reads the IMU's yaw: the others are spared its Euler angles at
        # every sample.
        self._reads_imu_yaw = heading.source == "imu"
        self._arm = (
            float(lever_arm[0]),
            float(lever_arm[1]),
            float(lever_arm[2]) if len(lever_arm) > 2 else 0.0,
        )
        self._imu: Any = None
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
            tilt = (roll, pitch)
        # The heading's course is the antenna's as if the robot stood level (the same as the
        # body's on a rigid robot that does not turn): the tilt's share of the arm comes off.
        level_arm = _level_arm(self._arm, tilt)
        level = _rotated(self._arm[:2], self.estimate.yaw)
        tilted = _rotated(level_arm, self.estimate.yaw)
        x, y = fix.x - (tilted[0] - level[0]), fix.y - (tilted[1] - level[1])
        covariance = fix.position_covariance
        horizontal_std = math.sqrt(0.5 * (covariance[0, 0] + covariance[1, 1]))
        yaw = self._heading.update(fix.stamp, x, y, imu_yaw, imu_rate, horizontal_std)
        self._antenna, self._level_arm = (fix.x, fix.y), level_arm
        self._set(yaw, fix.stamp)

    def _set(self, yaw: float, fix_time: float) -> None:
        """The estimate for heading `yaw` (rad) and the latest fix (stamped fix_time s)."""
        x, y = self._antenna  # NaN before the first fix: the estimate stays invalid
        arm_x, arm_y = _rotated(self._level_arm, yaw)
        self.estimate = Estimate(x=x - arm_x, y=y - arm_y, yaw=yaw, fix_time=fix_time)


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
