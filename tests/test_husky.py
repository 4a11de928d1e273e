"""The Husky model and skid-steer drive, measured on flat ground and a 15 degree ramp."""

import math

import mujoco
import numpy as np
import pytest

from husky_sim.sim.husky import SCENE_XML, DriveConfig, SkidSteerDrive
from husky_sim.sim.simulation import Simulation, StartPose
from husky_sim.sim.world import build_world
from husky_sim.sim.world_config import ObstacleConfig, TerrainConfig, WorldConfig
from husky_sim.types import Twist


@pytest.fixture(scope="module")
def flat_sim() -> Simulation:
    return Simulation(build_world(WorldConfig(size=(60.0, 60.0))))


def drive(sim: Simulation, twist: Twist, seconds: float) -> list:
    sim.reset()
    states = []
    for _ in range(int(round(seconds / sim.config.control_period))):
        sim.step(twist)
        states.append(sim.ground_truth())
    return states


def test_model_numbers_match_the_datasheet():
    model = mujoco.MjModel.from_xml_path(str(SCENE_XML))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    root = model.body("base").id
    assert model.body_subtreemass[root] == pytest.approx(73.3, abs=0.01)
    com = data.subtree_com[root]
    yaw_inertia = 0.0
    for body in range(1, model.nbody):
        rotation = data.ximat[body].reshape(3, 3)
        inertia = rotation @ np.diag(model.body_inertia[body]) @ rotation.T
        offset = data.xipos[body] - com
        yaw_inertia += inertia[2, 2] + model.body_mass[body] * (offset[0] ** 2 + offset[1] ** 2)
    assert yaw_inertia == pytest.approx(2.16, rel=0.03)
    lidar = data.site_xpos[model.site("lidar").id]
    assert lidar[2] == pytest.approx(0.70, abs=0.01)
    for site in ("imu", "gnss_antenna", "lidar"):
        assert model.site(site).id >= 0
    assert model.key("home").id == 0


def test_straight_ten_seconds_at_half_a_metre_per_second(flat_sim):
    states = drive(flat_sim, Twist(0.5, 0.0), 10.0)
    travelled = math.hypot(states[-1].x, states[-1].y)
    assert travelled == pytest.approx(5.0, rel=0.05)
    assert abs(states[-1].y) < 0.02 * travelled
    assert flat_sim.data.warning.number.sum() == 0


def test_turn_in_place_reaches_the_commanded_rate_within_a_second(flat_sim):
    states = drive(flat_sim, Twist(0.0, 0.5), 3.0)
    assert states[9].w == pytest.approx(0.5, rel=0.10)  # t = 1.0 s
    assert np.mean([s.w for s in states[10:]]) == pytest.approx(0.5, rel=0.10)
    assert math.hypot(states[-1].x, states[-1].y) < 0.1


def test_circle_radius_one_metre(flat_sim):
    states = drive(flat_sim, Twist(0.3, 0.3), 25.0)
    points = np.array([(s.x, s.y) for s in states[50:]])
    x, y = points[:, 0], points[:, 1]
    design = np.c_[2 * x, 2 * y, np.ones_like(x)]
    cx, cy, c = np.linalg.lstsq(design, x * x + y * y, rcond=None)[0]
    assert math.sqrt(c + cx * cx + cy * cy) == pytest.approx(1.0, rel=0.10)


def test_climbs_a_fifteen_degree_slope():
    length = 8.0
    height = length * math.tan(math.radians(15.0))
    ramp = ObstacleConfig(type="ramp", pos=(6.0, 0.0), size=(length, 3.0, height))
    sim = Simulation(build_world(WorldConfig(obstacles=(ramp,))), start=StartPose(0.0, 0.0, 0.0))
    states = [sim.ground_truth()]
    for _ in range(200):
        sim.step(Twist(0.5, 0.0))
        states.append(sim.ground_truth())
    pitches = [s.pitch for s in states]
    assert min(pitches) == pytest.approx(-math.radians(15.0), abs=math.radians(1.5))  # nose up
    on_ramp = [s.v for s in states if 4.0 < s.x < 8.0]
    assert np.mean(on_ramp) > 0.4
    assert max(s.z for s in states) > 0.8 * height
    assert sim.data.warning.number.sum() == 0


def test_drive_limits_and_kinematics():
    model = mujoco.MjModel.from_xml_path(str(SCENE_XML))
    drive_ = SkidSteerDrive(DriveConfig(), model)
    clipped = drive_.clip(Twist(3.0, -5.0))
    assert (clipped.v, clipped.w) == (1.0, -2.0)
    assert drive_.clip(Twist(float("nan"), 0.2)) == Twist(0.0, 0.2)
    left, right = drive_.wheel_speeds(Twist(0.0, 1.0))
    assert right == pytest.approx(-left)
    assert right == pytest.approx(0.55 * 1.875 / 2 / 0.1651)
    data = mujoco.MjData(model)
    drive_.apply(data, Twist(1.0, 0.0))  # one 20 ms update: 3 m/s^2 limit -> 0.06 m/s
    assert drive_.current.v == pytest.approx(0.06)


@pytest.mark.parametrize("terrain", ["flat", "fractal"])
def test_every_scene_steps_under_noisy_commands_without_warnings(terrain):
    world = WorldConfig(
        size=(30.0, 30.0),
        terrain=TerrainConfig(type=terrain, amplitude=0.4),
        obstacles=(ObstacleConfig(type="rock", pos=(3.0, 1.0)),),
    )
    sim = Simulation(build_world(world))
    rng = np.random.default_rng(0)
    for _ in range(50):  # 5 s
        sim.step(Twist(*rng.uniform([-1.0, -2.0], [1.0, 2.0])))
    assert sim.data.warning.number.sum() == 0
    assert np.all(np.isfinite(sim.data.qpos))


def test_scene_xml_steps_cleanly():
    model = mujoco.MjModel.from_xml_path(str(SCENE_XML))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    rng = np.random.default_rng(1)
    for _ in range(250):
        data.ctrl[:] = rng.uniform(-6, 6, model.nu)
        mujoco.mj_step(model, data, nstep=10)
    assert data.warning.number.sum() == 0


# Body masses (kg) and principal inertias (kg m^2) of world, base and the four wheels, as
# compiled before the wheels got their visual twins: the twins must not change the physics.
BODY_MASSES = [0.0, 62.752, 2.637, 2.637, 2.637, 2.637]
WHEEL_INERTIA = [0.0160984274805, 0.028751748948, 0.0160984274805]
BODY_INERTIAS = [[0.0, 0.0, 0.0], [0.98, 1.30, 0.59]] + [WHEEL_INERTIA] * 4
WHEELS = ("front_left_wheel", "front_right_wheel", "rear_left_wheel", "rear_right_wheel")


def test_wheels_have_massless_visual_twins_that_never_collide():
    model = mujoco.MjModel.from_xml_path(str(SCENE_XML))
    np.testing.assert_allclose(model.body_mass, BODY_MASSES, rtol=1e-12)
    np.testing.assert_allclose(model.body_inertia, BODY_INERTIAS, rtol=1e-9)
    np.testing.assert_allclose(model.body_ipos[1], [0.0, 0.0, 0.24])
    np.testing.assert_allclose(model.body_ipos[2:], 0.0)
    for wheel in WHEELS:
        collision, visual = model.geom(wheel), model.geom(f"{wheel}_visual")
        assert visual.bodyid == collision.bodyid == model.body(wheel).id
        assert (int(visual.group[0]), int(collision.group[0])) == (2, 3)
        assert (int(visual.contype[0]), int(visual.conaffinity[0])) == (0, 0)
        assert int(visual.type[0]) == mujoco.mjtGeom.mjGEOM_CYLINDER
        np.testing.assert_allclose(visual.size[:2], [0.1651, 0.05715])
        # the cylinder's axis is the axle (body y), like the hinge
        axis = np.zeros(9)
        mujoco.mju_quat2Mat(axis, visual.quat)
        np.testing.assert_allclose(axis.reshape(3, 3)[:, 2], [0.0, 1.0, 0.0], atol=1e-12)
    # Every robot geom a renderer shows (groups 0-2) has no contact; collisions are group 3.
    robot = model.geom_bodyid > 0
    shown = robot & (model.geom_group <= 2)
    assert shown.sum() == 12  # 8 on the base, 4 tyres
    assert not np.any(model.geom_contype[shown] | model.geom_conaffinity[shown])


def test_visual_twins_leave_a_driven_run_unchanged():
    """The same noisy drive with and without the wheels' visual geoms: identical states."""

    def run(without_twins: bool) -> np.ndarray:
        world = build_world(WorldConfig(size=(30.0, 30.0)))
        if without_twins:
            for wheel in WHEELS:
                world.spec.delete(world.spec.geom(f"{wheel}_visual"))
        sim = Simulation(world)
        rng = np.random.default_rng(3)
        states = []
        for _ in range(20):  # 2 s
            sim.step(Twist(*rng.uniform([-1.0, -2.0], [1.0, 2.0])))
            states.append(np.concatenate([sim.data.qpos, sim.data.qvel]))
        return np.array(states)

    with_twins, without = run(False), run(True)
    assert np.array_equal(with_twins, without)
    assert np.abs(with_twins[-1, :2]).max() > 0.01  # it did move


def test_visual_twins_leave_the_lidar_self_occlusion_mask_unchanged():
    """The tyres sit below the OS1's -22.5 deg lowest beam: the rays the robot blocks (2.6 % of
    1024 x 128) are the same with and without them."""
    from husky_sim.sensors.lidar import Lidar, LidarConfig
    from husky_sim.sensors.raycast import Raycaster

    def mask(without_twins: bool) -> np.ndarray:
        world = build_world(WorldConfig(size=(20.0, 20.0)))
        if without_twins:
            for wheel in WHEELS:
                world.spec.delete(world.spec.geom(f"{wheel}_visual"))
        model, semantics = world.compile()
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        raycaster = Raycaster.from_model(model, data, semantics, threads=1)
        lidar = Lidar(LidarConfig(), model, semantics, np.random.default_rng(0), raycaster)
        return lidar.self_occluded

    with_twins, without = mask(False), mask(True)
    assert with_twins.shape == (1024 * 128,)
    assert np.array_equal(with_twins, without)
    assert with_twins.mean() == pytest.approx(0.026, abs=0.002)
