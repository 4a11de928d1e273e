"""Heading estimators: GNSS course with the 0.10 m rule, IMU pass-through, fused Kalman filter."""

from __future__ import annotations

import math

import numpy as np
import pytest

from husky_sim.config import from_mapping
from husky_sim.control.heading import (
    FusedHeading,
    GnssHeading,
    HeadingConfig,
    ImuHeading,
    make_heading_estimator,
)
from husky_sim.control.kinematic import step_unicycle
from husky_sim.errors import InputError
from husky_sim.types import Pose2D, Twist, wrap_angle


def test_gnss_heading_updates_only_after_more_than_ten_centimetres() -> None:
    heading = GnssHeading(min_displacement=0.10, initial_yaw=1.0)
    assert heading.update(0.0, 0.0, 0.0, None, None) == 1.0
    assert heading.update(0.1, 0.06, 0.0, None, None) == 1.0
    assert heading.update(0.2, 0.10, 0.0, None, None) == 1.0  # exactly 0.10 m: not more
    assert heading.update(0.3, 0.11, 0.0, None, None) == pytest.approx(0.0)
    # The anchor moved to (0.11, 0): a 0.05 m step north is not enough, 0.12 m is.
    assert heading.update(0.4, 0.11, 0.05, None, None) == pytest.approx(0.0)
    assert heading.update(0.5, 0.11, 0.12, None, None) == pytest.approx(math.pi / 2)
    assert heading.update(0.6, 0.11 - 0.2, 0.12, None, None) == pytest.approx(-math.pi)


def test_imu_heading_passes_yaw_through_and_holds_it_when_missing() -> None:
    heading = ImuHeading(initial_yaw=0.3)
    assert heading.update(0.0, 0.0, 0.0, None, 0.1) == 0.3
    assert heading.update(0.1, 0.0, 0.0, 4.0, 0.1) == pytest.approx(wrap_angle(4.0))
    assert heading.update(0.2, 0.0, 0.0, None, None) == pytest.approx(wrap_angle(4.0))


def _drive(rng: np.random.Generator, bias: float, seconds: float = 120.0):
    """A slalom at 0.3 m/s sampled at 10 Hz: true poses, noisy fixes, biased gyro rates."""
    pose, samples = Pose2D(0.0, 0.0, 0.7), []
    for tick in range(int(seconds * 10)):
        t = tick * 0.1
        w = 0.3 * math.sin(2 * math.pi * t / 20.0)
        fix = (pose.x + 0.01 * rng.standard_normal(), pose.y + 0.01 * rng.standard_normal())
        rate = w + bias + 0.003 * rng.standard_normal()
        samples.append((t, pose, fix, rate))
        pose = step_unicycle(pose, Twist(0.3, w), 0.1)
    return samples


def _rms_error(estimator, samples, with_rate: bool, skip: float = 10.0) -> float:
    errors = []
    for t, pose, (x, y), rate in samples:
        yaw = estimator.update(t, x, y, None, rate if with_rate else None)
        if t >= skip:
            errors.append(wrap_angle(yaw - pose.yaw))
    return float(np.sqrt(np.mean(np.square(errors))))


def test_fused_heading_beats_gnss_course_and_learns_the_gyro_bias() -> None:
    samples = _drive(np.random.default_rng(7), bias=0.02)
    gnss = _rms_error(GnssHeading(), samples, with_rate=False)
    fused_estimator = FusedHeading(HeadingConfig(), initial_yaw=0.0)
    fused = _rms_error(fused_estimator, samples, with_rate=True)
    assert 0.02 < gnss < 0.2
    assert fused < 0.5 * gnss
    assert fused_estimator.state[1] == pytest.approx(0.02, abs=0.005)


def test_fused_heading_locks_on_from_a_wrong_initial_yaw_and_survives_missing_rates() -> None:
    samples = _drive(np.random.default_rng(8), bias=0.0, seconds=30.0)
    estimator = FusedHeading(HeadingConfig(), initial_yaw=math.pi)  # 2.4 rad off at the start
    for t, _, (x, y), rate in samples[:30]:
        yaw = estimator.update(t, x, y, None, rate)
    assert abs(wrap_angle(yaw - samples[29][1].yaw)) < 0.1
    for t, _, (x, y), _ in samples[30:]:
        yaw = estimator.update(t, x, y, None, None)
    pose = samples[-1][1]
    assert abs(wrap_angle(yaw - pose.yaw)) < 0.15


def test_imu_yaw_drift_is_what_the_estimator_reports() -> None:
    heading = make_heading_estimator(HeadingConfig(source="imu"))
    drifted = [heading.update(t, 0.0, 0.0, 0.001 * t, None) for t in range(0, 600, 10)]
    assert drifted[-1] == pytest.approx(0.59)


def test_factory_and_config_validation() -> None:
    assert isinstance(make_heading_estimator(HeadingConfig()), FusedHeading)  # the default
    assert isinstance(make_heading_estimator(HeadingConfig(source="gnss")), GnssHeading)
    assert isinstance(make_heading_estimator(HeadingConfig(source="fused")), FusedHeading)
    config = from_mapping(HeadingConfig, {"source": "fused", "initial_yaw_std": 90}, "heading")
    assert config.initial_yaw_std == pytest.approx(math.pi / 2)
    with pytest.raises(InputError, match=r"heading\.source: expected one of gnss, imu, fused"):
        from_mapping(HeadingConfig, {"source": "compass"}, "heading")
    with pytest.raises(InputError, match=r"heading\.min_displacement: expected a positive"):
        from_mapping(HeadingConfig, {"min_displacement": 0}, "heading")


def test_fused_heading_ignores_fix_mode_jumps_and_single_outliers() -> None:
    """Driving east at 0.3 m/s with a still gyro: RTK fixed -> float (the float solution 0.4 m
    north, std 1 cm -> 20 cm) -> fixed again, then one 0.5 m multipath spike of a fixed
    solution: none of the jumps is motion, none may turn the estimate."""
    config = HeadingConfig(source="fused")
    heading = FusedHeading(config, initial_yaw=0.0)
    worst = 0.0
    for tick in range(600):  # 60 s at 10 Hz
        t = 0.1 * tick
        x, y, std = 0.3 * t, 0.0, 0.01
        if 20.0 <= t < 30.0:
            y, std = 0.4, 0.2  # the float solution sits 0.4 m off the fixed one
        if abs(t - 45.0) < 1e-9:
            y += 0.5  # one spike
        yaw = heading.update(t, x, y, None, 0.0, position_std=std)
        worst = max(worst, abs(wrap_angle(yaw)))
    assert worst < math.radians(3.0)
