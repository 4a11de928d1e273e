"""Heading estimators: GNSS course with the 0.10 m rule, IMU pass-through, fused Kalman filter."""

from __future__ import annotations

import math

import numpy as np
import pytest

from husky_sim.config import from_mapping
from husky_sim.control.heading import (
    DEFAULT_BIAS_PRIOR,
    FusedHeading,
    GnssHeading,
    HeadingConfig,
    ImuHeading,
    heading_for_imu,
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
    # A gyro 23 times worse than the default IMU's: the prior sized to it.
    fused_estimator = FusedHeading(HeadingConfig(initial_bias_std=0.04), initial_yaw=0.0)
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
    # 27 s without a gyro: GNSS courses alone, which the filter takes as 10 deg noisier than
    # their fixes say (course_std, for the mast's sway): it keeps within 1.6 times the plain
    # course's RMS error and ends within 0.2 rad.
    course, errors, course_errors = GnssHeading(initial_yaw=math.pi), [], []
    for t, _, (x, y), _ in samples[:30]:
        course.update(t, x, y, None, None)
    for t, pose, (x, y), _ in samples[30:]:
        yaw = estimator.update(t, x, y, None, None)
        errors.append(wrap_angle(yaw - pose.yaw))
        course_errors.append(wrap_angle(course.update(t, x, y, None, None) - pose.yaw))
    rms, course_rms = (float(np.sqrt(np.mean(np.square(e)))) for e in (errors, course_errors))
    assert rms < 1.6 * course_rms
    assert abs(errors[-1]) < 0.2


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


def _turns_on_the_spot(rng: np.random.Generator, reversals: int):
    """Turning on the spot at +-0.35 rad/s, reversed `reversals` times after 1.5-3.5 s each
    (the rate slews at 3.5 rad/s^2): per IMU sample at 100 Hz (stamp s, true yaw rad, gyro rate
    rad/s with 0.06 deg/s white noise); the true yaw integrated on a 0.1 ms grid."""
    switches = np.cumsum(rng.uniform(1.5, 3.5, reversals))
    end, fine = float(switches[-1]) + 2.0, 1e-4
    yaw, rate, samples = 0.0, 0.0, []
    for step in range(int(round(end / fine)) + 1):
        t = step * fine
        if step % 100 == 0:
            samples.append((t, yaw, rate + math.radians(0.06) * rng.standard_normal()))
        target = 0.35 if int(np.searchsorted(switches, t)) % 2 == 0 else -0.35
        new_rate = rate + min(max(target - rate, -3.5 * fine), 3.5 * fine)
        yaw += 0.5 * (rate + new_rate) * fine
        rate = new_rate
    return samples


def test_fused_heading_integrates_every_gyro_sample_through_turn_reversals() -> None:
    """Ten reversals of a turn on the spot, fixes at 10 Hz on the spot (no course to correct
    with): integrating the gyro only at the fixes (the latest rate held back over 0.1 s) leaves
    more than 0.7 deg; every sample at 100 Hz (trapezoidal) less than 0.15 deg."""
    samples = _turns_on_the_spot(np.random.default_rng(5), reversals=10)
    fix_only, every_sample = FusedHeading(HeadingConfig()), FusedHeading(HeadingConfig())
    rng = np.random.default_rng(6)
    worst_fix_only = worst_every_sample = 0.0
    for index, (t, true_yaw, rate) in enumerate(samples):
        every_sample.predict(t, None, rate)
        if index % 10 == 0:  # a fix, 1 cm noise, at the sample's stamp
            x, y = 0.01 * rng.standard_normal(2)
            fix_only.update(t, x, y, None, rate, position_std=0.01)
            every_sample.update(t, x, y, None, rate, position_std=0.01)
            worst_fix_only = max(worst_fix_only, abs(wrap_angle(fix_only.yaw - true_yaw)))
            worst_every_sample = max(
                worst_every_sample, abs(wrap_angle(every_sample.yaw - true_yaw))
            )
    assert math.radians(0.7) < worst_fix_only
    assert worst_every_sample < math.radians(0.15)
    assert worst_every_sample < 0.2 * worst_fix_only


def test_imu_samples_move_the_imu_heading_but_not_the_gnss_course() -> None:
    imu, gnss = ImuHeading(initial_yaw=0.3), GnssHeading(initial_yaw=0.3)
    assert imu.predict(0.01, 0.5, 0.2) == pytest.approx(0.5)
    assert imu.predict(0.02, None, 0.2) == pytest.approx(0.5)
    assert gnss.predict(0.01, 0.5, 0.2) == 0.3


def test_a_late_fix_does_not_turn_the_fused_clock_back() -> None:
    """A fix stamped before the last IMU sample (GNSS latency) must not make the next sample
    integrate the same interval twice."""
    heading = FusedHeading(HeadingConfig(), initial_yaw=0.0)
    heading.predict(0.0, None, 1.0)
    heading.predict(0.1, None, 1.0)
    heading.update(0.05, 0.0, 0.0, None, 1.0)  # stamped 0.05 s, arrived after the 0.1 s sample
    heading.predict(0.2, None, 1.0)
    assert heading.yaw == pytest.approx(0.2, abs=1e-9)


def _curves_under_a_float_fix(seed: int, bias: float, seconds: float = 120.0):
    """Curves at 0.25 m/s (yaw rate 0.25 sin(2 pi t / 25 s)) under RTK float: fixes at 10 Hz
    with 0.2 m DRMS, 70 % of it Gauss-Markov (30 s), as the GNSS model draws them; gyro samples
    at 100 Hz with `bias` and 0.06 deg/s noise. Per sample: (t, true pose, rate, fix or None)."""
    rng = np.random.default_rng(seed)
    pose, correlated, samples = Pose2D(0.0, 0.0, 0.3), rng.standard_normal(2), []
    decay = math.exp(-0.1 / 30.0)
    for tick in range(int(seconds * 100)):
        t = tick * 0.01
        w = 0.25 * math.sin(2 * math.pi * t / 25.0)
        rate = w + bias + math.radians(0.06) * rng.standard_normal()
        fix = None
        if tick % 10 == 0:
            correlated = decay * correlated + math.sqrt(1 - decay**2) * rng.standard_normal(2)
            white = rng.standard_normal(2)
            error = 0.2 / math.sqrt(2) * (math.sqrt(0.7) * correlated + math.sqrt(0.3) * white)
            fix = (pose.x + error[0], pose.y + error[1])
        samples.append((t, pose, rate, fix))
        pose = step_unicycle(pose, Twist(0.25, w), 0.01)
    return samples


def _float_errors(samples, config: HeadingConfig) -> tuple[float, float]:
    """Worst and RMS yaw error (deg) at the fixes after the first 10 s."""
    heading = FusedHeading(config, initial_yaw=samples[0][1].yaw)
    errors = []
    for t, pose, rate, fix in samples:
        if fix is None:
            heading.predict(t, None, rate)
            continue
        heading.update(t, fix[0], fix[1], None, rate, position_std=0.2)
        if t >= 10.0:
            errors.append(abs(wrap_angle(heading.yaw - pose.yaw)))
    return math.degrees(max(errors)), math.degrees(float(np.sqrt(np.mean(np.square(errors)))))


@pytest.mark.parametrize("seed", [0, 2])
def test_fused_heading_takes_courses_along_curves_under_a_float_fix(seed: int) -> None:
    """Under RTK float a course needs a 2 m chord (10 sigmas): 8 s of driving, along which the
    robot turns. The chord's course is compared with the gyro's travel direction averaged over
    it, so curves still correct the heading: a gyro with a 0.0015 rad/s bias (1.7 sigma of the
    default IMU's) stays within 7.5 deg. Giving chords up after 0.5 deg of turn, as a filter
    that takes only straight chords would, leaves the bias to run: 10 deg in 120 s."""
    samples = _curves_under_a_float_fix(seed, bias=0.0015)
    worst, rms = _float_errors(samples, HeadingConfig())
    worst_straight, rms_straight = _float_errors(
        samples, HeadingConfig(chord_turn_max=math.radians(0.5))
    )
    assert worst < 7.5
    assert rms < 3.5
    assert worst_straight > 9.5
    assert rms < 0.55 * rms_straight


def test_the_gyro_bias_prior_comes_from_the_imu() -> None:
    """Unset, the prior is twice the IMU's gyro_bias (the runner fills it); a filter built
    without an IMU takes twice the default IMU's; a value set in YAML stays."""
    from husky_sim.sensors.imu import ImuConfig

    assert DEFAULT_BIAS_PRIOR == pytest.approx(2.0 * ImuConfig().gyro_bias)
    assert HeadingConfig().initial_bias_std is None
    filled = heading_for_imu(HeadingConfig(), ImuConfig(gyro_bias=math.radians(0.5)))
    assert filled.initial_bias_std == pytest.approx(2.0 * math.radians(0.5))
    assert FusedHeading(filled).covariance[1, 1] == pytest.approx(math.radians(1.0) ** 2)
    assert FusedHeading(HeadingConfig()).covariance[1, 1] == pytest.approx(DEFAULT_BIAS_PRIOR**2)
    kept = heading_for_imu(HeadingConfig(initial_bias_std=0.01), ImuConfig())
    assert kept.initial_bias_std == 0.01
    assert heading_for_imu(HeadingConfig(), ImuConfig(gyro_bias=0.0)).initial_bias_std == 1e-4
