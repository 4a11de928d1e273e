"""The pose estimator: the heading moves at every IMU sample between fixes, the lever arm too;
the position filter rolls the body on with the wheel odometry and smooths the fixes."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from husky_sim.control.heading import HeadingConfig
from husky_sim.navigation.estimator import PoseEstimator, PositionConfig

PRECISE_ATTITUDE = np.eye(3) * math.radians(0.01) ** 2


def _fix(stamp: float, x: float, y: float, status: int = 4) -> SimpleNamespace:
    return SimpleNamespace(
        stamp=stamp, x=x, y=y, status=status, position_covariance=np.eye(3) * 1e-4
    )


def _imu(stamp: float, yaw_rate: float, yaw: float = 0.0) -> SimpleNamespace:
    return SimpleNamespace(
        stamp=stamp,
        angular_velocity=np.array([0.0, 0.0, yaw_rate]),
        roll_pitch_yaw=lambda: np.array([0.0, 0.0, yaw]),
        orientation_covariance=PRECISE_ATTITUDE,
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


def _rocking_imu(
    stamp: float, roll: float, pitch: float, attitude: np.ndarray = PRECISE_ATTITUDE
) -> SimpleNamespace:
    return SimpleNamespace(
        stamp=stamp,
        angular_velocity=np.zeros(3),
        roll_pitch_yaw=lambda: np.array([roll, pitch, 0.3]),
        orientation_covariance=attitude,
    )


@pytest.mark.parametrize("source", ["fused", "gnss"])
def test_the_masts_sway_is_neither_position_nor_course(source: str) -> None:
    """Standing at (1, 2) facing 0.3 rad, rocking +-6 deg in pitch and +-3 deg in roll (0.5 Hz)
    with the antenna 0.8 m up the mast: the antenna swings 17 cm, more than a course's 0.1 m
    chord. With an AHRS good to 0.01 deg the body stays within a millimetre of where it stands
    and the heading at 0.3 rad."""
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


def test_a_tilt_within_the_attitude_error_is_mostly_taken_for_level() -> None:
    """Standing level, an AHRS that reads 0.5 deg of roll and pitch with a 1 deg sigma (the UM7
    moving): the antenna is right above the body, and the fix is moved by a fifth of the 9.9 mm
    the raw reading would give through the 0.8 m mast; 10 deg of tilt is kept (100/101)."""
    one_degree = np.eye(3) * math.radians(1.0) ** 2
    tilt = math.radians(0.5)
    estimator = PoseEstimator(HeadingConfig(source="gnss"), (0.0, 0.0, 0.8), initial_yaw=0.3)
    estimator.on_measurement("imu", _rocking_imu(0.0, tilt, tilt, one_degree))
    estimator.on_measurement("gnss", _fix(0.0, 1.0, 2.0))
    shift = math.hypot(estimator.estimate.x - 1.0, estimator.estimate.y - 2.0)
    shrunk = math.radians(0.5) * 0.25 / 1.25  # 0.5 deg * 0.5^2 / (0.5^2 + 1^2)
    assert shift == pytest.approx(0.8 * math.sqrt(2.0) * math.sin(shrunk), rel=0.01)  # 2.0 mm
    steep = math.radians(10.0)
    estimator.on_measurement("imu", _rocking_imu(0.1, 0.0, steep, one_degree))
    estimator.on_measurement("gnss", _fix(0.1, 1.0, 2.0))
    forward = 0.8 * math.sin(steep * 100.0 / 101.0)  # 10 deg shrunk by 100 / (100 + 1)
    assert math.hypot(estimator.estimate.x - 1.0, estimator.estimate.y - 2.0) == pytest.approx(
        forward, abs=1e-6
    )


def _odometry(stamp: float, distance: float) -> SimpleNamespace:
    return SimpleNamespace(stamp=stamp, distance_m=distance)


def _noisy_fix(stamp: float, x: float, y: float, sigma: float) -> SimpleNamespace:
    return SimpleNamespace(
        stamp=stamp, x=x, y=y, status=2, position_covariance=np.eye(3) * sigma**2
    )


def _drive_east(position: PositionConfig, seconds: float = 30.0, seed: int = 0) -> np.ndarray:
    """Drive east at 0.5 m/s along y = 0 with odometry at 50 Hz (1 % short: slip) and fixes
    at 10 Hz with 0.08 m of white error per axis (RTK float's white share): the estimate's
    errors (x, y) at every fix."""
    rng = np.random.default_rng(seed)
    estimator = PoseEstimator(HeadingConfig(source="imu"), (0.0, 0.0), position=position)
    errors = []
    for tick in range(int(seconds * 100)):  # 100 Hz: IMU every tick, odometry every 2nd
        t = 0.01 * tick
        estimator.on_measurement("imu", _imu(t, 0.0, yaw=0.0))
        if tick % 2 == 0:
            estimator.on_measurement("odometry", _odometry(t, 0.99 * 0.5 * t))
        if tick % 10 == 0:
            error = rng.normal(0.0, 0.08, 2)
            estimator.on_measurement("gnss", _noisy_fix(t, 0.5 * t + error[0], error[1], 0.08))
            errors.append((estimator.estimate.x - 0.5 * t, estimator.estimate.y))
    return np.array(errors)


def test_the_fused_position_smooths_the_fixes_white_error_with_the_odometry() -> None:
    """The fixes scatter 0.08 m per axis; rolled on by the wheels and corrected by each fix,
    the body position scatters less than a third of that, and its 1 % odometry slip leaves
    it no further than 4 cm behind."""
    fixes = _drive_east(PositionConfig(source="gnss"))[50:]
    fused = _drive_east(PositionConfig(source="fused"))[50:]
    assert np.std(fixes[:, 1]) == pytest.approx(0.08, rel=0.1)
    assert np.std(fused[:, 1]) < 0.3 * np.std(fixes[:, 1])
    assert np.std(fused[:, 0]) < 0.3 * np.std(fixes[:, 0])
    assert abs(np.mean(fused[:, 0])) < 0.04
    assert np.sqrt(np.mean(fused**2)) < 0.4 * np.sqrt(np.mean(fixes**2))


def test_between_fixes_the_body_rolls_on_with_the_odometry_and_turns_in_place() -> None:
    """After a fix the body moves by each odometry step along the heading (the `gnss`
    position stays at the fix); turning on the spot, it stays where it is instead of swinging
    about the antenna 0.4 m ahead."""
    fused = PoseEstimator(HeadingConfig(source="imu"), (0.4, 0.0))
    held = PoseEstimator(HeadingConfig(source="imu"), (0.4, 0.0), position=PositionConfig("gnss"))
    for estimator in (fused, held):
        estimator.on_measurement("imu", _imu(0.0, 0.0, yaw=math.pi / 2))
        estimator.on_measurement("odometry", _odometry(0.0, 0.0))
        estimator.on_measurement("gnss", _fix(0.0, 1.0, 2.4))  # body at (1, 2) facing north
        estimator.on_measurement("odometry", _odometry(0.02, 0.01))
    assert (fused.estimate.x, fused.estimate.y) == pytest.approx((1.0, 2.01), abs=1e-9)
    assert (held.estimate.x, held.estimate.y) == pytest.approx((1.0, 2.0), abs=1e-9)
    assert fused.estimate.fix_time == 0.0  # still the fix's age: Estimate.valid ages with it
    for step in range(1, 50):  # turn a quarter on the spot: the wheels roll nowhere
        yaw = math.pi / 2 - step * math.pi / 100
        fused.on_measurement("imu", _imu(0.02 + 0.01 * step, 0.0, yaw=yaw))
        fused.on_measurement("odometry", _odometry(0.02 + 0.01 * step, 0.01))
    assert (fused.estimate.x, fused.estimate.y) == pytest.approx((1.0, 2.01), abs=1e-9)


def test_a_late_fix_is_compared_with_the_position_at_its_stamp() -> None:
    """Fixes that arrive 0.3 s after their stamp, exact, while driving at 1 m/s: the estimate
    stays on the truth instead of being pulled 0.3 m back."""
    estimator = PoseEstimator(HeadingConfig(source="imu"), (0.0, 0.0))
    worst = 0.0
    for tick in range(500):
        t = 0.01 * tick
        estimator.on_measurement("imu", _imu(t, 0.0, yaw=0.0))
        if tick % 2 == 0:
            estimator.on_measurement("odometry", _odometry(t, t))
        if tick % 10 == 0 and t >= 0.3:
            estimator.on_measurement("gnss", _fix(t - 0.3, t - 0.3, 0.0))
            worst = max(worst, abs(estimator.estimate.x - t)) if t > 1.0 else worst
    assert worst < 1e-3


def test_in_an_outage_the_odometry_carries_the_position_and_the_fix_ages() -> None:
    estimator = PoseEstimator(HeadingConfig(source="imu"), (0.0, 0.0))
    estimator.on_measurement("imu", _imu(0.0, 0.0, yaw=0.0))
    estimator.on_measurement("odometry", _odometry(0.0, 0.0))
    estimator.on_measurement("gnss", _fix(0.0, 5.0, 5.0))
    for tick in range(1, 101):
        t = 0.02 * tick
        estimator.on_measurement("odometry", _odometry(t, 0.5 * t))
        if tick % 5 == 0:
            estimator.on_measurement("gnss", _fix(t, math.nan, math.nan, status=0))
    assert (estimator.estimate.x, estimator.estimate.y) == pytest.approx((6.0, 5.0), abs=1e-9)
    assert estimator.estimate.fix_time == 0.0 and not estimator.estimate.valid(2.0, 1.0)


def test_the_position_states_the_slow_part_of_the_fixs_error() -> None:
    """The filter smooths a fix's white error but not its slow part (70 % of the variance of
    the simulated receiver's): under RTK float (0.3 m stated) the fused position states at
    least the root of that share, under RTK fixed (1 cm) centimetres; the `gnss` position
    states the fix's own accuracy."""
    fused = PoseEstimator(HeadingConfig(source="imu"), (0.0, 0.0))
    held = PoseEstimator(HeadingConfig(source="imu"), (0.0, 0.0), position=PositionConfig("gnss"))
    stated = {}
    for tick in range(4000):
        t = 0.01 * tick
        sigma = 0.3 if t >= 20.0 else 0.01  # RMS radius (m)
        for estimator in (fused, held):
            estimator.on_measurement("imu", _imu(t, 0.0, yaw=0.0))
            if tick % 2 == 0:
                estimator.on_measurement("odometry", _odometry(t, 0.5 * t))
            if tick % 10 == 0:
                fix = _noisy_fix(t, 0.5 * t, 0.0, sigma / math.sqrt(2.0))
                estimator.on_measurement("gnss", fix)
        if tick in (1999, 3999):
            stated[tick] = (fused.estimate.position_std, held.estimate.position_std)
    assert 0.01 * math.sqrt(0.7) <= stated[1999][0] < 0.015
    assert 0.3 * math.sqrt(0.7) <= stated[3999][0] < 0.3
    assert stated[1999][1] == pytest.approx(0.01) and stated[3999][1] == pytest.approx(0.3)
