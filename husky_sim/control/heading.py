"""Heading (yaw) estimators for the tracking loop: GNSS course, IMU yaw, or both fused.

Yaw is in radians, local ENU (0 = east, counter-clockwise positive), wrapped to [-pi, pi).
Every estimator has `update(t, x, y, imu_yaw, imu_yaw_rate) -> yaw` with t in seconds, (x, y)
the GNSS position in local metres, and the IMU yaw (rad) and yaw rate (rad/s, about the world z
axis) or None where no IMU sample is at hand.

- `gnss` (the thesis' choice, Annex A): yaw = atan2 of the displacement since the last anchor fix,
  updated only once the robot has moved more than `min_displacement` (0.10 m). Assumes forward
  motion, which the controllers' positive speed floor guarantees.
- `imu`: the IMU yaw as given (it drifts; the thesis did not trust it).
- `fused`: a two-state Kalman filter (yaw, gyro bias) that integrates the IMU yaw rate and is
  corrected by each GNSS course. A course is the direction of a chord, so it is compared with
  the filter's yaw at the chord's midpoint, which removes the lag of the plain `gnss` estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from husky_sim.config import constrained
from husky_sim.errors import InputError
from husky_sim.types import wrap_angle

HEADING_SOURCES = ("gnss", "imu", "fused")


@dataclass(frozen=True)
class HeadingConfig:
    """The `heading` section. Distances in m, angles in rad (YAML in deg where marked).

    source: which estimator. min_displacement: chord length (m) before a GNSS course is taken.
    The rest tune `fused`: position_std (m) per fix; yaw_rate_std, gyro white noise
    (rad/s/sqrt(Hz)); bias_walk_std, gyro bias random walk (rad/s/sqrt(s)); initial_yaw_std and
    initial_bias_std (rad/s), the prior; missing_rate_std (rad/s), the yaw-rate uncertainty
    assumed while no IMU rate arrives.
    """

    # Default: `fused`, best in the route experiment (XTE 0.0080 m vs 0.0085 m gnss, 0.087 m imu).
    source: str = constrained("fused", choices=HEADING_SOURCES)
    min_displacement: float = constrained(0.10, positive=True)
    position_std: float = constrained(0.01, positive=True)
    yaw_rate_std: float = constrained(0.01, positive=True)
    bias_walk_std: float = constrained(0.001, nonnegative=True)
    initial_yaw_std: float = constrained(math.pi, positive=True, unit="deg")
    initial_bias_std: float = constrained(0.01, positive=True)
    missing_rate_std: float = constrained(0.5, positive=True)


class HeadingEstimator(Protocol):
    """Yaw (rad, ENU) from the GNSS position (m) and, where available, IMU yaw and yaw rate.

    position_std: the fix's horizontal 1-sigma (m) when known (from its covariance); a course is
    only taken over a chord several times longer, so a degraded fix does not steer the heading.
    """

    def reset(self, initial_yaw: float = 0.0) -> None: ...

    def update(
        self,
        t: float,
        x: float,
        y: float,
        imu_yaw: float | None,
        imu_yaw_rate: float | None,
        position_std: float | None = None,
    ) -> float: ...


class GnssHeading:
    """Course over ground from successive fixes more than `min_displacement` (m) apart."""

    def __init__(self, min_displacement: float = 0.10, initial_yaw: float = 0.0) -> None:
        self.min_displacement = min_displacement
        self.reset(initial_yaw)

    def reset(self, initial_yaw: float = 0.0) -> None:
        self.yaw = wrap_angle(initial_yaw)
        self._anchor: tuple[float, float] | None = None

    def update(
        self,
        t: float,
        x: float,
        y: float,
        imu_yaw: float | None,
        imu_yaw_rate: float | None,
        position_std: float | None = None,
    ) -> float:
        if self._anchor is None:
            self._anchor = (x, y)
        dx, dy = x - self._anchor[0], y - self._anchor[1]
        if math.hypot(dx, dy) > _min_chord(self.min_displacement, position_std):
            self.yaw = wrap_angle(math.atan2(dy, dx))
            self._anchor = (x, y)
        return self.yaw


class ImuHeading:
    """The IMU's yaw; keeps the last value (or the initial yaw) while no sample arrives."""

    def __init__(self, initial_yaw: float = 0.0) -> None:
        self.reset(initial_yaw)

    def reset(self, initial_yaw: float = 0.0) -> None:
        self.yaw = wrap_angle(initial_yaw)

    def update(
        self,
        t: float,
        x: float,
        y: float,
        imu_yaw: float | None,
        imu_yaw_rate: float | None,
        position_std: float | None = None,
    ) -> float:
        if imu_yaw is not None:
            self.yaw = wrap_angle(imu_yaw)
        return self.yaw


MAX_ANCHOR_AGE_S = 2.0
CHORD_SIGMAS = 10.0  # a course needs a chord of at least this many fix sigmas (~0.1 rad)


def _min_chord(min_displacement: float, position_std: float | None) -> float:
    """The shortest chord (m) worth a course for a fix of `position_std` (m, 1 sigma)."""
    return (
        min_displacement
        if position_std is None
        else max(min_displacement, CHORD_SIGMAS * position_std)
    )  # s: the longest chord time the fused filter turns into a course


# FusedHeading's robustness: a chord's two fixes must have position stds within STD_CHANGE of
# each other (one fix mode), and a course observation beyond GATE_SIGMAS of its predicted
# spread is skipped, unless MAX_REJECTED in a row were (then the filter, not the fix, is off).
STD_CHANGE = 1.5
GATE_SIGMAS = 3.0
MAX_REJECTED = 5


class FusedHeading:
    """Kalman filter on (yaw rad, gyro bias rad/s): IMU rate prediction, GNSS course update."""

    def __init__(self, config: HeadingConfig, initial_yaw: float = 0.0) -> None:
        self.config = config
        self.reset(initial_yaw)

    def reset(self, initial_yaw: float = 0.0) -> None:
        self.state = np.array([wrap_angle(initial_yaw), 0.0])
        self.covariance = np.diag([self.config.initial_yaw_std**2, self.config.initial_bias_std**2])
        self._time: float | None = None
        # t, x, y, yaw estimate, position std at the anchor fix
        self._anchor: tuple[float, float, float, float, float] | None = None
        self._rejected = 0  # consecutive course observations outside the gate

    @property
    def yaw(self) -> float:
        return float(self.state[0])

    def update(
        self,
        t: float,
        x: float,
        y: float,
        imu_yaw: float | None,
        imu_yaw_rate: float | None,
        position_std: float | None = None,
    ) -> float:
        if self._time is not None and t > self._time:
            self._predict(t - self._time, imu_yaw_rate)
        self._time = t
        std = self.config.position_std if position_std is None else max(position_std, 1e-3)
        if self._anchor is None:
            self._anchor = (t, x, y, self.yaw, std)
            return self.yaw
        anchor_time, anchor_x, anchor_y, anchor_yaw, anchor_std = self._anchor
        chord = math.hypot(x - anchor_x, y - anchor_y)
        if max(std, anchor_std) > STD_CHANGE * min(std, anchor_std):
            # The fix changed mode (RTK fixed <-> float, DGPS...): the jump between the two
            # solutions is not motion; start the chord afresh.
            self._anchor = (t, x, y, self.yaw, std)
        elif chord > _min_chord(self.config.min_displacement, position_std):
            course = math.atan2(y - anchor_y, x - anchor_x)
            self._correct(course, chord, anchor_yaw, 0.5 * (t - anchor_time), std)
            self._anchor = (t, x, y, self.yaw, std)
        elif t - anchor_time > MAX_ANCHOR_AGE_S:
            # Standing (or creeping): a chord spanning a stop and a turn would break the
            # steady-turn model of `_correct`; start the chord afresh, trusting the gyro meanwhile.
            self._anchor = (t, x, y, self.yaw, std)
        return self.yaw

    def _predict(self, dt: float, yaw_rate: float | None) -> None:
        config = self.config
        if yaw_rate is None:
            rate, rate_variance = 0.0, config.missing_rate_std**2 * dt * dt
        else:
            rate, rate_variance = yaw_rate - self.state[1], config.yaw_rate_std**2 * dt
        self.state[0] = wrap_angle(self.state[0] + rate * dt)
        transition = np.array([[1.0, -dt if yaw_rate is not None else 0.0], [0.0, 1.0]])
        noise = np.diag([rate_variance, config.bias_walk_std**2 * dt])
        self.covariance = transition @ self.covariance @ transition.T + noise

    def _correct(
        self, course: float, chord: float, anchor_yaw: float, half_span: float, std: float
    ) -> None:
        # Expected course: the yaw halfway along the chord, assuming a steady turn since the anchor.
        expected = wrap_angle(self.yaw - 0.5 * wrap_angle(self.yaw - anchor_yaw))
        observation = np.array([1.0, half_span])
        variance = 2.0 * std**2 / (chord * chord)
        innovation_variance = float(observation @ self.covariance @ observation) + variance
        innovation = wrap_angle(course - expected)
        if innovation**2 > GATE_SIGMAS**2 * innovation_variance and self._rejected < MAX_REJECTED:
            self._rejected += 1  # an outlier (multipath, a skid): skip it, unless they persist
            return
        self._rejected = 0
        gain = self.covariance @ observation / innovation_variance
        self.state = self.state + gain * innovation
        self.state[0] = wrap_angle(self.state[0])
        self.covariance = (np.eye(2) - np.outer(gain, observation)) @ self.covariance


def make_heading_estimator(config: HeadingConfig, initial_yaw: float = 0.0) -> HeadingEstimator:
    """The estimator named by `config.source`, starting from `initial_yaw` (rad)."""
    if config.source == "gnss":
        return GnssHeading(config.min_displacement, initial_yaw)
    if config.source == "imu":
        return ImuHeading(initial_yaw)
    if config.source == "fused":
        return FusedHeading(config, initial_yaw)
    raise InputError(
        f"heading.source: expected one of {', '.join(HEADING_SOURCES)}, got {config.source!r}"
    )
