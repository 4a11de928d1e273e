"""Vegetation, curbs and ditches in worlds: classes, seeded shapes, grass boxes, carved ditches,
the occupancy they make, their YAML errors, and the shipped meadow and its route."""

import math

import mujoco
import numpy as np
import pytest
from scipy import ndimage

from husky_sim.errors import InputError
from husky_sim.scenario import WORLDS_DIR, load_scenario
from husky_sim.sim.occupancy import ROBOT_RADIUS, model_occupancy, world_occupancy
from husky_sim.sim.semantics import CLASS_IDS, OBSTACLE_CLASSES, TRAVERSABLE_CLASSES
from husky_sim.sim.simulation import Simulation
from husky_sim.sim.vegetation import GRASS_ALPHA, GRASS_GROUP, grass_patches
from husky_sim.sim.world import PlacedObstacle, build_world
from husky_sim.sim.world_config import (
    ObstacleConfig,
    ScatterConfig,
    TerrainConfig,
    WorldConfig,
    load_world,
    world_from_mapping,
)
from husky_sim.types import Twist


def _geoms(model, prefix: str) -> list[int]:
    return [g for g in range(model.ngeom) if model.geom(g).name.startswith(prefix)]


def _world(*obstacles: ObstacleConfig, seed: int = 0, terrain: TerrainConfig | None = None):
    config = WorldConfig(
        size=(30.0, 30.0), seed=seed, obstacles=obstacles, terrain=terrain or TerrainConfig()
    )
    world = build_world(config)
    return world, *world.compile()


def test_each_new_type_compiles_with_its_class_and_traversable_flag():
    world, model, semantics = _world(
        ObstacleConfig(type="bush", pos=(5.0, 5.0)),
        ObstacleConfig(type="hedge", pos=(-5.0, 5.0)),
        ObstacleConfig(type="tall_grass", pos=(5.0, -5.0)),
        ObstacleConfig(type="curb", pos=(-5.0, -5.0)),
        ObstacleConfig(type="ditch", pos=(0.0, 10.0)),
    )
    expected = {"bush": False, "hedge": False, "tall_grass": True, "curb": False}
    for index, (class_name, traversable) in enumerate(expected.items()):
        geoms = _geoms(model, f"obstacle_{index:03d}_{class_name}")
        assert geoms, class_name
        assert np.all(semantics.class_id[geoms] == CLASS_IDS[class_name])
        assert np.all(semantics.traversable[geoms] == traversable)
        assert np.all(semantics.is_obstacle[geoms] == (class_name in OBSTACLE_CLASSES))
    (marker,) = _geoms(model, "obstacle_004")  # the ditch is carved; its marker no ray meets
    assert semantics.class_name(marker) == "ditch" and not semantics.traversable[marker]
    assert model.geom_rgba[marker][3] == 0.0 and model.geom_contype[marker] == 0
    assert model.geom_conaffinity[marker] == 0 and not semantics.is_obstacle[marker]
    assert "tall_grass" in TRAVERSABLE_CLASSES and "tall_grass" not in OBSTACLE_CLASSES
    assert not np.any(semantics.class_id == CLASS_IDS["unknown"])


def _in_frame(model, geom: int, obstacle: PlacedObstacle) -> np.ndarray:
    """The geom's centre in the obstacle's frame (along, across)."""
    offset = model.geom_pos[geom][:2] - [obstacle.x, obstacle.y]
    cos, sin = math.cos(obstacle.yaw), math.sin(obstacle.yaw)
    return np.array([cos * offset[0] + sin * offset[1], -sin * offset[0] + cos * offset[1]])


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4, 5])
def test_bush_is_3_to_8_ellipsoids_inside_its_extents_rising_from_the_ground(seed):
    size = (2.0, 1.4, 1.2)
    world, model, _ = _world(
        ObstacleConfig(type="bush", pos=(1.0, 2.0), yaw=0.7, size=size), seed=seed
    )
    bush = world.obstacles[0]
    parts = _geoms(model, "obstacle_000_bush")
    assert 3 <= len(parts) <= 8
    tops = []
    for geom in parts:
        along, across = _in_frame(model, geom, bush)
        semi = model.geom_size[geom]
        assert abs(along) + semi[0] <= size[0] / 2 + 1e-9
        assert abs(across) + semi[1] <= size[1] / 2 + 1e-9
        assert model.geom_pos[geom][2] - semi[2] <= 0.0  # bottom at or below the (flat) ground
        tops.append(model.geom_pos[geom][2] + semi[2])
    assert max(tops) == pytest.approx(size[2]) and max(tops) <= size[2] + 1e-9


def _shapes(seed: int) -> np.ndarray:
    _, model, _ = _world(
        ObstacleConfig(type="bush", pos=(0.0, 0.0)),
        ObstacleConfig(type="hedge", pos=(0.0, 6.0)),
        seed=seed,
    )
    geoms = _geoms(model, "obstacle_")
    return np.hstack([model.geom_pos[geoms], model.geom_size[geoms]])


def test_bush_and_hedge_shapes_are_deterministic_per_seed():
    first, again, other = _shapes(7), _shapes(7), _shapes(8)
    assert np.array_equal(first, again)
    assert first.shape != other.shape or not np.allclose(first, other)


def test_hedge_boxes_cover_its_length_inside_its_extents():
    size = (7.0, 1.0, 1.6)
    world, model, _ = _world(ObstacleConfig(type="hedge", pos=(2.0, -3.0), yaw=0.4, size=size))
    hedge = world.obstacles[0]
    spans, heights = [], []
    for geom in _geoms(model, "obstacle_000_hedge"):
        along, across = _in_frame(model, geom, hedge)
        half = model.geom_size[geom]
        assert abs(across) + half[1] <= size[1] / 2 + 1e-9
        spans.append((along - half[0], along + half[0]))
        heights.append(model.geom_pos[geom][2] + half[2])
    spans.sort()
    assert spans[0][0] == pytest.approx(-size[0] / 2) and spans[-1][1] == pytest.approx(size[0] / 2)
    assert all(nxt[0] < prev[1] for prev, nxt in zip(spans, spans[1:], strict=False))  # overlap
    assert 0.8 * size[2] - 1e-9 <= min(heights) and max(heights) <= size[2] + 1e-9
    assert np.ptp(heights) > 0.01  # jittered


def test_tall_grass_is_one_contact_free_box_in_group_4_from_the_ground_up():
    terrain = TerrainConfig(type="fractal", amplitude=0.5)
    size = (4.0, 3.0, 0.7)
    world, model, semantics = _world(
        ObstacleConfig(type="tall_grass", pos=(3.0, -2.0), yaw=0.5, size=size), terrain=terrain
    )
    (geom,) = _geoms(model, "obstacle_000_tall_grass")
    assert model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_BOX
    assert model.geom_contype[geom] == 0 and model.geom_conaffinity[geom] == 0
    assert model.geom_group[geom] == GRASS_GROUP
    assert model.geom_rgba[geom][3] == pytest.approx(GRASS_ALPHA)
    ground = world.ground_height(3.0, -2.0)
    (patch,) = grass_patches(model, semantics)
    assert patch.geom_id == geom and patch.yaw == pytest.approx(0.5)
    assert np.allclose(patch.half_extents, np.array(size) / 2)
    assert patch.centre[2] - patch.half_extents[2] == pytest.approx(ground, abs=1e-6)
    assert patch.centre[2] + patch.half_extents[2] == pytest.approx(ground + 0.7, abs=1e-6)


@pytest.mark.parametrize("terrain_type", ["flat", "fractal"])
def test_curb_stands_its_height_above_the_ground(terrain_type):
    terrain = TerrainConfig(type=terrain_type, amplitude=0.4)
    world, model, _ = _world(
        ObstacleConfig(type="curb", pos=(-2.0, 4.0), yaw=0.3, size=(5.0, 0.3, 0.15)),
        terrain=terrain,
    )
    parts = _geoms(model, "obstacle_000_curb")
    assert len(parts) == 5  # at most 1 m each
    for geom in parts:
        x, y, z = model.geom_pos[geom]
        half = model.geom_size[geom]
        assert z + half[2] - world.ground_height(x, y) == pytest.approx(0.15, abs=1e-6)
        assert z - half[2] <= world.ground_height(x, y) - 0.1 + 1e-9  # base buried


def test_ditch_carves_the_terrain_and_a_flat_world_becomes_a_heightfield():
    plane, plane_model, _ = _world()
    assert plane.heights is None
    plane_type = plane_model.geom_type[plane_model.geom("terrain").id]
    assert plane_type == mujoco.mjtGeom.mjGEOM_PLANE
    ditch = ObstacleConfig(type="ditch", pos=(2.0, 1.0), yaw=math.radians(30), size=(6, 2, 0.8))
    rock = ObstacleConfig(type="rock", pos=(2.0, 1.0), size=(0.4, 0.4, 0.4))
    world, model, semantics = _world(ditch, rock)
    assert world.heights is not None and world.heights.heights.max() == 0.0
    terrain = model.geom("terrain").id
    assert model.geom_type[terrain] == mujoco.mjtGeom.mjGEOM_HFIELD
    assert semantics.class_name(terrain) == "grass"
    assert world.ground_height(2.0, 1.0) == pytest.approx(-0.8)
    along = np.array([math.cos(math.radians(30)), math.sin(math.radians(30))])
    inside, outside = np.array([2.0, 1.0]) + 2.5 * along, np.array([2.0, 1.0]) + 3.5 * along
    assert world.ground_height(*inside) == pytest.approx(-0.8)
    assert world.ground_height(*outside) == pytest.approx(0.0)
    assert world.ground_height(-10.0, -10.0) == pytest.approx(0.0)
    # the rock placed on the ditch sits on its floor
    rock_geom = model.geom("obstacle_001_rock").id
    assert model.geom_pos[rock_geom][2] == pytest.approx(-0.8 + 0.3 * 0.4)


def test_ditch_on_fractal_ground_is_lowered_by_its_depth_with_steep_walls():
    terrain = TerrainConfig(type="fractal", amplitude=0.4, resolution=0.25)
    ditch = ObstacleConfig(type="ditch", pos=(0.0, 0.0), yaw=0.0, size=(8.0, 1.5, 0.6))
    plain, *_ = _world(terrain=terrain, seed=3)
    world, *_ = _world(ditch, terrain=terrain, seed=3)
    lowered = plain.heights.heights - world.heights.heights
    assert lowered.max() == pytest.approx(0.6) and set(np.unique(lowered).round(9)) == {0, 0.6}
    assert world.ground_height(0.0, 0.0) == pytest.approx(plain.ground_height(0.0, 0.0) - 0.6)
    assert world.ground_height(0.0, 2.0) == pytest.approx(plain.ground_height(0.0, 2.0))
    # the LiDAR's ground-truth slope label: heights smoothed at 0.3 m, then the gradient
    cell = 2 * world.heights.half_x / (world.heights.shape[1] - 1)
    smooth = ndimage.gaussian_filter(world.heights.heights, sigma=0.3 / cell)
    gradient_y, gradient_x = np.gradient(smooth, cell)
    slope = np.degrees(np.arctan(np.hypot(gradient_x, gradient_y)))
    rows, cols = world.heights.shape
    x = np.linspace(-15.0, 15.0, cols)
    y = np.linspace(-15.0, 15.0, rows)
    wall_rows = np.flatnonzero(np.abs(np.abs(y) - 0.75) <= cell)  # the long walls at y = +-0.75
    wall_cols = np.flatnonzero(np.abs(x) <= 3.0)
    walls = slope[np.ix_(wall_rows, wall_cols)]
    assert walls.max(axis=0).min() > 20.0  # every column crosses a wall steeper than 20 deg
    away = slope[np.abs(y) > 4.0][:, np.abs(x) > 6.0]
    assert np.percentile(away, 99) < 20.0  # the meadow itself stays gentle


def test_occupancy_blocks_ditches_bushes_and_curbs_not_grass():
    world, model, semantics = _world(
        ObstacleConfig(type="ditch", pos=(5.0, 5.0), size=(4.0, 1.0, 0.5)),
        ObstacleConfig(type="bush", pos=(-5.0, 5.0), size=(1.5, 1.5, 1.0)),
        ObstacleConfig(type="tall_grass", pos=(5.0, -5.0), size=(4.0, 4.0, 0.8)),
        ObstacleConfig(type="curb", pos=(-5.0, -5.0), size=(4.0, 0.3, 0.15)),
    )
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    occupancy = model_occupancy(world, model, data, semantics)
    assert occupancy.occupied_at(5.0, 5.0) and occupancy.occupied_at(6.9, 5.4)
    assert not occupancy.occupied_at(7.2, 5.0) and not occupancy.occupied_at(5.0, 5.7)
    assert occupancy.occupied_at(-5.0, 5.0)
    assert occupancy.occupied_at(-5.0, -5.0)
    grass = occupancy.occupied[occupancy.cell_of(np.array([[5.0, -5.0]]))]
    assert not grass.any()
    assert occupancy.reachable((5.0, -8.0), (5.0, -5.0))  # drive into the grass
    assert not occupancy.reachable((5.0, 3.0), (5.0, 5.0), within=0.3)  # not into the ditch
    assert not occupancy.reachable((-5.0, -7.0), (-5.0, -3.0), within=0.3) or (
        occupancy.path_length((-5.0, -7.0), (-5.0, -3.0)) > 4.5  # around the curb's ends
    )


def test_scattered_rocks_may_stand_in_grass_and_grass_ignores_obstacles():
    bushes = tuple(
        ObstacleConfig(type="bush", pos=(8.0, y), size=(1.5, 1.5, 1.0)) for y in (-2, 0, 2)
    )
    config = WorldConfig(
        size=(30.0, 30.0),
        obstacles=(ObstacleConfig(type="tall_grass", pos=(-8.0, 0.0), size=(6, 6, 0.6)), *bushes),
        scatter=(
            ScatterConfig(type="rock", count=5, region=(-10.0, -2.0, -6.0, 2.0), spacing=0.3),
            ScatterConfig(type="tall_grass", count=1, region=(7.0, -1.0, 9.0, 1.0)),
            ScatterConfig(type="tall_grass", count=1, region=(-9.0, -1.0, -7.0, 1.0)),
        ),
    )
    world = build_world(config)
    placed = [o.type for o in world.obstacles[4:]]
    # 5 rocks inside the patch, grass on the bushes, but no grass patch over the patch
    assert placed == ["rock"] * 5 + ["tall_grass"]
    assert PlacedObstacle("tall_grass", 0.0, 0.0, 0.0, (12.0, 12.0, 0.6)).footprint_radius == 0.0
    ditch = PlacedObstacle("ditch", 0.0, 0.0, 0.0, (6.0, 2.0, 0.5))
    assert ditch.footprint_radius == pytest.approx(0.5 * math.hypot(6.0, 2.0))


@pytest.mark.parametrize(
    ("entry", "field", "words"),
    [
        ({"type": "tall_grass", "pos": [0, 0], "size": [3, 3, 2.5]}, "obstacles[0].size", "2 m"),
        ({"type": "curb", "pos": [0, 0], "size": [3, 0.3, 0.8]}, "obstacles[0].size", "0.5 m"),
        ({"type": "ditch", "pos": [0, 0], "size": [5, 1, 4]}, "obstacles[0].size", "3 m"),
        ({"type": "ditch", "pos": [0, 0], "size": [5, 0.3, 0.5]}, "obstacles[0].size", "two"),
        ({"type": "bush", "pos": [0, 0], "size": [1, -1, 1]}, "obstacles[0].size", "positive"),
        ({"type": "hedge", "pos": [0, 0], "size": [1, 1]}, "obstacles[0].size", "3"),
    ],
)
def test_bad_sizes_are_one_line_errors_naming_the_field(entry, field, words):
    with pytest.raises(InputError) as error:
        world_from_mapping({"obstacles": [entry]}, source="w.yaml")
    message = str(error.value)
    assert "\n" not in message and message.startswith(f"w.yaml: {field}:") and words in message


def test_bad_scatter_size_names_the_scatter_field():
    scatter = {"type": "curb", "count": 2, "size_max": [2, 0.3, 0.9]}
    with pytest.raises(InputError, match=r"^w.yaml: scatter\[0\]\.size_max: a curb's height"):
        world_from_mapping({"scatter": [scatter]}, source="w.yaml")


def test_shipped_meadow_route_is_reachable_and_no_waypoint_is_blocked():
    config = load_world(WORLDS_DIR / "vegetation.yaml")
    types = {o.type for o in config.obstacles}
    assert {"bush", "hedge", "tall_grass", "curb", "ditch", "tree", "rock"} <= types
    scenario = load_scenario(WORLDS_DIR / "scenarios" / "vegetation_navigation.yaml")
    occupancy = world_occupancy(scenario.world)
    route = [(scenario.start.x, scenario.start.y), *scenario.mission.route.waypoints_xy]
    assert 6 <= len(route) - 1 <= 8
    for point in route:
        assert occupancy.clearance(np.array([point]))[0] > ROBOT_RADIUS + 1.0
    total = 0.0
    for start, goal in zip(route, route[1:], strict=False):
        length = occupancy.path_length(start, goal, radius=ROBOT_RADIUS)
        assert length < math.dist(start, goal) + 1.0  # the gaps leave the straight legs free
        total += length
    assert total == pytest.approx(85.1, abs=1.0)


@pytest.mark.parametrize(
    ("obstacle", "collides"),
    [
        (ObstacleConfig(type="tall_grass", pos=(2.5, 0.0), size=(3.0, 3.0, 0.8)), False),
        (ObstacleConfig(type="curb", pos=(2.0, 0.0), yaw=math.pi / 2, size=(4, 0.3, 0.2)), True),
        (ObstacleConfig(type="bush", pos=(2.5, 0.0), size=(1.5, 1.5, 1.2)), True),
    ],
)
def test_the_husky_drives_through_grass_and_is_stopped_by_curbs_and_bushes(obstacle, collides):
    sim = Simulation(build_world(WorldConfig(size=(20.0, 20.0), obstacles=(obstacle,))))
    for _ in range(40):  # 4 s at 1 m/s straight into it
        sim.step(Twist(1.0, 0.0))
    assert bool(sim.collisions) == collides
    assert all(event.obstacle_class == obstacle.type for event in sim.collisions)
    if collides:
        assert sim.data.qpos[0] < 1.6
    else:
        assert sim.data.qpos[0] > 3.5  # through the patch, unhindered
    assert sim.data.warning.number.sum() == 0


def test_the_lidar_labels_a_ditch_floor_not_traversable_and_the_ground_beside_it_traversable():
    from husky_sim.sensors.lidar import Lidar, LidarConfig, to_world
    from husky_sim.sensors.raycast import Raycaster
    from husky_sim.sim.simulation import StartPose
    from husky_sim.sim.terrain import inside_rectangle

    # A wide, shallow ditch ahead: its floor is flat (the slope alone would call it ground).
    ditch = ObstacleConfig(type="ditch", pos=(6.0, 0.0), yaw=0.0, size=(6.0, 6.0, 0.3))
    world, _, _ = _world(ditch)
    sim = Simulation(world, start=StartPose(0.0, 0.0, 0.0))
    raycaster = Raycaster.from_model(sim.model, sim.data, sim.semantics)
    config = LidarConfig(motion_distortion=False, mount_position=(0.2, 0.0, 1.5))
    lidar = Lidar(config, sim.model, sim.semantics, np.random.default_rng(0), raycaster)
    mujoco.mj_forward(sim.model, sim.data)
    cloud = lidar.sample(sim.data)
    xyz, points = to_world(cloud), cloud.points
    inside = inside_rectangle(xyz[:, 0], xyz[:, 1], (6.0, 0.0), 0.0, 6.0, 6.0)
    floor = inside & (xyz[:, 2] < -0.25)
    assert floor.sum() > 200 and not points["traversable"][floor].any()
    beside = (xyz[:, 0] > -8.0) & (xyz[:, 0] < -4.0) & (np.abs(xyz[:, 1]) < 3.0)  # behind
    assert beside.sum() > 200 and points["traversable"][beside].mean() > 0.99
