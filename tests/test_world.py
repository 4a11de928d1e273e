"""The world builder: classes, obstacle placement, seeded scatter, terrain."""

import numpy as np
import pytest

from husky_sim.scenario import WORLDS_DIR
from husky_sim.sim.semantics import CLASS_IDS
from husky_sim.sim.world import build_world
from husky_sim.sim.world_config import (
    ObstacleConfig,
    ScatterConfig,
    TerrainConfig,
    WorldConfig,
    jittered,
    load_world,
)


def test_every_geom_has_a_class_and_obstacles_sit_where_configured():
    config = WorldConfig(
        obstacles=(
            ObstacleConfig(type="wall", pos=(5.0, 2.0), size=(4.0, 0.3, 2.0)),
            ObstacleConfig(type="tree", pos=(-4.0, 3.0)),
            ObstacleConfig(type="car", pos=(0.0, -6.0), yaw=0.5),
        )
    )
    world = build_world(config)
    model, semantics = world.compile()
    data_names = {model.geom(i).name: i for i in range(model.ngeom)}
    wall = data_names["obstacle_000_wall"]
    assert semantics.class_name(wall) == "wall" and not semantics.traversable[wall]
    assert np.allclose(model.geom_pos[wall][:2], [5.0, 2.0])
    assert model.geom_size[wall][2] * 2 == pytest.approx(2.0 + 0.1)  # 0.1 m buried
    assert semantics.class_name(data_names["obstacle_001_tree_trunk"]) == "tree"
    assert semantics.class_name(data_names["obstacle_002_car_body"]) == "car"
    terrain = data_names["terrain"]
    assert semantics.class_name(terrain) == "grass" and semantics.traversable[terrain]
    assert semantics.is_robot.sum() >= 9  # chassis, bumpers, plate, housing, 4 wheels + visuals
    assert not np.any(semantics.class_id == CLASS_IDS["unknown"])
    assert semantics.is_obstacle[wall] and not semantics.is_obstacle[terrain]


def test_scatter_is_reproducible_and_respects_keepout():
    config = WorldConfig(
        seed=5,
        keepout=((0.0, 0.0, 6.0),),
        scatter=(ScatterConfig(type="rock", count=40, region=(-25, -25, 25, 25)),),
    )
    first = build_world(config).obstacles
    second = build_world(config).obstacles
    assert first == second and len(first) == 40
    assert all(np.hypot(o.x, o.y) > 6.0 for o in first)
    other = build_world(WorldConfig(seed=6, scatter=config.scatter)).obstacles
    assert other != first


def test_fractal_terrain_is_seeded_and_bounded():
    terrain = TerrainConfig(type="fractal", amplitude=0.5, resolution=0.5)
    a = build_world(WorldConfig(size=(20, 20), seed=1, terrain=terrain))
    b = build_world(WorldConfig(size=(20, 20), seed=1, terrain=terrain))
    assert np.array_equal(a.heights.heights, b.heights.heights)
    assert a.heights.heights.shape == (41, 41)
    assert np.ptp(a.heights.heights) == pytest.approx(0.5)
    model, semantics = a.compile()
    assert model.nhfield == 1


def test_height_file_npy(tmp_path):
    heights = np.outer(np.linspace(0, 1, 11), np.ones(21))  # rises along +y to 1 m
    np.save(tmp_path / "hill.npy", heights)
    config = WorldConfig(
        size=(20, 10), terrain=TerrainConfig(type="file", file="hill.npy"), base_dir=str(tmp_path)
    )
    world = build_world(config)
    assert world.ground_height(0.0, 5.0) == pytest.approx(1.0)
    assert world.ground_height(0.0, 0.0) == pytest.approx(0.5)


def test_obstacle_course_has_the_route_obstacles():
    world = build_world(load_world(WORLDS_DIR / "obstacle_course.yaml"))
    types = [o.type for o in world.obstacles]
    assert len(world.obstacles) > 150
    assert {"wall", "tree", "car", "box", "rock", "building"} <= set(types)
    # every waypoint of the 12-point loop is clear of obstacles
    for k in range(12):
        angle = np.radians(30 * k)
        x, y = 18 * np.cos(angle), 18 * np.sin(angle)
        assert all(np.hypot(o.x - x, o.y - y) > o.footprint_radius + 0.5 for o in world.obstacles)


def test_jittered_variants_are_seeded_small_moves_of_the_placed_obstacles():
    world = load_world(WORLDS_DIR / "obstacle_course.yaml")
    first, again = (jittered(world, np.random.default_rng([3, 1000])) for _ in range(2))
    other = jittered(world, np.random.default_rng([4, 1000]))
    assert first == again and first != other and first.seed != world.seed
    assert len(first.obstacles) == len(world.obstacles)
    for before, after in zip(world.obstacles, first.obstacles, strict=True):
        assert before.type == after.type and before.extents == after.extents
        assert max(abs(a - b) for a, b in zip(before.pos, after.pos, strict=True)) <= 0.5
        assert 0 < abs(after.yaw - before.yaw) <= np.radians(10.0)
