"""Heading (yaw) estimators for the tracking loop: GNSS course, IMU yaw, or both fused.

Yaw is in radians, local ENU (0 = east, counter-clockwise positive), wrapped to [-pi, pi).
Every estimator has `update(t, x, y, imu_yaw, imu_yaw_rate) -> yaw`, called at each GNSS fix,
with t in seconds, (x, y) the GNSS position in local metres, and the latest IMU yaw (rad) and
yaw rate (rad/s, about the world z axis) or None where no IMU sample is at hand; and
`predict(t, imu_yaw, imu_yaw_rate) -> yaw`, called at each IMU sample (t its stamp) between fixes.

- `gnss` (the thesis' choice, Annex A): yaw = atan2 of the displacement since the last anchor fix,
  updated only once the robot has moved more than `min_displacement` (0.10 m). Assumes forward
  motion, which the controllers' positive speed floor guarantees. IMU samples change nothing.
- `imu`: the IMU yaw as given, at every sample (it drifts; the thesis did not trust it).
- `fused`: a two-state Kalman filter (yaw, gyro bias) that integrates every IMU yaw-rate sample
  (trapezoidal rule between samples: at 10 Hz, fixes only, each reversal of a turn on the spot
  left about a degree behind) and is corrected by each GNSS course. A course is the direction of
  a chord, so it is compared with the filter's yaw at the chord's midpoint, which removes the
  lag of the plain `gnss` estimate.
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
    bias_walk_std: float = constrained(1e-4, nonnegative=True)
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

    def predict(self, t: float, imu_yaw: float | None, imu_yaw_rate: float | None) -> float:
        """An IMU sample stamped t (s) between fixes: the yaw (rad) at t."""
        ...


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

    def predict(self, t: float, imu_yaw: float | None, imu_yaw_rate: float | None) -> float:
        """A course needs fixes: the yaw as it was."""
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
        return self.predict(t, imu_yaw, imu_yaw_rate)

    def predict(self, t: float, imu_yaw: float | None, imu_yaw_rate: float | None) -> float:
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
    """Kalman filter on (yaw rad, gyro bias rad/s): IMU rate prediction, GNSS course update.

    The two states and their 2x2 covariance are Python floats (150k predictions in a 25 min
    run at 100 Hz cost more as numpy arrays than as scalars); `state` and `covariance` give
    them as arrays.
    """

    def __init__(self, config: HeadingConfig, initial_yaw: float = 0.0) -> None:
        self.config = config
        self.reset(initial_yaw)

    def reset(self, initial_yaw: float = 0.0) -> None:
        config = self.config
        self._yaw, self._bias = wrap_angle(initial_yaw), 0.0
        # covariance [[yaw_yaw, yaw_bias], [yaw_bias, bias_bias]]
        self._yaw_yaw, self._yaw_bias = config.initial_yaw_std**2, 0.0
        self._bias_bias = config.initial_bias_std**2
        self._time: float | None = None  # s, the time the state is at
        self._sample_rate: float | None = None  # rad/s, the last IMU sample's rate (predict)
        # t, x, y, yaw estimate, position std at the anchor fix
        self._anchor: tuple[float, float, float, float, float] | None = None
        self._rejected = 0  # consecutive course observations outside the gate

    @property
    def yaw(self) -> float:
        return self._yaw

    @property
    def state(self) -> np.ndarray:
        """(yaw rad, gyro bias rad/s)."""
        return np.array([self._yaw, self._bias])

    @property
    def covariance(self) -> np.ndarray:
        """The state's 2x2 covariance (rad^2, rad^2/s, rad^2/s^2)."""
        return np.array(
            [[self._yaw_yaw, self._yaw_bias], [self._yaw_bias, self._bias_bias]], dtype=float
        )

    def predict(self, t: float, imu_yaw: float | None, imu_yaw_rate: float | None) -> float:
        """Integrate the rate from the last sample (or fix) to `t`: the mean of this sample's
        rate and the previous one's (trapezoidal rule), this one's alone for the first."""
        if self._time is not None and t > self._time:
            previous = self._sample_rate
            if imu_yaw_rate is not None and previous is not None:
                self._predict(t - self._time, 0.5 * (previous + imu_yaw_rate))
            else:
                self._predict(t - self._time, imu_yaw_rate)
        self._time = t if self._time is None else max(self._time, t)
        self._sample_rate = imu_yaw_rate
        return self._yaw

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
            # Since the last sample (all of it where no sample came): the latest rate, held.
            self._predict(t - self._time, imu_yaw_rate)
        self._time = t if self._time is None else max(self._time, t)
        std = self.config.position_std if position_std is None else max(position_std, 1e-3)
        if self._anchor is None:
            self._anchor = (t, x, y, self._yaw, std)
            return self._yaw
        anchor_time, anchor_x, anchor_y, anchor_yaw, anchor_std = self._anchor
        chord = math.hypot(x - anchor_x, y - anchor_y)
        if max(std, anchor_std) > STD_CHANGE * min(std, anchor_std):
            # The fix changed mode (RTK fixed <-> float, DGPS...): the jump between the two
            # solutions is not motion; start the chord afresh.
            self._anchor = (t, x, y, self._yaw, std)
        elif chord > _min_chord(self.config.min_displacement, position_std):
            course = math.atan2(y - anchor_y, x - anchor_x)
            self._correct(course, chord, anchor_yaw, 0.5 * (t - anchor_time), std)
            self._anchor = (t, x, y, self._yaw, std)
        elif t - anchor_time > MAX_ANCHOR_AGE_S:
            # Standing (or creeping): a chord spanning a stop and a turn would break the
            # steady-turn model of `_correct`; start the chord afresh, trusting the gyro meanwhile.
            self._anchor = (t, x, y, self._yaw, std)
        return self._yaw

    def _predict(self, dt: float, yaw_rate: float | None) -> None:
        """x' = F x, P' = F P F^T + Q with F = [[1, -dt], [0, 1]] (the identity without a rate,
        whose yaw then takes missing_rate_std over the whole interval)."""
        config = self.config
        yaw_yaw, yaw_bias, bias_bias = self._yaw_yaw, self._yaw_bias, self._bias_bias
        if yaw_rate is None:
            yaw_yaw += config.missing_rate_std**2 * dt * dt
        else:
            self._yaw = wrap_angle(self._yaw + (yaw_rate - self._bias) * dt)
            yaw_yaw += dt * (dt * bias_bias - 2.0 * yaw_bias) + config.yaw_rate_std**2 * dt
            yaw_bias -= dt * bias_bias
        self._yaw_yaw, self._yaw_bias = yaw_yaw, yaw_bias
        self._bias_bias = bias_bias + config.bias_walk_std**2 * dt

    def _correct(
        self, course: float, chord: float, anchor_yaw: float, half_span: float, std: float
    ) -> None:
        # Expected course: the yaw halfway along the chord, assuming a steady turn since the
        # anchor; the observation row is [1, half_span] (the bias turned the yaw back meanwhile).
        expected = wrap_angle(self._yaw - 0.5 * wrap_angle(self._yaw - anchor_yaw))
        yaw_yaw, yaw_bias, bias_bias = self._yaw_yaw, self._yaw_bias, self._bias_bias
        along_yaw = yaw_yaw + half_span * yaw_bias  # P H^T
        along_bias = yaw_bias + half_span * bias_bias
        variance = 2.0 * std**2 / (chord * chord)
        innovation_variance = along_yaw + half_span * along_bias + variance
        innovation = wrap_angle(course - expected)
        if innovation**2 > GATE_SIGMAS**2 * innovation_variance and self._rejected < MAX_REJECTED:
            self._rejected += 1  # an outlier (multipath, a skid): skip it, unless they persist
            return
        self._rejected = 0
        gain_yaw, gain_bias = along_yaw / innovation_variance, along_bias / innovation_variance
        self._yaw = wrap_angle(self._yaw + gain_yaw * innovation)
        self._bias += gain_bias * innovation
        self._yaw_yaw = yaw_yaw - gain_yaw * along_yaw  # P - K H P
        self._yaw_bias = yaw_bias - gain_yaw * along_bias
        self._bias_bias = bias_bias - gain_bias * along_bias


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
