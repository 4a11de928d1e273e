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
  a chord, so it is compared with the gyro's direction of travel averaged over the chord's time
  (exact at constant speed; the yaw at the chord's midpoint in a steady turn), which removes the
  lag of the plain `gnss` estimate. A chord must be several fix sigmas long, so under a degraded
  fix (RTK float: 0.2 m) it spans metres and seconds: it is kept while the gyro says the robot
  turned less than `chord_turn_max` along it, and started afresh once it turned more (the speed
  along it is unknown, and the more it turned the more a change of speed moves the average).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Protocol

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
    initial_bias_std (rad/s), the prior (None: twice the IMU's `imu.gyro_bias`, which the runner
    fills in; DEFAULT_BIAS_PRIOR for a filter built without one); missing_rate_std (rad/s), the
    yaw-rate uncertainty assumed while no IMU rate arrives; chord_turn_max (rad), how far the
    robot may turn along a chord before the chord is given up; course_std (rad), a course's own
    error beyond its fixes' (the antenna's sway, wheel slip).
    """

    # Default: `fused`, best in the route experiment (XTE 0.0087 m vs 0.0109 m gnss, 0.087 m imu).
    source: str = constrained("fused", choices=HEADING_SOURCES)
    min_displacement: float = constrained(0.10, positive=True)
    position_std: float = constrained(0.01, positive=True)
    # 30 times the default IMU's white noise: room for what the filter does not model (the
    # site-frame z rate taken for the yaw rate on tilted ground). 0.01 before; chosen with
    # course_std on replays of four tuning courses (1003, 1008, 1011, 1015).
    yaw_rate_std: float = constrained(0.003, positive=True)
    bias_walk_std: float = constrained(1e-4, nonnegative=True)
    initial_yaw_std: float = constrained(math.pi, positive=True, unit="deg")
    # A prior ten times the IMU's bias (0.01 rad/s, the old default) let 15 s of noisy 0.1 m
    # chords teach the filter a bias of -0.004 rad/s on a gyro with none: under the RTK-float
    # fix that followed, the heading ran 27 deg off in 110 s (tuning course 1008).
    initial_bias_std: float | None = constrained(None, positive=True)
    missing_rate_std: float = constrained(0.5, positive=True)
    chord_turn_max: float = constrained(math.radians(30.0), positive=True, unit="deg")
    # Measured on rough ground (tuning course 1008, RTK fixed): 0.1 m chords' courses scatter
    # 8 deg about the true yaw (the 0.8 m mast sways, the wheels slip), against the 5 deg their
    # fixes' sigma alone explains. Added in quadrature, it cut the p95 heading error over those
    # replays from 2.6-6.1 deg to 1.6-2.7 deg.
    course_std: float = constrained(math.radians(10.0), nonnegative=True, unit="deg")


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


MAX_ANCHOR_AGE_S = 30.0  # s: a chord older than this is started afresh
CHORD_SIGMAS = 10.0  # a course needs a chord of at least this many fix sigmas (~0.1 rad)


def _min_chord(min_displacement: float, position_std: float | None) -> float:
    """The shortest chord (m) worth a course for a fix of `position_std` (m, 1 sigma)."""
    return (
        min_displacement
        if position_std is None
        else max(min_displacement, CHORD_SIGMAS * position_std)
    )


# FusedHeading's robustness: a chord's two fixes must have position stds within STD_CHANGE of
# each other (one fix mode), and a course observation beyond GATE_SIGMAS of its predicted
# spread is skipped, unless MAX_REJECTED in a row were (then the filter, not the fix, is off).
STD_CHANGE = 1.5
GATE_SIGMAS = 3.0
MAX_REJECTED = 5
# rad/s: the gyro-bias prior of a filter whose config leaves initial_bias_std unset and that the
# runner did not match to an IMU: twice the default IMU's 1-sigma (ImuConfig.gyro_bias,
# 0.05 deg/s; heading.py stays free of the MuJoCo sensors, a test keeps the two in step).
DEFAULT_BIAS_PRIOR = 2.0 * math.radians(0.05)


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
        bias_std = config.initial_bias_std
        self._bias_bias = (DEFAULT_BIAS_PRIOR if bias_std is None else bias_std) ** 2
        self._time: float | None = None  # s, the time the state is at
        self._sample_rate: float | None = None  # rad/s, the last IMU sample's rate (predict)
        # t, x, y, position std at the anchor fix
        self._anchor: tuple[float, float, float, float] | None = None
        self._rejected = 0  # consecutive course observations outside the gate
        self._restart_chord()

    def _restart_chord(self) -> None:
        """The chord's gyro record from its anchor: the yaw turned since (rad), its extremes,
        the integrals over time of the travel direction relative to the anchor's yaw (cos and
        sin of the yaw turned, s) and the chord's duration (s)."""
        self._turned = self._turned_min = self._turned_max = 0.0
        self._travel_cos = self._travel_sin = self._chord_time = 0.0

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
            self._set_anchor(t, x, y, std)
            return self._yaw
        anchor_time, anchor_x, anchor_y, anchor_std = self._anchor
        chord = math.hypot(x - anchor_x, y - anchor_y)
        if max(std, anchor_std) > STD_CHANGE * min(std, anchor_std):
            # The fix changed mode (RTK fixed <-> float, DGPS...): the jump between the two
            # solutions is not motion; start the chord afresh.
            self._set_anchor(t, x, y, std)
        elif self._turned_max - self._turned_min > self.config.chord_turn_max:
            # Turned along the chord (a curve, a turn on the spot): with the speed unknown, the
            # average over time no longer gives the direction of travel; start afresh, trusting
            # the gyro meanwhile.
            self._set_anchor(t, x, y, std)
        elif chord > _min_chord(self.config.min_displacement, position_std):
            self._correct(math.atan2(y - anchor_y, x - anchor_x), chord, std)
            self._set_anchor(t, x, y, std)
        elif t - anchor_time > MAX_ANCHOR_AGE_S:
            self._set_anchor(t, x, y, std)  # standing: the bias, not the fix, would make a course
        return self._yaw

    def _set_anchor(self, t: float, x: float, y: float, std: float) -> None:
        self._anchor = (t, x, y, std)
        self._restart_chord()

    def _predict(self, dt: float, yaw_rate: float | None) -> None:
        """x' = F x, P' = F P F^T + Q with F = [[1, -dt], [0, 1]] (the identity without a rate,
        whose yaw then takes missing_rate_std over the whole interval)."""
        config = self.config
        yaw_yaw, yaw_bias, bias_bias = self._yaw_yaw, self._yaw_bias, self._bias_bias
        if yaw_rate is None:
            yaw_yaw += config.missing_rate_std**2 * dt * dt
            middle = self._turned
        else:
            turn = (yaw_rate - self._bias) * dt
            self._yaw = wrap_angle(self._yaw + turn)
            turned = self._turned + turn
            middle = 0.5 * (self._turned + turned)
            self._turned = turned
            self._turned_min = min(self._turned_min, turned)
            self._turned_max = max(self._turned_max, turned)
            yaw_yaw += dt * (dt * bias_bias - 2.0 * yaw_bias) + config.yaw_rate_std**2 * dt
            yaw_bias -= dt * bias_bias
        self._travel_cos += math.cos(middle) * dt
        self._travel_sin += math.sin(middle) * dt
        self._chord_time += dt
        self._yaw_yaw, self._yaw_bias = yaw_yaw, yaw_bias
        self._bias_bias = bias_bias + config.bias_walk_std**2 * dt

    def _correct(self, course: float, chord: float, std: float) -> None:
        # Expected course: the anchor's yaw turned by the direction of travel averaged over the
        # chord's time (exact at constant speed, whatever the path's shape; in a steady turn,
        # the yaw at the chord's midpoint). The observation row is [1, lag] with lag half the
        # chord's time (the bias turned the yaw back meanwhile); the turn's spread adds its
        # uniform variance as model error, for the speed that did vary.
        config = self.config
        lag = 0.5 * self._chord_time
        travel = math.atan2(self._travel_sin, self._travel_cos) if lag > 0.0 else 0.0
        expected = wrap_angle(self._yaw - self._turned + travel)
        yaw_yaw, yaw_bias, bias_bias = self._yaw_yaw, self._yaw_bias, self._bias_bias
        along_yaw = yaw_yaw + lag * yaw_bias  # P H^T
        along_bias = yaw_bias + lag * bias_bias
        spread = self._turned_max - self._turned_min
        variance = 2.0 * std**2 / (chord * chord) + spread * spread / 12.0 + config.course_std**2
        innovation_variance = along_yaw + lag * along_bias + variance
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


def heading_for_imu(config: HeadingConfig, imu: Any) -> HeadingConfig:
    """`config` with an unset gyro-bias prior filled in from the IMU's `gyro_bias` (rad/s,
    1-sigma; an ImuConfig): twice it, and no less than 1e-4 rad/s (a perfect IMU's filter must
    still be able to learn a little)."""
    if config.initial_bias_std is not None:
        return config
    return replace(config, initial_bias_std=max(2.0 * float(imu.gyro_bias), 1e-4))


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
