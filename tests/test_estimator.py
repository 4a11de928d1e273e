"""The pose estimator: the heading moves at every IMU sample between fixes, the lever arm too."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from husky_sim.control.heading import HeadingConfig
from husky_sim.navigation.estimator import PoseEstimator


def _fix(stamp: float, x: float, y: float) -> SimpleNamespace:
    return SimpleNamespace(stamp=stamp, x=x, y=y, status=4, position_covariance=np.eye(3) * 1e-4)


def _imu(stamp: float, yaw_rate: float, yaw: float = 0.0) -> SimpleNamespace:
    return SimpleNamespace(
        stamp=stamp,
        angular_velocity=np.array([0.0, 0.0, yaw_rate]),
        roll_pitch_yaw=lambda: np.array([0.0, 0.0, yaw]),
    )


def test_the_fused_heading_and_the_lever_arm_follow_every_imu_sample() -> None:
    """Turning on the spot at 0.5 rad/s with the antenna 0.4 m ahead: between two fixes the
    yaw grows by 5 mrad per 10 ms sample and the body centre swings about the antenna."""
    estimator = PoseEstimator(HeadingConfig(source="fused"), lever_arm=(0.4, 0.0))
    estimator.on_measurement("imu", _imu(0.0, 0.5))
    estimator.on_measurement("gnss", _fix(0.0, 2.0, 1.0))
    assert estimator.estimate.yaw == pytest.approx(0.0)
    for step in range(1, 6):
        estimator.on_measurement("imu", _imu(0.01 * step, 0.5))
        estimate = estimator.estimate
        assert estimate.yaw == pytest.approx(0.005 * step, abs=1e-9)
        assert estimate.x == pytest.approx(2.0 - 0.4 * math.cos(estimate.yaw), abs=1e-9)
        assert estimate.y == pytest.approx(1.0 - 0.4 * math.sin(estimate.yaw), abs=1e-9)
        assert estimate.fix_time == 0.0  # the position is still the fix's
    estimator.on_measurement("lidar", object())  # ignored
    assert estimator.estimate == estimate


def test_the_imu_source_takes_the_yaw_of_every_sample_and_gnss_none() -> None:
    imu = PoseEstimator(HeadingConfig(source="imu"), lever_arm=(0.0, 0.0), initial_yaw=0.2)
    gnss = PoseEstimator(HeadingConfig(source="gnss"), lever_arm=(0.0, 0.0), initial_yaw=0.2)
    for estimator in (imu, gnss):
        estimator.on_measurement("gnss", _fix(0.0, 0.0, 0.0))
        estimator.on_measurement("imu", _imu(0.01, 0.3, yaw=0.7))
    assert imu.estimate.yaw == pytest.approx(0.7)
    assert gnss.estimate.yaw == pytest.approx(0.2)
    assert imu.estimate.x == 0.0 and gnss.estimate.fix_time == 0.0


def test_before_the_first_fix_samples_turn_the_heading_but_give_no_position() -> None:
    estimator = PoseEstimator(HeadingConfig(source="fused"), lever_arm=(0.4, 0.0))
    estimator.on_measurement("imu", _imu(0.0, 1.0))
    estimator.on_measurement("imu", _imu(0.1, 1.0))
    assert estimator.estimate.yaw == pytest.approx(0.1)
    assert math.isnan(estimator.estimate.x) and not estimator.estimate.valid(0.1, 1.0)


def _rocking_imu(stamp: float, roll: float, pitch: float) -> SimpleNamespace:
    return SimpleNamespace(
        stamp=stamp,
        angular_velocity=np.zeros(3),
        roll_pitch_yaw=lambda: np.array([roll, pitch, 0.3]),
    )


@pytest.mark.parametrize("source", ["fused", "gnss"])
def test_the_masts_sway_is_neither_position_nor_course(source: str) -> None:
    """Standing at (1, 2) facing 0.3 rad, rocking +-6 deg in pitch and +-3 deg in roll (0.5 Hz)
    with the antenna 0.8 m up the mast: the antenna swings 17 cm, more than a course's 0.1 m
    chord. The body stays within a millimetre of where it stands and the heading at 0.3 rad."""
    estimator = PoseEstimator(
        HeadingConfig(source=source, initial_yaw_std=0.05), (0.0, 0.0, 0.8), initial_yaw=0.3
    )
    worst_position = worst_yaw = 0.0
    for tick in range(200):  # 20 s, fixes at 10 Hz, the IMU sample just before each
        t = 0.1 * tick
        roll = math.radians(3.0) * math.sin(math.pi * t + 1.0)
        pitch = math.radians(6.0) * math.sin(math.pi * t)
        # the antenna: Rz(0.3) Ry(pitch) Rx(roll) (0, 0, 0.8) from the body at (1, 2)
        forward, left = 0.8 * math.cos(roll) * math.sin(pitch), -0.8 * math.sin(roll)
        x = 1.0 + math.cos(0.3) * forward - math.sin(0.3) * left
        y = 2.0 + math.sin(0.3) * forward + math.cos(0.3) * left
        estimator.on_measurement("imu", _rocking_imu(t, roll, pitch))
        estimator.on_measurement("gnss", _fix(t, x, y))
        estimate = estimator.estimate
        worst_position = max(worst_position, math.hypot(estimate.x - 1.0, estimate.y - 2.0))
        worst_yaw = max(worst_yaw, abs(estimate.yaw - 0.3))
    assert worst_position < 1e-3
    assert worst_yaw < 1e-3
