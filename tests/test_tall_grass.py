"""Tall grass for the LiDAR (porous: Beer-Lambert re-draw of the returns), and return dropout."""

import math

import mujoco
import numpy as np
import pytest

from husky_sim.sensors.lidar import Lidar, LidarConfig, to_world
from husky_sim.sensors.point_cloud import POINT_DTYPE
from husky_sim.sensors.raycast import Raycaster
from husky_sim.sensors.tall_grass import TallGrass
from husky_sim.sim.semantics import CLASS_IDS
from husky_sim.sim.simulation import Simulation, StartPose
from husky_sim.sim.world import build_world
from husky_sim.sim.world_config import ObstacleConfig, WorldConfig

GRASS = CLASS_IDS["tall_grass"]
HEIGHT = 0.8  # m, the patch's grass height


@pytest.fixture(scope="module")
def meadow():
    """Flat ground; a 6 x 4 m patch of 0.8 m grass centred 6 m ahead of the robot."""
    patch = ObstacleConfig("tall_grass", (6.0, 0.0), 0.0, (6.0, 4.0, HEIGHT))
    world = build_world(WorldConfig(size=(40.0, 40.0), obstacles=(patch,)))
    sim = Simulation(world, start=StartPose(0.0, 0.0, 0.0))
    raycaster = Raycaster.from_model(sim.model, sim.data, sim.semantics)
    return sim, raycaster


def _sweep(meadow, seed=0, **overrides):
    sim, raycaster = meadow
    config = LidarConfig(motion_distortion=False, **overrides)
    lidar = Lidar(config, sim.model, sim.semantics, np.random.default_rng(seed), raycaster)
    mujoco.mj_forward(sim.model, sim.data)
    return lidar, lidar.sample(sim.data)


def test_grass_returns_lie_inside_the_patch_and_spread_through_its_height(meadow):
    _, cloud = _sweep(meadow)
    world = to_world(cloud)
    grass = cloud.points["label"] == GRASS
    assert grass.sum() > 500
    assert cloud.points["traversable"][grass].all()
    x, y, z = world[grass].T
    assert x.min() > 3.0 - 0.05 and x.max() < 9.0 + 0.05 and np.abs(y).max() < 2.0 + 0.05
    assert z.min() > -0.05 and z.max() < HEIGHT + 0.05
    assert np.percentile(z, 90) - np.percentile(z, 10) > 0.2  # scattered, not one surface
    # Some rays reach the ground under the grass.
    inside = (np.abs(world[:, 0] - 6.0) < 2.5) & (np.abs(world[:, 1]) < 1.5) & ~grass
    assert inside.sum() > 20 and np.abs(world[inside, 2]).max() < 0.05


def test_the_scene_leaves_the_grass_box_out(meadow):
    sim, raycaster = meadow
    origin = np.array([[6.0, 0.0, 3.0]])
    down = np.array([[0.0, 0.0, -1.0]])
    for hits in (raycaster.cast(origin, down), raycaster.cast_exact(sim.data, origin, down)):
        assert hits.distance[0] == pytest.approx(3.0, abs=1e-4)  # the ground, not the box top
        assert sim.semantics.class_id[hits.geom_id[0]] != GRASS


def test_beer_lambert_catch_fraction_and_depths(meadow):
    """Synthetic returns on the ground in the patch, from a sensor 2 m up: a ray descending at
    angle a crosses HEIGHT / sin(a) m of grass; the catch fraction is 1 - exp(-k L)."""
    sim, _ = meadow
    extinction = 2.0
    grass = TallGrass(sim.model, sim.semantics, extinction, 0.4)
    position = np.array([6.0, 0.0, 2.0])
    count = 20000
    rng = np.random.default_rng(1)
    angle = math.radians(60.0)
    bearing = rng.uniform(-math.pi, math.pi, count)
    reach = 2.0 / math.tan(angle)  # the ground point 2 m below along a 60 deg ray
    points = np.zeros(count, dtype=POINT_DTYPE)
    points["x"] = reach * np.cos(bearing)
    points["y"] = reach * np.sin(bearing)
    points["z"] = -2.0
    points["range"] = 2.0 / math.sin(angle)
    points["label"] = CLASS_IDS["grass"]
    out = grass.redraw(points, position, np.eye(3), np.random.default_rng(2), 0.3)
    caught = out["label"] == GRASS
    length = HEIGHT / math.sin(angle)
    assert caught.mean() == pytest.approx(1.0 - math.exp(-extinction * length), abs=0.015)
    depth = 2.0 / math.sin(angle) - out["range"][caught]  # back from the ground, along the ray
    assert depth.min() >= 0.0 and depth.max() <= length + 1e-5
    height = -out["z"][caught]  # below the sensor
    assert (2.0 - height).max() <= HEIGHT + 1e-5
    # Unchanged rays keep their bytes.
    np.testing.assert_array_equal(out[~caught], points[~caught])


def test_returns_outside_patches_draw_nothing(meadow):
    sim, _ = meadow
    grass = TallGrass(sim.model, sim.semantics, 3.0, 0.4)
    points = np.zeros(3, dtype=POINT_DTYPE)
    points["x"] = (-5.0, -6.0, 0.0)
    points["z"] = -0.7
    rng = np.random.default_rng(0)
    state = rng.bit_generator.state
    out = grass.redraw(points, np.array([0.0, 0.0, 0.7]), np.eye(3), rng, 0.3)
    np.testing.assert_array_equal(out, points)
    assert rng.bit_generator.state == state


def test_dropout_removes_that_fraction_and_is_seeded(meadow):
    _, full = _sweep(meadow, seed=3)
    _, dropped = _sweep(meadow, seed=3, dropout=0.25)
    _, again = _sweep(meadow, seed=3, dropout=0.25)
    assert dropped.points.size / full.points.size == pytest.approx(0.75, abs=0.02)
    np.testing.assert_array_equal(dropped.points, again.points)


def test_a_world_without_grass_keeps_its_cloud():
    world = build_world(WorldConfig(size=(30.0, 30.0)))
    sim = Simulation(world, start=StartPose(0.0, 0.0, 0.0))
    raycaster = Raycaster.from_model(sim.model, sim.data, sim.semantics)
    clouds = []
    for extinction in (0.5, 8.0):  # grass settings cannot matter without grass
        config = LidarConfig(grass_extinction_per_m=extinction)
        lidar = Lidar(config, sim.model, sim.semantics, np.random.default_rng(5), raycaster)
        assert not lidar.tall_grass
        clouds.append(lidar.sample(sim.data).points)
    np.testing.assert_array_equal(clouds[0], clouds[1])
