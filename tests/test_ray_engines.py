"""Ray engines: the choice by environment, the Open3D fallback against the direct Embree
binding (within tolerance), the fallback on a broken library, and open3d off the simulation
path."""

from __future__ import annotations

import ctypes.util
import os
import subprocess
import sys
import warnings
from pathlib import Path

import mujoco
import numpy as np
import pytest

from husky_sim.errors import InputError
from husky_sim.sensors.embree import (
    LIBRARY_VARIABLE,
    MISS,
    EmbreeUnavailableError,
    unavailable_reason,
)
from husky_sim.sensors.lidar import Lidar, LidarConfig
from husky_sim.sensors.ray_engines import (
    ENGINE_VARIABLE,
    RayEngineFallbackWarning,
    build_engine,
    count_crossings,
)
from husky_sim.sensors.ray_kernels import no_exact_shapes
from husky_sim.sensors.raycast import Raycaster, _box, _lathe, _sphere_profile
from husky_sim.sim.simulation import Simulation, StartPose
from husky_sim.sim.world import build_world
from husky_sim.sim.world_config import load_world
from husky_sim.types import Twist

pytest.importorskip("open3d")

OBSTACLE_COURSE = Path(__file__).resolve().parents[1] / "worlds" / "obstacle_course.yaml"
DISTANCE_TOLERANCE_M = 1e-5
# Comparisons with the direct binding: skipped (with the reason) where it cannot load.
requires_embree = pytest.mark.skipif(
    bool(unavailable_reason()), reason=f"Embree binding unavailable: {unavailable_reason()}"
)
ENGINES = [
    "open3d",
    pytest.param("embree", marks=requires_embree),
]


@pytest.fixture(scope="module")
def course():
    """obstacle_course with the Husky driving a curve (sweep motion on), and both engines."""
    sim = Simulation(build_world(load_world(OBSTACLE_COURSE)), start=StartPose(18.0, 0.0, 1.5708))
    for _ in range(5):
        sim.step(Twist(0.5, 0.2))
    engines = {
        name: Raycaster.from_model(sim.model, sim.data, sim.semantics, engine=name)
        for name in ("embree", "open3d")
    }
    return sim, engines


@requires_embree
def test_engine_is_read_from_the_environment_when_a_scene_is_built(monkeypatch):
    box = [_box(np.array([0.5, 0.5, 0.5]))]
    monkeypatch.delenv(ENGINE_VARIABLE, raising=False)
    assert build_engine(box).name == "embree"
    monkeypatch.setenv(ENGINE_VARIABLE, "open3d")
    assert build_engine(box).name == "open3d"
    monkeypatch.setenv(ENGINE_VARIABLE, "auto")
    assert build_engine(box).name == "embree"
    monkeypatch.setenv(ENGINE_VARIABLE, "optix")
    with pytest.raises(InputError, match=ENGINE_VARIABLE):
        build_engine(box)


@requires_embree
def test_lidar_clouds_of_both_engines_agree(course):
    """Moving robot, noise on: the same rays, noise draws and quantisation. Hit distances differ
    by float32 rounding, so a range may land one 1.2 cm step away. Geoms differ where two
    surfaces coincide (a car's wheel flush with its body: 0.2 % of the points here, at the same
    range, either answer right) and at grazing rays (range apart: under 0.1 %)."""
    sim, engines = course
    assert engines["embree"].engine_name == "embree"
    assert engines["open3d"].engine_name == "open3d"
    config = LidarConfig()
    lidars = {
        name: Lidar(config, sim.model, sim.semantics, np.random.default_rng(4), raycaster)
        for name, raycaster in engines.items()
    }
    np.testing.assert_array_equal(lidars["embree"].self_occluded, lidars["open3d"].self_occluded)
    clouds = {name: lidar.sample(sim.data) for name, lidar in lidars.items()}
    keys = {
        name: cloud.points["ring"].astype(np.int64) * config.columns + cloud.points["column"]
        for name, cloud in clouds.items()
    }
    common, first, second = np.intersect1d(keys["embree"], keys["open3d"], return_indices=True)
    assert common.size > 0.999 * max(keys["embree"].size, keys["open3d"].size)
    direct, fallback = clouds["embree"].points[first], clouds["open3d"].points[second]
    step = config.range_resolution_m + DISTANCE_TOLERANCE_M
    range_gap = np.abs(direct["range"] - fallback["range"])
    agree = range_gap <= step  # the same surface, or coincident ones
    assert np.mean(~agree) < 0.001
    assert np.mean(direct["geom"] == fallback["geom"]) > 0.99
    assert np.mean(range_gap[agree] > 0) < 0.01
    assert np.array_equal(direct["label"][agree], fallback["label"][agree])
    for axis in ("x", "y", "z"):
        assert np.all(np.abs(direct[axis] - fallback[axis])[agree] <= step)


@requires_embree
def test_raycaster_casts_of_both_engines_agree(course):
    """Raycaster.cast (GNSS sky blockage uses it): distances within 1e-5 m (plus float32
    rounding of long rays); the same geoms but at coincident surfaces (same distance) and
    grazing rays (under 0.1 %)."""
    sim, engines = course
    rng = np.random.default_rng(2)
    directions = rng.normal(size=(20000, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    origin = sim.data.site_xpos[sim.model.site("gnss_antenna").id]
    origins = np.tile(origin, (directions.shape[0], 1))
    direct = engines["embree"].cast(origins, directions)
    fallback = engines["open3d"].cast(origins, directions)
    both = np.isfinite(direct.distance) & np.isfinite(fallback.distance)
    gap = np.abs(np.where(both, direct.distance, 0.0) - np.where(both, fallback.distance, 0.0))
    tolerance = DISTANCE_TOLERANCE_M + 1e-7 * np.where(both, direct.distance, 0.0)
    misses = (direct.geom_id < 0) & (fallback.geom_id < 0)
    agree = both & (gap <= tolerance) | misses
    assert np.mean(~agree) < 0.001
    same = direct.geom_id == fallback.geom_id
    assert np.mean(same) > 0.995
    hit = same & (direct.geom_id >= 0)
    assert hit.sum() > 5000
    assert np.all(agree[hit])
    normal_gap = np.abs(direct.normal[hit] - fallback.normal[hit]).max(axis=1)
    assert np.mean(normal_gap < 1e-5) > 0.99


@pytest.mark.parametrize("engine", ENGINES)
def test_planes_alone_are_met_exactly_on_every_engine(engine):
    """No triangles at all: planes are still met exactly."""
    planes = np.array([[0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0]], dtype=np.float64)
    rays = np.array([[0, 0, 3, 0, 0, -1], [0, 0, 3, 0, 0, 1]], dtype=np.float32)
    distance = np.empty(2, np.float32)
    geometry = np.empty(2, np.uint32)
    normal = np.empty((2, 3), np.float32)
    shapes = no_exact_shapes()._replace(planes=planes, plane_geometry=np.array([5], np.uint32))
    build_engine([], engine).cast(rays, shapes, distance, geometry, normal)
    np.testing.assert_allclose(distance, [3.0, np.inf])
    assert geometry.tolist() == [5, int(MISS)]
    np.testing.assert_allclose(normal, [[0, 0, 1], [0, 0, 0]])


@pytest.mark.parametrize("engine", ENGINES)
def test_crossings_count_each_surface_once(engine):
    """A unit box around the origin: 1 crossing per axis; a lathe sphere: 1 through its pole
    vertex (+z) and its seam (+x); from outside, through both walls: 2."""
    box = build_engine([_box(np.array([0.5, 0.5, 0.5]))], engine)
    axes = np.hstack((np.zeros((3, 3)), np.eye(3))).astype(np.float32)
    assert count_crossings(box, axes).tolist() == [1, 1, 1]
    sphere = build_engine([_lathe(*_sphere_profile(0.05, 0.0, 24), 24)], engine)
    assert count_crossings(sphere, axes).tolist() == [1, 1, 1]
    outside = np.array([[-2, 0.1, 0.2, 1, 0, 0]], dtype=np.float32)
    assert count_crossings(box, outside).tolist() == [2]


def _one_box_model() -> tuple[mujoco.MjModel, mujoco.MjData, object]:
    from husky_sim.sim.semantics import CLASS_IDS, GeomSemantics

    model = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><geom type="plane" size="0 0 1"/>'
        '<geom type="box" size="1 1 1" pos="5 0 1"/></worldbody></mujoco>'
    )
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    class_id = np.array([CLASS_IDS["ground"], CLASS_IDS["box"]], dtype=np.int16)
    return model, data, GeomSemantics(class_id, class_id == CLASS_IDS["ground"])


def test_a_broken_library_falls_back_with_one_warning(monkeypatch):
    model, data, semantics = _one_box_model()
    directions = np.array([[1.0, 0.0, 0.0], [0.6, 0.0, -0.8], [0.0, 0.0, 1.0]])
    origins = np.tile([0.0, 0.0, 1.0], (3, 1))
    expected = Raycaster.from_model(model, data, semantics).cast(origins, directions)
    monkeypatch.delenv(ENGINE_VARIABLE, raising=False)
    for library in (ctypes.util.find_library("m") or "libm.so.6", "/nonexistent/libembree4.so"):
        monkeypatch.setenv(LIBRARY_VARIABLE, library)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            raycaster = Raycaster.from_model(model, data, semantics)
        fallback = [w for w in caught if issubclass(w.category, RayEngineFallbackWarning)]
        assert len(fallback) == 1, library
        message = str(fallback[0].message)
        assert "\n" not in message and message.startswith("husky-sim: Embree binding unavailable")
        assert raycaster.engine_name == "open3d"
        hits = raycaster.cast(origins, directions)
        np.testing.assert_allclose(hits.distance, expected.distance, atol=DISTANCE_TOLERANCE_M)
        assert hits.geom_id.tolist() == expected.geom_id.tolist() == [1, 0, -1]
    # Forced to the direct binding, the broken library is an error, not a fallback.
    monkeypatch.setenv(ENGINE_VARIABLE, "embree")
    with pytest.raises(EmbreeUnavailableError, match="cannot load"):
        Raycaster.from_model(model, data, semantics)


@requires_embree
def test_the_simulation_path_does_not_import_open3d():
    """A fresh process: the world, the sensor suite, one LiDAR sweep and one GNSS fix with sky
    blockage, and open3d never imported."""
    code = f"""
import sys
from husky_sim.sensors.suite import SensorsConfig, attach_sensors
from husky_sim.sim.simulation import Simulation
from husky_sim.sim.world import build_world
from husky_sim.sim.world_config import load_world

sim = Simulation(build_world(load_world({str(OBSTACLE_COURSE)!r})))
suite = attach_sensors(sim, SensorsConfig(), seed=0)
cloud = suite.sensors["lidar"].sample(sim.data)
fix = suite.sensors["gnss"].sample(sim.data)
assert suite.raycaster.engine_name == "embree", suite.raycaster.engine_name
assert cloud.points.size > 50000 and 0.0 <= fix.sky_blocked_share <= 1.0
print("open3d" in sys.modules)
"""
    environment = {
        key: value
        for key, value in os.environ.items()
        if key not in (ENGINE_VARIABLE, LIBRARY_VARIABLE)
    }
    result = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=240,
        env=environment,
        cwd=Path(__file__).resolve().parents[1],
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip() == "False"
