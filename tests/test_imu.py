"""UM7 IMU: gravity and zero rate at rest, bias walk, attitude errors, yaw drift, sensor lookup."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from husky_sim.errors import InputError
from husky_sim.sensors.imu import (
    STANDARD_GRAVITY,
    Imu,
    ImuConfig,
    ImuReading,
    NormalDraws,
    euler_to_quaternion,
    quaternion_to_euler,
)

ROBOT_XML = """
<mujoco>
  <option timestep="0.002" gravity="0 0 {gravity}"/>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1"/>
    <body name="robot" pos="0 0 0.2" euler="0 0 {yaw}">
      <freejoint/>
      <geom name="chassis" type="box" size="0.5 0.35 0.2" mass="50"/>
      <site name="imu" pos="0.1 0 0.05"/>
    </body>
  </worldbody>
  <sensor>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_accelerometer" site="imu"/>
    <framequat name="imu_orientation" objtype="site" objname="imu"/>
  </sensor>
</mujoco>"""
YAW_DEG = 30.0


def robot(gravity: float = -9.80665) -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = mujoco.MjModel.from_xml_string(ROBOT_XML.format(gravity=gravity, yaw=YAW_DEG))
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=500)  # settle on the floor
    return model, data


def record(imu: Imu, model, data, seconds: float, rate: float = 100.0) -> list[ImuReading]:
    steps = int(round(1.0 / (rate * model.opt.timestep)))
    readings = []
    for _ in range(int(seconds * rate)):
        mujoco.mj_step(model, data, nstep=steps)
        readings.append(imu.sample(data))
    return readings


@pytest.fixture(scope="module")
def resting():
    model, data = robot()
    imu = Imu(ImuConfig(), model, np.random.default_rng(0))
    return imu, record(imu, model, data, 5.0)


def test_at_rest_reads_gravity_and_zero_rate(resting):
    imu, readings = resting
    acceleration = np.array([reading.linear_acceleration for reading in readings])
    rate = np.array([reading.angular_velocity for reading in readings])
    milli_g = 1e-3 * STANDARD_GRAVITY
    # Mean: gravity (up, level site) plus the accelerometer bias (2 mg sigma) within 4 sigma.
    assert np.allclose(acceleration.mean(axis=0), [0, 0, STANDARD_GRAVITY], atol=8 * milli_g)
    assert np.allclose(acceleration.std(axis=0), 4 * milli_g, rtol=0.15)
    assert np.allclose(rate.mean(axis=0), 0.0, atol=math.radians(0.2))
    assert np.allclose(rate.std(axis=0), math.radians(0.06), rtol=0.15)
    assert np.allclose(rate.mean(axis=0), imu.gyro_bias, atol=math.radians(0.02))
    assert readings[0].linear_acceleration_covariance[2, 2] == pytest.approx((4 * milli_g) ** 2)


def test_static_attitude_within_the_um7_bounds(resting):
    _, readings = resting
    euler = np.array([reading.roll_pitch_yaw() for reading in readings])
    assert np.max(np.abs(np.degrees(euler[:, :2]))) < 1.0
    assert np.max(np.abs(np.degrees(euler[:, 2]) - YAW_DEG)) < 3.0
    sigma = np.sqrt(np.diag(readings[0].orientation_covariance))
    assert np.degrees(sigma) == pytest.approx([1 / 3, 1 / 3, 1.0])


def test_yaw_drifts_at_a_constant_rate():
    model, data = robot()
    config = ImuConfig(yaw_drift_deg_per_min=2.0, roll_pitch_error_static=0.0, yaw_error_static=0.0)
    imu = Imu(config, model, np.random.default_rng(2))
    readings = record(imu, model, data, 30.0, rate=10.0)
    yaw = np.unwrap([reading.roll_pitch_yaw()[2] for reading in readings])
    elapsed = np.array([reading.stamp for reading in readings]) - readings[0].stamp
    assert imu.yaw_drift_rate != 0.0
    assert np.allclose(yaw - math.radians(YAW_DEG), imu.yaw_drift_rate * elapsed, atol=1e-5)


def test_bias_random_walk_grows_with_the_square_root_of_time():
    model, data = robot()
    walk = math.radians(0.01)
    config = dataclasses.replace(ImuConfig(), gyro_bias=0.0, gyro_bias_walk=walk)
    steps = []
    for seed in range(200):
        imu = Imu(config, model, np.random.default_rng(seed))
        data.time = 0.0
        imu.sample(data)
        data.time = 100.0
        imu.sample(data)
        steps.append(imu.gyro_bias.copy())
    assert np.std(steps) == pytest.approx(walk * 10.0, rel=0.15)


def test_rate_and_motion_figures_when_spinning():
    model, data = robot(gravity=0.0)
    data.qpos[2] = 1.0  # floating clear of the floor
    data.qvel[:] = [0, 0, 0, 0, 0, 0.8]
    imu = Imu(ImuConfig(), model, np.random.default_rng(3))
    readings = record(imu, model, data, 1.0)
    rate = np.array([reading.angular_velocity for reading in readings])
    assert np.allclose(rate.mean(axis=0), [0, 0, 0.8], atol=math.radians(0.3))
    sigma = np.degrees(np.sqrt(np.diag(readings[-1].orientation_covariance)))
    assert sigma == pytest.approx([1.0, 1.0, 5 / 3])  # the moving figures


def test_deterministic_for_a_seed():
    model, data = robot()
    first = record(Imu(ImuConfig(), model, np.random.default_rng(9)), model, data, 0.2)
    model, data = robot()
    second = record(Imu(ImuConfig(), model, np.random.default_rng(9)), model, data, 0.2)
    for one, two in zip(first, second, strict=True):
        assert np.array_equal(one.angular_velocity, two.angular_velocity)
        assert np.array_equal(one.orientation, two.orientation)


def test_the_noise_streams_of_a_seed_are_those_of_one_draw_per_use():
    """Values recorded with the per-sample numpy form (before block draws): the same seed gives
    the same readings, so results published from earlier runs stay reproducible."""
    model, data = robot()
    imu = Imu(ImuConfig(), model, np.random.default_rng(9))
    for _ in range(20):
        mujoco.mj_step(model, data, nstep=5)
        data.qvel[5] = 0.5  # turning: the moving attitude figures
        reading = imu.sample(data)
    expected_rate = [0.0008328552964742081, 0.0001555814919410412, 0.2000914937117631]
    expected_acceleration = [0.03117749532481886, -2.054363316368948, 9.583647834167166]
    expected_orientation = [
        0.9639775378353642,
        0.0032340977800538948,
        -0.001113988412689567,
        0.26596166300847646,
    ]
    assert reading.angular_velocity == pytest.approx(expected_rate, rel=1e-12, abs=1e-15)
    assert reading.linear_acceleration == pytest.approx(expected_acceleration, rel=1e-12)
    assert reading.orientation == pytest.approx(expected_orientation, rel=1e-12, abs=1e-15)
    assert np.diag(reading.orientation_covariance) == pytest.approx(
        [math.radians(1.0) ** 2, math.radians(1.0) ** 2, math.radians(5 / 3) ** 2]
    )
    with pytest.raises(ValueError):  # shared between readings: read-only
        reading.angular_velocity_covariance[0, 0] = 1.0


def test_block_draws_are_the_generator_sequence():
    draws = NormalDraws(np.random.default_rng(4), block=7)
    taken = [value for count in (3, 3, 5, 1, 9, 3) for value in draws.take(count)]
    assert taken == np.random.default_rng(4).standard_normal(24).tolist()


def test_missing_sensors_are_reported_by_site():
    xml = ROBOT_XML.format(gravity=-9.81, yaw=0).replace('<gyro name="imu_gyro" site="imu"/>', "")
    model = mujoco.MjModel.from_xml_string(xml)
    with pytest.raises(InputError, match="gyro sensor on site 'imu'"):
        Imu(ImuConfig(), model, np.random.default_rng(0))
    with pytest.raises(InputError, match="no site named 'imu_link'"):
        Imu(ImuConfig(site="imu_link"), model, np.random.default_rng(0))


def test_euler_quaternion_round_trip():
    angles = np.array([0.1, -0.2, 2.5])
    quaternion = euler_to_quaternion(angles)
    assert np.linalg.norm(quaternion) == pytest.approx(1.0)
    assert quaternion_to_euler(quaternion) == pytest.approx(angles)
    matrix = np.zeros(9)
    mujoco.mju_quat2Mat(matrix, quaternion)
    yaw = math.atan2(matrix[3], matrix[0])  # Z-Y-X: yaw from the first column
    assert yaw == pytest.approx(2.5)
