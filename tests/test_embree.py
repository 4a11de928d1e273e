"""Embree 4 scenes queried from numba kernels: hits, packets, limits, load checks, and
Open3D's answers (within tolerance: two Embree builds agree bit for bit on one CPU only)."""

from __future__ import annotations

import ctypes
import ctypes.util
import os

import numpy as np
import pytest

from husky_sim.sensors import ray_kernels
from husky_sim.sensors.embree import (
    LIBRARY_VARIABLE,
    MISS,
    EmbreeLibrary,
    EmbreeScene,
    EmbreeUnavailableError,
    load_library,
    unavailable_reason,
)
from husky_sim.sensors.raycast import _box, _lathe, _sphere_profile

NO_SHAPES = ray_kernels.no_exact_shapes()


# Tests of the binding on the real library: skipped (with the reason) where it cannot load.
requires_embree = pytest.mark.skipif(
    bool(unavailable_reason()), reason=f"Embree binding unavailable: {unavailable_reason()}"
)


def _cast(scene: EmbreeScene, rays: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rays = np.ascontiguousarray(rays, dtype=np.float32)
    distance = np.empty(len(rays), dtype=np.float32)
    geometry = np.empty(len(rays), dtype=np.uint32)
    normal = np.empty((len(rays), 3), dtype=np.float32)
    triangles = ray_kernels.TriangleScene(scene.intersect8, scene.handle, scene.geometry_count)
    ray_kernels.cast_exact_first(
        triangles, NO_SHAPES, rays, 0, len(rays), distance, geometry, normal
    )
    return distance, geometry, normal


def _unit_box_at(x: float) -> tuple[np.ndarray, np.ndarray]:
    vertices, triangles = _box(np.array([0.5, 0.5, 0.5]))
    return vertices + [x, 0.0, 0.0], triangles


@requires_embree
def test_boxes_are_hit_at_their_faces_with_ids_in_order_and_misses_are_inf():
    scene = EmbreeScene()
    assert scene.add_triangles(*_unit_box_at(5.0)) == 0
    assert scene.add_triangles(*_unit_box_at(-3.0)) == 1
    scene.commit()
    # 11 rays (a full packet and a partial one): +x hits box 0, -x box 1, +z nothing.
    directions = np.array([[1, 0, 0]] * 4 + [[-1, 0, 0]] * 4 + [[0, 0, 1]] * 3, np.float32)
    rays = np.hstack((np.zeros_like(directions), directions))
    distance, geometry, normal = _cast(scene, rays)
    np.testing.assert_allclose(distance, [4.5] * 4 + [2.5] * 4 + [np.inf] * 3, rtol=1e-6)
    assert geometry.tolist() == [0] * 4 + [1] * 4 + [int(MISS)] * 3
    np.testing.assert_allclose(np.abs(normal[:8, 0]), 1.0)
    np.testing.assert_allclose(normal[8:], 0.0)


@requires_embree
def test_a_ray_stops_at_its_far_limit():
    scene = EmbreeScene()
    scene.add_triangles(*_unit_box_at(5.0))
    scene.commit()
    # A plane at x = 2 facing -x lies between the origin and the box: Embree must stop there.
    plane = np.array([[2, 0, 0, 0, 1, 0, 0, 0, 1, -1, 0, 0, 0, 0]], dtype=np.float64)
    rays = np.array([[0, 0, 0, 1, 0, 0], [10, 0, 0, 1, 0, 0]], dtype=np.float32)
    distance = np.empty(2, np.float32)
    geometry = np.empty(2, np.uint32)
    normal = np.empty((2, 3), np.float32)
    shapes = ray_kernels.no_exact_shapes()._replace(
        planes=plane, plane_geometry=np.array([1], np.uint32)
    )
    ray_kernels.cast_exact_first(
        ray_kernels.TriangleScene(scene.intersect8, scene.handle, scene.geometry_count),
        shapes,
        rays, 0, len(rays), distance, geometry, normal,
    )  # fmt: skip
    np.testing.assert_allclose(distance, [2.0, np.inf], rtol=1e-6)
    assert geometry.tolist() == [1, int(MISS)]
    np.testing.assert_allclose(normal[0], [-1, 0, 0])


def grazing_rays(scene: EmbreeScene, rays: np.ndarray, shift_m: float = 1e-4) -> np.ndarray:
    """Rays whose geometry id changes when the origin moves by shift_m across the ray (4 ways):
    they pass within about shift_m of a mesh's silhouette, where engines may disagree."""
    _, geometry, _ = _cast(scene, rays)
    directions = rays[:, 3:].astype(np.float64)
    across = np.cross(directions, [0.0, 0.0, 1.0])
    across /= np.linalg.norm(across, axis=1, keepdims=True)
    other = np.cross(directions, across)
    grazing = np.zeros(len(rays), dtype=bool)
    for offset in (across, -across, other, -other):
        shifted = rays.copy()
        shifted[:, :3] += (shift_m * offset).astype(np.float32)
        grazing |= _cast(scene, shifted)[1] != geometry
    return grazing


@requires_embree
def test_hits_match_open3d_within_tolerance():
    """Open3D embeds its own Embree build with the same robust flag: the same geometry ids but
    at grazing rays, distances within 1e-5 m and unit normals within 1e-5 (the two builds
    agree bit for bit on one CPU only: 1.7e-6 m apart on an Intel Xeon)."""
    o3d = pytest.importorskip("open3d")
    rng = np.random.default_rng(3)
    meshes = [_unit_box_at(4.0)]
    sides = 48
    sphere, sphere_triangles = _lathe(*_sphere_profile(1.5, 0.0, sides), sides)
    meshes.append((sphere + [0.0, 4.0, 0.5], sphere_triangles))
    ours, theirs = EmbreeScene(), o3d.t.geometry.RaycastingScene()
    for vertices, triangles in meshes:
        ours.add_triangles(vertices, triangles)
        theirs.add_triangles(
            o3d.core.Tensor(vertices.astype(np.float32)),
            o3d.core.Tensor(triangles.astype(np.uint32)),
        )
    ours.commit()
    # Rays from near the origin toward points around both meshes (edges and silhouettes too).
    origins = rng.uniform(-0.3, 0.3, (5003, 3))
    centres = np.array([[4.0, 0.0, 0.0], [0.0, 4.0, 0.5]])[rng.integers(0, 2, 5003)]
    targets = centres + rng.uniform(-1.7, 1.7, (5003, 3))
    directions = (targets - origins) / np.linalg.norm(targets - origins, axis=1, keepdims=True)
    rays = np.hstack((origins, directions)).astype(np.float32)
    distance, geometry, normal = _cast(ours, rays)
    expected = theirs.cast_rays(o3d.core.Tensor(rays))
    assert 1500 < np.isfinite(distance).sum() < 4500  # hits and misses
    grazing = grazing_rays(ours, rays)
    assert grazing.mean() < 0.005
    same = geometry == expected["geometry_ids"].numpy()
    assert np.all(same | grazing)
    hit = same & (geometry != MISS)
    np.testing.assert_allclose(distance[hit], expected["t_hit"].numpy()[hit], rtol=0, atol=1e-5)
    assert np.all(np.isinf(expected["t_hit"].numpy()[same & (geometry == MISS)]))
    # Normals: the same but where a ray crosses an edge inside one mesh (either triangle).
    normal_gap = np.abs(normal - expected["primitive_normals"].numpy()).max(axis=1)
    assert np.mean(normal_gap[hit] < 1e-5) > 0.995


@requires_embree
def test_two_casts_of_one_build_are_identical():
    """Determinism on one machine: the same library, scene and rays give the same bits."""
    rng = np.random.default_rng(5)
    first, second = EmbreeScene(), EmbreeScene()
    for scene in (first, second):
        scene.add_triangles(*_unit_box_at(3.0))
        scene.commit()
    directions = rng.normal(size=(1001, 3)) + [3.0, 0.0, 0.0]
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    rays = np.hstack((np.zeros_like(directions), directions)).astype(np.float32)
    for one, other in zip(_cast(first, rays), _cast(second, rays), strict=True):
        np.testing.assert_array_equal(one, other)


@requires_embree
def test_the_library_is_embree_4_with_packets():
    library = load_library()
    assert library.version[0] == 4 and library.version >= (4, 0, 0)
    assert os.path.exists(library.path) or "/" not in library.path


@pytest.mark.parametrize(
    ("path", "reason"),
    [(ctypes.util.find_library("m") or "libm.so.6", "not Embree 4"),
     ("/nonexistent/libembree4.so.4", "cannot load")],
)  # fmt: skip
def test_another_library_is_refused_with_the_reason(monkeypatch, path, reason):
    monkeypatch.setenv(LIBRARY_VARIABLE, path)
    with pytest.raises(EmbreeUnavailableError, match=reason):
        load_library()
    with pytest.raises(EmbreeUnavailableError, match=reason):
        EmbreeScene()


class _NullLibrary:
    """A stand-in libembree4 whose constructors give NULL after `working` calls succeed."""

    def __init__(self, working: set[str]) -> None:
        self.working = working
        self.rtcIntersect8 = ctypes.c_void_p(1)

    def __getattr__(self, name: str):
        def call(*arguments):
            if name.startswith(("rtcNew", "rtcSetNew")):
                return 1 if name in self.working else None
            return 4 if name == "rtcGetDeviceError" else 0

        return call


@pytest.mark.parametrize(
    ("working", "message"),
    [(set(), "rtcNewDevice"), ({"rtcNewDevice"}, "rtcNewScene"),
     ({"rtcNewDevice", "rtcNewScene"}, "rtcNewGeometry"),
     ({"rtcNewDevice", "rtcNewScene", "rtcNewGeometry"}, "rtcSetNewGeometryBuffer")],
)  # fmt: skip
def test_every_null_handle_is_an_error(working, message):
    library = EmbreeLibrary(_NullLibrary(working), "stand-in", (4, 4, 0), True)
    with pytest.raises(RuntimeError, match=message):
        scene = EmbreeScene(library=library)
        scene.add_triangles(*_unit_box_at(1.0))


@requires_embree
def test_scene_misuse_is_refused():
    scene = EmbreeScene()
    with pytest.raises(RuntimeError, match="commit"):
        _ = scene.handle
    with pytest.raises(ValueError, match="index"):
        scene.add_triangles(np.zeros((3, 3)), np.array([[0, 1, 3]]))
    scene.commit()
    with pytest.raises(RuntimeError, match="committed"):
        scene.add_triangles(*_unit_box_at(1.0))
