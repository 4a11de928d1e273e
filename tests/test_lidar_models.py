"""Named LiDAR models (datasheet beam tables), their fill-in of LidarConfig, and the mount."""

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from husky_sim.config import from_mapping
from husky_sim.errors import InputError
from husky_sim.sensors.lidar_config import LidarConfig
from husky_sim.sensors.lidar_models import (
    MODEL_NAMES,
    apply_mount,
    lidar_model,
    rpy_to_quaternion,
)
from husky_sim.sim.world import build_world
from husky_sim.sim.world_config import ObstacleConfig, WorldConfig

# name: beams, highest and lowest elevation (deg), spacing (deg) of the evenly spaced part
DATASHEET = {
    "OS1-64": (64, 22.5, -22.5, 45.0 / 63),
    "OS1-128": (128, 22.5, -22.5, 45.0 / 127),
    "OS0-128": (128, 45.0, -45.0, 90.0 / 127),
    "VLP-16": (16, 15.0, -15.0, 2.0),
    "HDL-32E": (32, 10.67, -30.67, 4.0 / 3.0),
}


@pytest.fixture(scope="module")
def husky() -> tuple[mujoco.MjModel, object]:
    """The Husky on flat ground inside four 8 m high walls 12 m away (the upward beams hit)."""
    walls = tuple(
        ObstacleConfig(type="building", pos=pos, yaw=yaw, size=(25.0, 1.0, 8.0))
        for pos, yaw in (((12.5, 0.0), math.pi / 2), ((-12.5, 0.0), math.pi / 2))
        + (((0.0, 12.5), 0.0), ((0.0, -12.5), 0.0))
    )
    return build_world(WorldConfig(size=(30.0, 30.0), obstacles=walls)).compile()


def test_every_model_has_its_datasheet_beams_and_spacing():
    assert set(MODEL_NAMES) == {"OS1-64", "OS1-128", "OS0-128", "VLP-16", "HDL-32E", "HDL-64E"}
    for name, (beams, highest, lowest, spacing) in DATASHEET.items():
        altitudes = lidar_model(name).altitudes_deg()
        assert altitudes.shape == (beams,), name
        assert altitudes[0] == pytest.approx(highest, abs=0.01), name
        assert altitudes[-1] == pytest.approx(lowest, abs=0.01), name
        assert np.all(np.diff(altitudes) < 0), name  # ring 0 highest, no repeats
        assert -np.diff(altitudes) == pytest.approx(np.full(beams - 1, spacing), abs=0.011), name


def test_the_hdl_64e_has_two_blocks_of_32_lasers():
    altitudes = lidar_model("HDL-64E").altitudes_deg()
    assert altitudes.shape == (64,)
    upper, lower = altitudes[:32], altitudes[32:]
    assert (upper[0], upper[-1]) == pytest.approx((2.0, -8.33), abs=0.01)
    assert (lower[0], lower[-1]) == pytest.approx((-8.83, -24.33), abs=0.01)
    assert -np.diff(upper) == pytest.approx(np.full(31, 1.0 / 3.0), abs=0.011)
    assert -np.diff(lower) == pytest.approx(np.full(31, 0.5), abs=0.011)
    assert 26.0 <= altitudes[0] - altitudes[-1] <= 26.9  # datasheet: 26.9 deg over real units


def test_velodyne_columns_follow_the_rate_and_ouster_columns_do_not():
    vlp = lidar_model("VLP-16")
    assert [vlp.default_columns(rate) for rate in (5.0, 10.0, 20.0)] == [3600, 1800, 900]
    assert lidar_model("HDL-32E").default_columns(10.0) == pytest.approx(2170, abs=5)
    assert lidar_model("HDL-64E").default_columns() == pytest.approx(2083, abs=5)
    assert lidar_model("OS1-128").default_columns(20.0) == 1024
    # Points per second near the datasheets' (single return).
    for name, per_second in (("VLP-16", 3.0e5), ("HDL-32E", 7.0e5), ("HDL-64E", 1.33e6)):
        sensor = lidar_model(name)
        assert sensor.beams * sensor.default_columns(10.0) * 10.0 == pytest.approx(
            per_second, rel=0.05
        ), name


def test_the_default_config_is_the_former_os1_128():
    config = LidarConfig()
    assert (config.model, config.beams, config.columns, config.rate_hz) == (
        "OS1-128",
        128,
        1024,
        10,
    )
    assert config.vertical_fov == pytest.approx((math.radians(-22.5), math.radians(22.5)))
    assert config.beam_altitudes == ()
    assert (config.min_range_m, config.max_range_m) == (0.8, 120.0)
    assert (config.range_noise_m, config.range_resolution_m) == (0.015, 0.012)
    assert (config.dropout, config.grass_extinction_per_m) == (0.0, 3.0)
    assert config.mount_height_m == pytest.approx(0.70)
    assert from_mapping(LidarConfig, {}) == config == LidarConfig(model="OS1-128")


def test_a_model_fills_what_is_not_given_and_explicit_values_win():
    config = from_mapping(LidarConfig, {"model": "VLP-16", "max_range_m": 80}, where="lidar")
    assert (config.beams, config.columns, config.max_range_m, config.min_range_m) == (
        16,
        1800,
        80.0,
        0.4,
    )
    assert np.degrees(config.altitudes()) == pytest.approx(np.arange(15.0, -16.0, -2.0))
    assert LidarConfig(model="VLP-16", rate_hz=20.0).columns == 900
    assert LidarConfig(model="VLP-16", columns=1000).columns == 1000  # any count for Velodyne
    # Explicit beams or field of view without a table: uniform beams, not the model's table.
    narrow = LidarConfig(model="HDL-32E", beams=8, vertical_fov=(math.radians(-10), 0.0))
    assert narrow.beam_altitudes == ()
    assert np.degrees(narrow.altitudes()) == pytest.approx(np.linspace(0.0, -10.0, 8))
    assert LidarConfig(model="OS0-128", range_noise_m=0.0).range_noise_m == 0.0


def test_replace_takes_the_new_models_values_but_keeps_the_explicit_ones():
    vlp = LidarConfig(model="VLP-16", max_range_m=80.0)
    hdl = dataclasses.replace(vlp, model="HDL-64E")
    assert hdl == LidarConfig(model="HDL-64E", max_range_m=80.0)
    assert (hdl.beams, hdl.columns, hdl.min_range_m, hdl.max_range_m) == (64, 2083, 0.9, 80.0)
    back = dataclasses.replace(hdl, model="OS1-128", max_range_m=100.0)
    assert back == LidarConfig(max_range_m=100.0)
    # A changed value becomes explicit and survives the next model change.
    fast = dataclasses.replace(LidarConfig(model="VLP-16"), rate_hz=20.0)
    assert fast.columns == 900
    assert dataclasses.replace(fast, model="HDL-32E").rate_hz == 20.0
    assert dataclasses.replace(LidarConfig(), columns=512).columns == 512
    assert dataclasses.replace(LidarConfig(), enabled=False) == LidarConfig(enabled=False)


@pytest.mark.parametrize(
    ("mapping", "field"),
    [
        ({"model": "VLP-32"}, "model"),
        ({"rate_hz": 15}, "rate_hz"),
        ({"model": "VLP-16", "rate_hz": 25}, "rate_hz"),
        ({"model": "OS0-128", "columns": 1800}, "columns"),
        ({"columns": 2048, "rate_hz": 20}, "columns"),
        ({"mount_position": [0.2, 0.0]}, "mount_position"),
        ({"mount_position": [0.2, 0.0, float("nan")]}, "mount_position"),
        ({"mount_position": [0.2, 0.0, 0.1]}, "mount_position"),
        ({"mount_position": [0.2, 0.0, 3.5]}, "mount_position"),
        ({"mount_rpy": [0.0, 10.0]}, "mount_rpy"),
        ({"dropout": 0.95}, "dropout"),
        ({"grass_extinction_per_m": 0.0}, "grass_extinction_per_m"),
    ],
)
def test_yaml_errors_name_the_field(mapping: dict, field: str):
    with pytest.raises(InputError, match=rf"^lidar\.{field}: ") as error:
        from_mapping(LidarConfig, mapping, where="lidar")
    assert "\n" not in str(error.value)


def test_constructor_errors_name_the_field():
    with pytest.raises(InputError, match=r"^model: unknown LiDAR model 'X'.*VLP-16"):
        lidar_model("X")
    with pytest.raises(InputError, match=r"^mount_position: "):
        LidarConfig(mount_position=(0.0, 0.0, math.inf))
    with pytest.raises(InputError, match=r"^mount_rpy: "):
        LidarConfig(mount_rpy=(0.0, math.nan, 0.0))
    with pytest.raises(InputError, match=r"^dropout: "):
        LidarConfig(dropout=-0.1)


def test_rpy_is_extrinsic_xyz_as_mujoco_reads_it():
    rpy = (math.radians(10.0), math.radians(-20.0), math.radians(30.0))
    expected = np.empty(4)
    mujoco.mju_euler2Quat(expected, np.asarray(rpy), "XYZ")
    assert rpy_to_quaternion(rpy) == pytest.approx(expected, abs=1e-12)


def test_apply_mount_moves_the_site_and_nothing_else(husky):
    model, _ = husky
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "lidar")
    original_pos, original_quat = model.site_pos[site].copy(), model.site_quat[site].copy()
    geom_pos = model.geom_pos.copy()
    try:
        apply_mount(model, LidarConfig())  # empty mount: unchanged
        assert np.array_equal(model.site_pos[site], original_pos)
        rpy = (math.radians(5.0), math.radians(-15.0), math.radians(90.0))
        config = from_mapping(
            LidarConfig, {"mount_position": [0.1, -0.05, 1.2], "mount_rpy": [5.0, -15.0, 90.0]}
        )
        assert config.mount_rpy == pytest.approx(rpy)
        assert config.mount_height_m == pytest.approx(1.2)
        for _ in range(2):  # idempotent
            apply_mount(model, config)
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        assert data.site_xpos[site] == pytest.approx((0.1, -0.05, 1.2), abs=1e-6)
        expected = np.empty(9)
        mujoco.mju_quat2Mat(expected, rpy_to_quaternion(rpy))
        assert data.site_xmat[site] == pytest.approx(expected, abs=1e-9)
        assert data.site_xmat[site].reshape(3, 3)[:, 0] @ (0.0, 1.0, 0.0) > 0.9  # yaw 90
        assert np.array_equal(model.geom_pos, geom_pos)
        apply_mount(model, LidarConfig(mount_position=(0.2, 0.0, 0.5)))  # keeps the rpy
        assert model.site_quat[site] == pytest.approx(rpy_to_quaternion(rpy))
        with pytest.raises(InputError, match=r"^site: no site named 'nowhere'"):
            apply_mount(model, LidarConfig(site="nowhere", mount_position=(0.0, 0.0, 1.0)))
    finally:
        model.site_pos[site], model.site_quat[site] = original_pos, original_quat


def test_a_vlp_16_low_on_the_mast_sees_16_rings_and_the_ground_where_it_should(husky):
    from husky_sim.sensors.lidar import Lidar
    from husky_sim.sensors.raycast import Raycaster

    model, semantics = husky
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "lidar")
    original_pos = model.site_pos[site].copy()
    config = LidarConfig(model="VLP-16", mount_position=(0.2, 0.0, 0.5), range_noise_m=0.0)
    try:
        apply_mount(model, config)  # Lidar.__init__ may apply it again: idempotent
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        raycaster = Raycaster.from_model(model, data, semantics)
        lidar = Lidar(config, model, semantics, np.random.default_rng(0), raycaster)
        data.time = 0.1
        cloud = lidar.sample(data)
    finally:
        model.site_pos[site] = original_pos
    points = cloud.points
    assert 0 < points.size <= 16 * 1800
    assert np.unique(points["ring"]).size == 16
    elevation = np.radians(lidar_model("VLP-16").altitudes_deg())[points["ring"]]
    ground = (elevation < math.radians(-2.0)) & (points["z"] < -0.4)
    assert ground.sum() > 7 * 1800 * 0.8  # the seven downward rings, less the robot's shadow
    expected = 0.5 / np.sin(-elevation[ground])
    assert np.abs(points["range"][ground] - expected).max() < 0.1
