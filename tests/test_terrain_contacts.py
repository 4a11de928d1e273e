"""Wheel contacts on a heightfield: terrain spheres there, ellipsoids everywhere else."""

import mujoco
import numpy as np
import pytest

from husky_sim.sim.husky import SCENE_XML
from husky_sim.sim.simulation import Simulation
from husky_sim.sim.world import HEIGHTFIELD_CONTYPE, build_world
from husky_sim.sim.world_config import ObstacleConfig, TerrainConfig, WorldConfig
from husky_sim.types import Twist

WHEELS = ("front_left_wheel", "front_right_wheel", "rear_left_wheel", "rear_right_wheel")
HULL = ("chassis", "front_bumper", "rear_bumper", "top_plate", "lidar_housing")


def rough_world(**terrain) -> WorldConfig:
    return WorldConfig(
        size=(20.0, 20.0),
        terrain=TerrainConfig(type="fractal", amplitude=0.4, **terrain),
        obstacles=(ObstacleConfig(type="rock", pos=(1.5, 0.0), size=(1.0, 1.2, 0.15)),),
    )


def contact_names(sim: Simulation) -> set[tuple[str, str]]:
    model, data = sim.model, sim.data
    return {
        tuple(sorted((model.geom(int(a)).name, model.geom(int(b)).name)))
        for a, b in data.contact.geom[: data.ncon]
    }


def test_terrain_spheres_are_massless_wheel_twins_with_the_wheel_contact_parameters():
    model = mujoco.MjModel.from_xml_path(str(SCENE_XML))
    for wheel in WHEELS:
        ellipsoid, sphere = model.geom(wheel), model.geom(f"{wheel}_terrain")
        assert sphere.bodyid == ellipsoid.bodyid
        assert int(sphere.type[0]) == mujoco.mjtGeom.mjGEOM_SPHERE
        assert sphere.size[0] == pytest.approx(ellipsoid.size[0]) == pytest.approx(0.1651)
        np.testing.assert_array_equal(sphere.pos, ellipsoid.pos)
        for attribute in ("friction", "solref", "solimp", "condim", "margin", "gap", "priority"):
            np.testing.assert_array_equal(getattr(sphere, attribute), getattr(ellipsoid, attribute))
        assert int(sphere.group[0]) == 3
        # touches only what has the heightfield bit in its contype
        assert (int(sphere.contype[0]), int(sphere.conaffinity[0])) == (0, HEIGHTFIELD_CONTYPE)
        assert not int(ellipsoid.conaffinity[0]) & HEIGHTFIELD_CONTYPE
    for hull in HULL:
        assert int(model.geom(hull).conaffinity[0]) & HEIGHTFIELD_CONTYPE


def test_the_heightfield_is_touched_by_terrain_spheres_and_hull_only():
    sim = Simulation(build_world(rough_world()))
    model = sim.model
    terrain = model.geom("terrain")
    assert int(terrain.type[0]) == mujoco.mjtGeom.mjGEOM_HFIELD
    assert (int(terrain.contype[0]), int(terrain.conaffinity[0])) == (HEIGHTFIELD_CONTYPE, 0)
    allowed = {f"{wheel}_terrain" for wheel in WHEELS} | set(HULL)
    seen: set[tuple[str, str]] = set()
    rng = np.random.default_rng(0)
    for _ in range(30):  # 3 s of noisy driving, over the low rock ahead
        sim.step(Twist(*rng.uniform([0.3, -1.0], [1.0, 1.0])))
        seen |= contact_names(sim)
    on_terrain = {name for pair in seen if "terrain" in pair for name in pair} - {"terrain"}
    assert on_terrain and on_terrain <= allowed
    # obstacles on the heightfield still meet the wheels' ellipsoids
    on_rock = {name for pair in seen if "obstacle_000_rock" in pair for name in pair}
    assert on_rock & set(WHEELS)
    # the spheres touch nothing but the heightfield
    for pair in seen:
        if any(name.endswith("_wheel_terrain") for name in pair):
            assert "terrain" in pair
    assert sim.data.warning.number.sum() == 0


def test_a_flat_world_never_uses_the_terrain_spheres():
    """The same noisy drive on a flat plane with obstacles, with and without the spheres:
    identical states, so the drive figures on flat ground are those of the ellipsoids."""

    def run(without_spheres: bool) -> np.ndarray:
        world = build_world(
            WorldConfig(
                size=(30.0, 30.0),
                obstacles=(ObstacleConfig(type="box", pos=(1.5, 0.0), size=(0.6, 2.0, 0.5)),),
            )
        )
        if without_spheres:
            for wheel in WHEELS:
                world.spec.delete(world.spec.geom(f"{wheel}_terrain"))
        sim = Simulation(world)
        rng = np.random.default_rng(4)
        states = []
        for _ in range(30):  # 3 s, pushing against the box ahead
            sim.step(Twist(*rng.uniform([0.5, -1.0], [1.0, 1.0])))
            states.append(np.concatenate([sim.data.qpos, sim.data.qvel]))
        return np.array(states)

    with_spheres, without = run(False), run(True)
    assert np.array_equal(with_spheres, without)
    assert np.abs(with_spheres[-1, :2]).max() > 0.3  # it did move


def test_drives_straight_across_rough_terrain():
    sim = Simulation(build_world(rough_world(roughness=2.4)))
    sim.reset()
    start = sim.ground_truth()
    for _ in range(50):  # 5 s at 0.5 m/s, away from the rock
        sim.step(Twist(-0.5, 0.0))
    end = sim.ground_truth()
    assert np.hypot(end.x - start.x, end.y - start.y) == pytest.approx(2.5, rel=0.1)
    assert abs(end.y - start.y) < 0.1 * 2.5
    assert sim.data.warning.number.sum() == 0
