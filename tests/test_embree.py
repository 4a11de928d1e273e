"""Embree 4 scenes queried from numba kernels: hits, packets, limits, and Open3D's answers."""

from __future__ import annotations

import numpy as np
import open3d as o3d
import pytest

from husky_sim.sensors import kernels
from husky_sim.sensors.embree import MISS, EmbreeScene
from husky_sim.sensors.raycast import _box, _lathe, _sphere_profile

NO_PLANES = (np.zeros((0, kernels.PLANE_ROW)), np.zeros(0, np.uint32))


def _cast(scene: EmbreeScene, rays: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rays = np.ascontiguousarray(rays, dtype=np.float32)
    distance = np.empty(len(rays), dtype=np.float32)
    geometry = np.empty(len(rays), dtype=np.uint32)
    normal = np.empty((len(rays), 3), dtype=np.float32)
    kernels.cast_with_planes(
        scene.intersect8, scene.handle, rays, 0, len(rays), *NO_PLANES, distance, geometry, normal
    )
    return distance, geometry, normal


def _unit_box_at(x: float) -> tuple[np.ndarray, np.ndarray]:
    vertices, triangles = _box(np.array([0.5, 0.5, 0.5]))
    return vertices + [x, 0.0, 0.0], triangles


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
    kernels.cast_with_planes(
        scene.intersect8, scene.handle, rays, 0, len(rays), plane, np.array([1], np.uint32),
        distance, geometry, normal,
    )  # fmt: skip
    np.testing.assert_allclose(distance, [2.0, np.inf], rtol=1e-6)
    assert geometry.tolist() == [1, int(MISS)]
    np.testing.assert_allclose(normal[0], [-1, 0, 0])


def test_hits_match_open3d_bit_for_bit():
    """Open3D embeds Embree with the same robust flag: same distances, ids and unit normals."""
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
    np.testing.assert_array_equal(distance, expected["t_hit"].numpy())
    np.testing.assert_array_equal(geometry, expected["geometry_ids"].numpy())
    np.testing.assert_array_equal(normal, expected["primitive_normals"].numpy())


def test_scene_misuse_is_refused():
    scene = EmbreeScene()
    with pytest.raises(RuntimeError, match="commit"):
        _ = scene.handle
    with pytest.raises(ValueError, match="index"):
        scene.add_triangles(np.zeros((3, 3)), np.array([[0, 1, 3]]))
    scene.commit()
    with pytest.raises(RuntimeError, match="committed"):
        scene.add_triangles(*_unit_box_at(1.0))
