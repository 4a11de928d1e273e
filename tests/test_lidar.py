"""Ray-cast OS1-128: ranges, beam layout, exclusions, labels, backends and sweep motion."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from husky_sim.config import from_mapping
from husky_sim.errors import InputError
from husky_sim.sensors.lidar import Lidar, LidarConfig, PointCloud, to_world
from husky_sim.sensors.ray_engines import build_engine
from husky_sim.sensors.ray_kernels import no_exact_shapes
from husky_sim.sensors.raycast import Raycaster
from husky_sim.sim.semantics import CLASS_IDS, GeomSemantics

WALL_X = 5.0  # m, inner face of the front wall
SENSOR_HEIGHT = 1.0  # m

ROOM_XML = f"""
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1"/>
    <geom name="wall_front" type="box" size="0.5 12 4" pos="{WALL_X + 0.5} 0 4"/>
    <geom name="wall_back" type="box" size="0.5 12 4" pos="-8.5 0 4"/>
    <geom name="wall_left" type="box" size="12 0.5 4" pos="0 6.5 4"/>
    <geom name="wall_right" type="box" size="12 0.5 4" pos="0 -6.5 4"/>
    <geom name="pole" type="cylinder" size="0.05 0.45" pos="-0.5 -0.3 0.45"/>
    <geom name="slope_gentle" type="box" size="1 1 0.05" pos="-4 3 0.3" euler="10 0 0"/>
    <geom name="slope_steep" type="box" size="1 1 0.05" pos="-4 -3 0.3" euler="-35 0 0"/>
    <body name="robot" pos="0 0 0.3">
      <freejoint/>
      <geom name="chassis" type="box" size="0.5 0.35 0.2" mass="50"/>
      <geom name="mast" type="cylinder" size="0.04 0.225" pos="0 0 0.425" mass="1"/>
      <geom name="housing" type="cylinder" size="0.045 0.035" pos="0 0 {SENSOR_HEIGHT - 0.3}"/>
      <site name="lidar" pos="0 0 {SENSOR_HEIGHT - 0.3}"/>
      <site name="imu" pos="0 0 0"/>
      <site name="gnss_antenna" pos="-0.3 0 0.5"/>
    </body>
  </worldbody>
</mujoco>"""

FAST = LidarConfig(columns=512)


def room_semantics(model: mujoco.MjModel) -> GeomSemantics:
    names = [model.geom(index).name for index in range(model.ngeom)]
    classes = {"floor": "ground", "pole": "tree", "chassis": "robot", "mast": "robot"}
    classes |= {"housing": "robot"}
    classes |= {"slope_gentle": "ground", "slope_steep": "ground"}
    class_id = np.array([CLASS_IDS[classes.get(name, "wall")] for name in names], dtype=np.int16)
    ground = np.isin(class_id, [CLASS_IDS["ground"]])
    return GeomSemantics(class_id, ground)


@pytest.fixture(scope="module")
def room():
    model = mujoco.MjModel.from_xml_string(ROOM_XML)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    semantics = room_semantics(model)
    return model, data, semantics, Raycaster.from_model(model, data, semantics)


def scan(room, config: LidarConfig = FAST, seed: int = 0) -> PointCloud:
    model, data, semantics, raycaster = room
    lidar = Lidar(config, model, semantics, np.random.default_rng(seed), raycaster)
    return lidar.sample(data)


def test_wall_range_within_three_sigma(room):
    cloud = scan(room)
    points = cloud.points[cloud.points["geom"] == room[0].geom("wall_front").id]
    assert points.size > 2000
    xyz = np.stack((points["x"], points["y"], points["z"]), axis=1).astype(np.float64)
    direction = xyz / points["range"][:, None]
    expected = WALL_X / direction[:, 0]  # sensor at x = 0, level
    sigma = math.hypot(FAST.range_noise_m, FAST.range_resolution_m / math.sqrt(12.0))
    error = points["range"] - expected
    assert np.mean(np.abs(error) <= 3.0 * sigma) > 0.995
    assert abs(np.mean(error)) < 1e-3
    assert np.std(error) == pytest.approx(sigma, rel=0.15)


def test_every_ring_and_column_returns_in_a_closed_room(room):
    cloud = scan(room)
    assert cloud.beams == 128 and cloud.columns == 512
    assert np.unique(cloud.points["ring"]).size == 128
    assert np.unique(cloud.points["column"]).size == 512
    # Only the rays that meet the pole closer than min_range are missing.
    assert cloud.points.size > 0.99 * 128 * 512
    wide = scan(room, LidarConfig(columns=2048, range_noise_m=0.0))
    assert np.unique(wide.points["column"]).size == 2048


def test_vertical_field_of_view_is_plus_minus_22_5_degrees(room):
    cloud = scan(room, dataclasses.replace(FAST, range_noise_m=0.0, range_resolution_m=0.0))
    points = cloud.points
    elevation = np.degrees(np.arctan2(points["z"], np.hypot(points["x"], points["y"])))
    assert elevation.max() == pytest.approx(22.5, abs=0.01)
    assert elevation.min() == pytest.approx(-22.5, abs=0.01)
    top = points[points["ring"] == 0]
    elevation_top = np.degrees(np.arctan2(top["z"], np.hypot(top["x"], top["y"])))
    assert np.allclose(elevation_top, 22.5, atol=0.01)


def test_custom_beam_table_from_yaml_degrees(room):
    config = from_mapping(
        LidarConfig, {"beams": 3, "beam_altitudes": [-10.0, 0.0, 10.0], "columns": 512}
    )
    cloud = scan(room, dataclasses.replace(config, range_noise_m=0.0, range_resolution_m=0.0))
    for ring, altitude in enumerate((10.0, 0.0, -10.0)):
        points = cloud.points[cloud.points["ring"] == ring]
        elevation = np.degrees(np.arctan2(points["z"], np.hypot(points["x"], points["y"])))
        assert np.allclose(elevation, altitude, atol=0.01)


def test_nothing_closer_than_min_range(room):
    cloud = scan(room)
    assert cloud.points["range"].min() >= 0.8
    # The pole at 0.58 m is inside the blind zone: it is never seen.
    assert not np.any(cloud.points["geom"] == room[0].geom("pole").id)
    near = scan(room, dataclasses.replace(FAST, min_range_m=0.3))
    assert np.any(near.points["geom"] == room[0].geom("pole").id)


def test_no_returns_from_the_robot(room):
    model = room[0]
    cloud = scan(room)
    assert not np.any(cloud.points["label"] == CLASS_IDS["robot"])
    robot_geoms = [model.geom(name).id for name in ("chassis", "mast", "housing")]
    assert not np.any(np.isin(cloud.points["geom"], robot_geoms))
    world = to_world(cloud)
    inside = (np.abs(world[:, 0]) < 0.5) & (np.abs(world[:, 1]) < 0.35) & (world[:, 2] > 0.1)
    assert not np.any(inside)


def test_the_robot_body_blocks_its_own_blind_zone(room):
    """A 2 m wide plate 0.29 m under the sensor hides the floor out to 1 m / tan(16.2 deg)."""
    xml = ROOM_XML.replace(
        '<geom name="mast"',
        '<geom name="plate" type="box" size="1 1 0.01" pos="0 0 0.4"/><geom name="mast"',
    )
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    names = [model.geom(index).name for index in range(model.ngeom)]
    class_id = room_semantics(model).class_id.copy()
    class_id[names.index("plate")] = CLASS_IDS["robot"]
    semantics = GeomSemantics(class_id, class_id == CLASS_IDS["ground"])
    raycaster = Raycaster.from_model(model, data, semantics)
    lidar = Lidar(FAST, model, semantics, np.random.default_rng(0), raycaster)
    # The housing around the sensor does not count; the plate does.
    edge = math.degrees(math.atan2(0.29, 1.0))  # to the near edge of the plate top
    blocked_rings = np.flatnonzero(lidar.self_occluded.reshape(128, 512).all(axis=1))
    assert blocked_rings.size > 10
    assert np.all(np.degrees(lidar.altitudes[blocked_rings]) < -edge + 0.5)
    assert not np.any(lidar.self_occluded.reshape(128, 512)[lidar.altitudes > 0])
    cloud = lidar.sample(data)
    world = to_world(cloud)
    floor = cloud.points["geom"] == model.geom("floor").id
    nearest = np.hypot(world[floor, 0], world[floor, 1]).min()
    assert nearest > SENSOR_HEIGHT / math.tan(math.radians(edge)) - 0.05
    assert not np.any(np.isin(cloud.points["geom"], np.flatnonzero(semantics.is_robot)))


def test_labels_and_traversability_match_the_geoms(room):
    model, data, semantics, _ = room
    cloud = scan(room, dataclasses.replace(FAST, range_noise_m=0.0, range_resolution_m=0.0))
    points = cloud.points
    assert np.array_equal(points["label"], semantics.class_id[points["geom"]])
    floor = points[points["geom"] == model.geom("floor").id]
    wall = points[points["geom"] == model.geom("wall_front").id]
    assert np.all(floor["label"] == CLASS_IDS["ground"]) and np.all(floor["traversable"])
    assert np.all(wall["label"] == CLASS_IDS["wall"]) and not np.any(wall["traversable"])
    assert np.all((points["intensity"] >= 0) & (points["intensity"] <= 1))
    # Both slabs are ground; the top of the 10-degree one is drivable, of the 35-degree one
    # not (limit 20 degrees); their vertical sides never are.
    world = to_world(cloud)
    for name, drivable in (("slope_gentle", True), ("slope_steep", False)):
        geom = model.geom(name).id
        on = points["geom"] == geom
        local = (world[on] - data.geom_xpos[geom]) @ data.geom_xmat[geom].reshape(3, 3)
        top = local[:, 2] > 0.0499
        assert top.sum() > 50, name
        assert np.all(points["traversable"][on][top] == drivable), name
        assert not np.any(points["traversable"][on][~top]), name


def test_world_conversion_puts_the_wall_where_it_is(room):
    cloud = scan(room)
    wall = to_world(cloud)[cloud.points["geom"] == room[0].geom("wall_front").id]
    assert np.median(wall[:, 0]) == pytest.approx(WALL_X, abs=0.005)
    assert np.allclose(cloud.sensor_position, [0, 0, SENSOR_HEIGHT])


def test_world_conversion_follows_the_sensor_orientation(room):
    model, _, semantics, raycaster = room
    data = mujoco.MjData(model)
    yaw = math.radians(60.0)
    data.qpos[3:7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    mujoco.mj_forward(model, data)
    cloud = scan((model, data, semantics, raycaster))
    wall = cloud.points["geom"] == model.geom("wall_front").id
    assert np.median(to_world(cloud)[wall, 0]) == pytest.approx(WALL_X, abs=0.005)
    # In the sensor frame the wall now lies 60 degrees to the right of the x axis.
    facing = cloud.points[wall & (np.abs(cloud.points["z"]) < 0.2)]
    azimuth = np.degrees(np.arctan2(facing["y"], facing["x"]))
    assert np.median(azimuth) == pytest.approx(-60.0, abs=2.0)
    quaternion = cloud.sensor_quaternion()
    assert quaternion == pytest.approx([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def test_deterministic_for_a_seed(room):
    first, second, other = scan(room, seed=7), scan(room, seed=7), scan(room, seed=8)
    assert np.array_equal(first.points, second.points)
    assert not np.array_equal(first.points["range"], other.points["range"])


def test_the_cloud_does_not_depend_on_how_many_threads_cast_it(room):
    """Parts of a sweep (4 per thread) run on the raycaster's threads, each taking the next part
    when free; 1, 2 and 3 threads give the same bytes (firing order kept: t never decreases)."""
    model, data, semantics, _ = room
    clouds = []
    for threads in (1, 2, 3):
        raycaster = Raycaster.from_model(model, data, semantics, threads=threads)
        lidar = Lidar(FAST, model, semantics, np.random.default_rng(5), raycaster)
        # An engine that holds the GIL (the Open3D fallback) casts a sweep in one part.
        assert len(lidar._parts) == (4 * threads if raycaster.engine.releases_gil else 1)
        clouds.append(lidar.sample(data).points)
    for other in clouds[1:]:
        assert other.tobytes() == clouds[0].tobytes()
    assert np.all(np.diff(clouds[0]["t"]) >= 0)


def moving_room(room, linear: float, angular: float):
    model, _, semantics, raycaster = room
    data = mujoco.MjData(model)
    data.qvel[:6] = [linear, 0.0, 0.0, 0.0, 0.0, angular]
    mujoco.mj_forward(model, data)
    return model, data, semantics, raycaster


def test_sweep_distortion_only_when_moving(room):
    exact = dataclasses.replace(FAST, range_noise_m=0.0, range_resolution_m=0.0)
    still = dataclasses.replace(exact, motion_distortion=False)
    assert np.array_equal(scan(room, exact).points, scan(room, still).points)
    moving = moving_room(room, linear=1.0, angular=0.0)
    distorted, plain = scan(moving, exact), scan(moving, still)
    wall = distorted.points[distorted.points["geom"] == room[0].geom("wall_front").id]
    # Column 0 fired a full period (0.1 s) before the stamp: 0.1 m further from the wall.
    first = wall[(wall["column"] == 0)]
    expected = (WALL_X + 0.1) / np.cos(np.arcsin(first["z"] / first["range"]))
    assert np.allclose(first["range"], expected, atol=0.003)
    assert np.all(plain.points["t"] >= 0) and np.all(distorted.points["t"] < 0.1)
    # World points through the stamp pose smear: the wall seems to lie up to 0.1 m behind.
    world_x = to_world(distorted)[distorted.points["geom"] == room[0].geom("wall_front").id, 0]
    assert world_x.max() - world_x.min() == pytest.approx(0.1, abs=0.01)
    turning = scan(moving_room(room, linear=0.0, angular=1.0), exact)
    assert not np.array_equal(turning.points["range"], plain.points["range"])


def test_config_rejects_what_an_os1_cannot_do():
    with pytest.raises(InputError, match="columns"):
        from_mapping(LidarConfig, {"columns": 1000}, where="lidar")
    with pytest.raises(InputError, match="rate_hz"):
        from_mapping(LidarConfig, {"rate_hz": 15}, where="lidar")
    with pytest.raises(InputError, match="beam_altitudes"):
        from_mapping(LidarConfig, {"beam_altitudes": [1.0, 2.0]}, where="lidar")
    with pytest.raises(InputError, match="backend"):
        from_mapping(LidarConfig, {"backend": "gpu"}, where="lidar")
    config = from_mapping(LidarConfig, {"vertical_fov": [-10, 20], "max_slope": 15})
    assert config.vertical_fov == pytest.approx((math.radians(-10), math.radians(20)))
    assert config.max_slope == pytest.approx(math.radians(15))


PRIMITIVES_XML = """
<mujoco>
  <asset>
    <hfield name="bumps" nrow="20" ncol="24" size="4 3 0.6 0.2" elevation="{elevation}"/>
    <mesh name="wedge" vertex="0 0 0  1.5 0 0  0 1.5 0  0 0 1.2  1.5 0 0.4"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1"/>
    <geom name="bumps" type="hfield" hfield="bumps" pos="-8 0 0" euler="0 0 20"/>
    <geom name="box" type="box" pos="5 0 1" size="0.5 1 1" euler="10 20 30"/>
    <geom name="cylinder" type="cylinder" pos="0 5 1" size="0.4 1" euler="30 0 0"/>
    <geom name="sphere" type="sphere" pos="0 -5 1" size="0.7"/>
    <geom name="capsule" type="capsule" pos="4 4 1" size="0.3 0.6" euler="0 60 0"/>
    <geom name="ellipsoid" type="ellipsoid" pos="-4 -4 1" size="1 0.5 0.3"/>
    <geom name="wedge" type="mesh" mesh="wedge" pos="4 -4 0.2"/>
    <geom name="ghost" type="box" pos="-3 3 1" size="0.4 0.4 0.4" rgba="1 0 0 0"/>
    <body name="robot" pos="0 0 0.3">
      <freejoint/>
      <geom name="chassis" type="box" size="0.5 0.3 0.2"/>
      <site name="lidar" pos="0 0 0.5"/>
    </body>
  </worldbody>
</mujoco>"""


@pytest.fixture(scope="module")
def primitives():
    elevation = np.random.default_rng(3).uniform(0.0, 1.0, 20 * 24)
    xml = PRIMITIVES_XML.format(elevation=" ".join(f"{value:.3f}" for value in elevation))
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    class_id = np.full(model.ngeom, CLASS_IDS["rock"], dtype=np.int16)
    class_id[model.geom("floor").id] = CLASS_IDS["ground"]
    class_id[model.geom("chassis").id] = CLASS_IDS["robot"]
    semantics = GeomSemantics(class_id, class_id == CLASS_IDS["ground"])
    return model, data, semantics, Raycaster.from_model(model, data, semantics)


def test_scene_and_mj_multiray_agree_on_every_primitive(primitives):
    model, data, semantics, raycaster = primitives
    rng = np.random.default_rng(0)
    directions = rng.normal(size=(20000, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    origins = np.tile(data.site_xpos[model.site("lidar").id], (directions.shape[0], 1))
    fast = raycaster.cast(origins, directions)
    exact = raycaster.cast_exact(data, origins, directions)
    assert not np.any(np.isin(fast.geom_id, [model.geom("chassis").id, model.geom("ghost").id]))
    near = exact.distance < 500.0
    same = fast.geom_id == exact.geom_id
    assert np.mean(same[near]) > 0.998
    both = same & (fast.geom_id >= 0) & near
    incidence = np.abs(np.einsum("ij,ij->i", exact.normal, directions))
    gap = np.zeros(directions.shape[0])
    gap[both] = np.abs(fast.distance[both] - exact.distance[both])
    for name in ("bumps", "box", "cylinder", "sphere", "capsule", "ellipsoid", "wedge"):
        on = both & (fast.geom_id == model.geom(name).id)
        assert on.sum() > 15, name
        # Distance of the hit to the exact surface: within 1 cm everywhere, under 2 cm along
        # the ray for 98 % of rays (grazing rays stretch a small surface gap).
        assert np.max(gap[on] * incidence[on]) < 0.01, name
        assert np.mean(gap[on] < 0.02) > 0.98, name


def test_lidar_backends_agree(primitives):
    model, data, semantics, raycaster = primitives
    config = LidarConfig(columns=512, range_noise_m=0.0, range_resolution_m=0.0)
    clouds = [
        Lidar(dataclasses.replace(config, backend=backend), model, semantics,
              np.random.default_rng(0), raycaster).sample(data)
        for backend in ("scene", "mujoco")
    ]  # fmt: skip
    keys = [points["ring"].astype(np.int64) * 512 + points["column"] for points in
            (clouds[0].points, clouds[1].points)]  # fmt: skip
    common, first, second = np.intersect1d(keys[0], keys[1], return_indices=True)
    assert common.size > 0.99 * max(keys[0].size, keys[1].size)
    fast, exact = clouds[0].points[first], clouds[1].points[second]
    assert np.mean(fast["geom"] == exact["geom"]) > 0.998
    assert np.mean(np.abs(fast["range"] - exact["range"]) < 0.02) > 0.99


def test_planes_are_hit_exactly_from_the_front_and_within_their_half_sizes():
    # A plane at z = 1 facing up, 2 m x 4 m half sizes; and an unbounded one at z = 0.
    planes = np.array(
        [[0, 0, 1, 1, 0, 0, 0, 1, 0, 0, 0, 1, 2, 4], [0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0]],
        dtype=np.float64,
    )
    rays = np.array(
        [
            [0, 0, 3, 0, 0, -1],  # down onto the finite plane: 2 m
            [3, 0, 3, 0, 0, -1],  # beyond its x half size: the unbounded one, 3 m
            [0, 3.5, 3, 0, 0, -1],  # within the y half size: 2 m
            [0, 0, 0.5, 0, 0, 1],  # from below, upward: one-sided, a miss
            [500, 0, 1, 0.6, 0, -0.8],  # slanted onto the unbounded plane: 1.25 m
        ],
        dtype=np.float32,
    )
    t_hit = np.empty(len(rays), dtype=np.float32)
    geometry = np.empty(len(rays), dtype=np.uint32)
    normals = np.empty((len(rays), 3), dtype=np.float32)
    engine = build_engine([])  # no triangles: the planes alone, on the engine in use
    engine.cast(
        rays,
        no_exact_shapes()._replace(planes=planes, plane_geometry=np.array([7, 9], np.uint32)),
        t_hit,
        geometry,
        normals,
    )
    np.testing.assert_allclose(t_hit, [2.0, 3.0, 2.0, np.inf, 1.25], rtol=1e-6)
    assert geometry.tolist() == [7, 9, 7, 0xFFFFFFFF, 9]
    np.testing.assert_allclose(normals[0], [0, 0, 1])


def test_backend_embree_is_the_former_name_of_scene():
    assert from_mapping(LidarConfig, {"backend": "embree"}).backend == "scene"
    assert LidarConfig(backend="embree") == LidarConfig()
    with pytest.raises(InputError, match="backend"):
        from_mapping(LidarConfig, {"backend": "optix"})
    with pytest.raises(InputError, match="backend"):
        LidarConfig(backend="optix")


def test_lidar_config_imports_without_the_ray_machinery():
    """LidarConfig loads (for a fast CLI) without numba, scipy, mujoco or open3d."""
    code = (
        "import sys\n"
        "from husky_sim.sensors.lidar_config import LidarConfig\n"
        "LidarConfig(columns=512)\n"
        "heavy = {'numba', 'scipy', 'mujoco', 'open3d'} & set(sys.modules)\n"
        "print(sorted(heavy))\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    )
    assert result.stdout.strip() == "[]"
    from husky_sim.sensors import lidar_config

    assert LidarConfig is lidar_config.LidarConfig
