"""Rays against the primitives in closed form (husky_sim.sensors.primitives): the same hits as
mj_multiRay (Raycaster.cast_exact) on every primitive type and on both ray engines, and the
LiDAR's fan-culled sweep the same bits as the unculled cast of its rays."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from husky_sim.sensors import primitives
from husky_sim.sensors.embree import unavailable_reason
from husky_sim.sensors.lidar import Lidar, LidarConfig
from husky_sim.sensors.raycast import Raycaster
from husky_sim.sim.semantics import CLASS_IDS, GeomSemantics

ENGINES = [
    "open3d",
    pytest.param(
        "embree",
        marks=pytest.mark.skipif(bool(unavailable_reason()), reason="Embree binding unavailable"),
    ),
]

# One of each primitive, turned off the axes, and a mesh (a tetrahedron: triangles on the
# engine) beside them; a plane under all.
PRIMITIVES_XML = """
<mujoco>
  <asset>
    <mesh name="tetra" vertex="0 0 0  1 0 0  0 1 0  0 0 1"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1"/>
    <geom name="sphere" type="sphere" size="0.7" pos="4 0 1.2"/>
    <geom name="capsule" type="capsule" size="0.3 0.6" pos="0 4 1.3" euler="30 50 10"/>
    <geom name="ellipsoid" type="ellipsoid" size="0.5 1.2 0.8" pos="-4 0 1.4" euler="20 0 35"/>
    <geom name="cylinder" type="cylinder" size="0.4 0.9" pos="0 -4 1.1" euler="70 10 0"/>
    <geom name="box" type="box" size="0.3 0.8 0.5" pos="3 3 1.0" euler="15 25 40"/>
    <geom name="mesh" type="mesh" mesh="tetra" pos="-3 -3 0.5"/>
    <body name="robot" pos="0 0 1.0">
      <freejoint/>
      <geom name="chassis" type="box" size="0.2 0.2 0.1" mass="5"/>
      <site name="lidar" pos="0 0 0.3"/>
    </body>
  </worldbody>
</mujoco>"""

NAMES = ("sphere", "capsule", "ellipsoid", "cylinder", "box", "mesh")


@pytest.fixture(scope="module")
def world():
    model = mujoco.MjModel.from_xml_string(PRIMITIVES_XML)
    data = mujoco.MjData(model)
    data.qvel[:6] = [0.8, 0.3, 0.0, 0.0, 0.0, 0.6]  # moving: the sweep fans from many poses
    mujoco.mj_forward(model, data)
    class_id = np.full(model.ngeom, CLASS_IDS["tree"], dtype=np.int16)
    class_id[model.geom("floor").id] = CLASS_IDS["ground"]
    class_id[model.geom("chassis").id] = CLASS_IDS["robot"]
    return model, data, GeomSemantics(class_id, class_id == CLASS_IDS["ground"])


def rays_at(model: mujoco.MjModel, data: mujoco.MjData, name: str, count: int, seed: int):
    """Rays from random points 3-6 m from a geom toward random points within 0.8 of its
    bounding radius: hits, misses and grazing rays."""
    rng = np.random.default_rng(seed)
    geom = model.geom(name).id
    centre, reach = data.geom_xpos[geom], 0.8 * model.geom_rbound[geom]
    away = rng.normal(size=(count, 3))
    origins = centre + away / np.linalg.norm(away, axis=1, keepdims=True) * rng.uniform(
        3, 6, (count, 1)
    )
    targets = centre + rng.uniform(-reach, reach, (count, 3))
    directions = targets - origins
    return origins, directions / np.linalg.norm(directions, axis=1, keepdims=True)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("name", NAMES)
def test_each_primitive_matches_mj_multiray_within_1e4_m(world, engine, name):
    model, data, semantics = world
    raycaster = Raycaster.from_model(model, data, semantics, engine=engine)
    origins, directions = rays_at(model, data, name, 2000, seed=len(name))
    fast = raycaster.cast(origins, directions)
    exact = raycaster.cast_exact(data, origins, directions)
    target = model.geom(name).id
    assert np.sum(exact.geom_id == target) > 200  # the rays do meet it
    same = fast.geom_id == exact.geom_id
    # Only rays through the silhouette may part (a tetrahedron's edges: both engines' triangles).
    assert np.mean(same) > 0.998
    # Within the OS1's 120 m (beyond, a float32 distance itself is coarser than 1e-4 m).
    hit = same & (exact.geom_id >= 0) & (exact.distance < 120.0)
    np.testing.assert_allclose(fast.distance[hit], exact.distance[hit], atol=1e-4, rtol=0)
    alignment = np.abs(np.sum(fast.normal[hit] * exact.normal[hit], axis=1))
    assert alignment.min() > 0.9999
    assert np.all(np.isinf(fast.distance[same & (exact.geom_id < 0)]))


def test_primitives_need_no_triangles(world):
    model, data, semantics = world
    exact = Raycaster.from_model(model, data, semantics)
    tessellated = Raycaster.from_model(model, data, semantics, exact_primitives=False)
    assert exact.triangle_count == 4  # the tetrahedron alone
    assert tessellated.triangle_count > 2000
    assert len(exact.exact.primitives) == 5
    assert sorted(exact.geom_of_geometry.tolist()) == sorted(tessellated.geom_of_geometry.tolist())


def test_a_ray_from_inside_meets_the_surface_on_its_way_out(world):
    """As MuJoCo's mju_rayGeom: the nearest t >= 0."""
    model, data, semantics = world
    raycaster = Raycaster.from_model(model, data, semantics)
    inside = [data.geom_xpos[model.geom(name).id] for name in NAMES[:5]]
    directions = np.tile([0.0, 0.0, 1.0], (5, 1))
    fast = raycaster.cast(np.array(inside), directions)
    exact = raycaster.cast_exact(data, np.array(inside), directions)
    assert fast.geom_id.tolist() == exact.geom_id.tolist()
    np.testing.assert_allclose(fast.distance, exact.distance, atol=1e-4)


def test_a_zero_direction_is_a_miss_not_an_error(world):
    model, data, semantics = world
    hits = Raycaster.from_model(model, data, semantics).cast(
        np.array([[9.0, 9, 5]]), np.zeros((1, 3))
    )
    assert hits.geom_id[0] == -1 and np.isinf(hits.distance[0])


@pytest.mark.parametrize("engine", ENGINES)
def test_the_fan_culled_sweep_is_the_unculled_cast_of_its_rays(world, engine):
    """The sweep meets primitives through primitives.fan_candidates, column by column
    (Embree: sweep_kernel; Open3D: ray_kernels.nearest_exact_fans); Raycaster.cast tests
    every primitive: the same geoms, ranges within the quantisation step, the same incidence."""
    model, data, semantics = world
    raycaster = Raycaster.from_model(model, data, semantics, engine=engine)
    config = LidarConfig(columns=512, range_noise_m=0.0)
    lidar = Lidar(config, model, semantics, np.random.default_rng(0), raycaster)
    cloud = lidar.sample(data)
    rays = lidar.sweep_rays(data)
    unculled = raycaster.cast(rays[:, :3], rays[:, 3:])
    if engine == "open3d":  # the unfused path leaves its rays' hits in the buffers: same bits
        buffers = lidar._buffers
        assert np.array_equal(buffers.rays, rays)
        assert np.array_equal(buffers.distance, unculled.distance)
        assert np.array_equal(raycaster.geom_ids(buffers.geometry), unculled.geom_id)
        assert np.array_equal(buffers.normal, unculled.normal)
    step = config.range_resolution_m
    expected = np.rint(unculled.distance / step) * step
    returns = (expected >= config.min_range_m) & (expected <= config.max_range_m)
    points = cloud.points
    assert len(points) == returns.sum()
    np.testing.assert_array_equal(points["geom"], unculled.geom_id[returns])
    assert np.max(np.abs(points["range"] - expected[returns])) <= step * 1.001
    assert np.mean(points["range"] != expected[returns].astype(np.float32)) < 1e-3
    incidence = np.abs(np.sum(unculled.normal * rays[:, 3:], axis=1))[returns]
    reflectivity = points["intensity"] / np.maximum(incidence, 1e-9)
    hit_primitives = np.isin(points["geom"], [model.geom(name).id for name in NAMES[:5]])
    assert hit_primitives.sum() > 500
    # One reflectivity per class: the intensity is reflectivity x |cos(incidence)|.
    for label in np.unique(points["label"]):
        ratios = reflectivity[(points["label"] == label) & (incidence > 0.2)]
        assert np.ptp(ratios) < 1e-4 * np.max(ratios)


def test_fan_candidates_keep_every_primitive_a_fan_ray_meets():
    """Brute force over random fans and primitives: no primitive a fan ray meets is dropped,
    nor its ray outside the altitude band."""
    rng = np.random.default_rng(5)
    rows = np.zeros((60, primitives.PRIMITIVE_ROW))
    for row in rows:
        kind = primitives.KINDS[rng.integers(len(primitives.KINDS))]
        size = rng.uniform(0.1, 2.0, 3)
        rotation = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        row[primitives.KIND] = kind
        row[primitives.CENTRE : primitives.CENTRE + 3] = rng.uniform(-8, 8, 3)
        scale = primitives.unit_scale(kind, size)
        row[primitives.TO_UNIT : primitives.TO_UNIT + 9] = (rotation.T / scale[:, None]).ravel()
        row[primitives.SIZE : primitives.SIZE + 3] = size
        row[primitives.BOUND] = primitives.bounding_radius(kind, size)
    altitudes = np.radians(np.linspace(-60, 60, 400))
    candidates = np.empty(60, np.int64)
    low, high = np.empty(60), np.empty(60)
    kept = 0
    for _ in range(40):
        forward = np.array([*rng.normal(size=2), 0.0])
        forward /= np.linalg.norm(forward)
        up = np.array([0.0, 0.0, 1.0])
        origin = rng.uniform(-3, 3, 3)
        everything = np.arange(60)
        table = np.empty((primitives.FAN_FIELDS, 60))
        primitives.fan_table(rows, everything, 60, table)
        count = primitives.fan_candidates(
            table, everything, 60, origin, forward, up, candidates, low, high
        )
        for p in range(60):
            for altitude in altitudes:
                direction = np.cos(altitude) * forward + np.sin(altitude) * up
                row = primitives.row_values(rows, p)
                local = primitives.unit_origin(row, *origin)
                if primitives.unit_hit(row, *local, *direction, np.inf)[0] == np.inf:
                    continue
                kept += 1
                index = np.flatnonzero(candidates[:count] == p)
                assert index.size == 1
                assert low[index[0]] <= np.sin(altitude) <= high[index[0]]
    assert kept > 200
