"""Voxelisation: integer coordinates, the point->voxel map and voxel features."""

from __future__ import annotations

import numpy as np
import pytest

from husky_sim.errors import InputError
from husky_sim.perception.voxels import (
    batch_coordinates,
    devoxelize,
    group_voxels,
    points_xyz,
    voxel_centres,
    voxelize,
)


def cloud(count: int = 5000, seed: int = 0) -> np.ndarray:
    generator = np.random.default_rng(seed)
    return generator.uniform(-6.0, 6.0, (count, 3)).astype(np.float32)


def test_round_trip_every_point_lies_in_its_voxel() -> None:
    points = cloud()
    voxels = voxelize(points, voxel_size=0.2)
    centres = voxel_centres(voxels.coordinates, 0.2)
    assert np.all(np.abs(devoxelize(centres, voxels.point_to_voxel) - points) <= 0.1 + 1e-5)
    assert np.array_equal(voxels.coordinates[voxels.point_to_voxel], np.floor(points / 0.2))
    assert voxels.point_counts.sum() == points.shape[0]
    assert np.array_equal(np.bincount(voxels.point_to_voxel), voxels.point_counts)


def test_voxels_unique_and_lexicographically_sorted() -> None:
    voxels = voxelize(cloud(seed=1))
    coordinates = voxels.coordinates
    order = np.lexsort((coordinates[:, 2], coordinates[:, 1], coordinates[:, 0]))
    assert np.array_equal(order, np.arange(voxels.voxel_count))
    assert np.unique(coordinates, axis=0).shape[0] == voxels.voxel_count


def test_negative_coordinates_floor_and_fixed_examples() -> None:
    points = np.array([[-0.01, 0.0, 0.19], [-0.2, 0.21, -0.39], [0.05, 0.05, 0.05]], np.float32)
    voxels = voxelize(points, voxel_size=0.2)
    coordinates = voxels.coordinates[voxels.point_to_voxel]
    assert coordinates.tolist() == [[-1, 0, 0], [-1, 1, -2], [0, 0, 0]]


def test_features_occupancy_and_mean_height() -> None:
    points = np.array([[0.01, 0.01, 0.02], [0.1, 0.1, 0.12], [1.0, 1.0, -0.5]], np.float32)
    occupancy = voxelize(points, 0.2, "occupancy")
    assert occupancy.features.shape == (2, 1) and np.all(occupancy.features == 1)
    height = voxelize(points, 0.2, "occupancy_height")
    assert height.features.shape == (2, 2)
    means = devoxelize(height.features[:, 1], height.point_to_voxel)
    assert means == pytest.approx([0.07, 0.07, -0.5], abs=1e-6)


def test_structured_arrays_and_bad_inputs() -> None:
    points = cloud(200)
    structured = np.zeros(200, dtype=[("x", "f4"), ("y", "f4"), ("z", "f4"), ("label", "i2")])
    structured["x"], structured["y"], structured["z"] = points.T
    assert np.array_equal(points_xyz(structured), points)
    assert np.array_equal(voxelize(structured).coordinates, voxelize(points).coordinates)
    empty = voxelize(np.zeros((0, 3), np.float32))
    assert empty.voxel_count == 0 and empty.point_to_voxel.shape == (0,)
    with pytest.raises(InputError, match="points"):
        voxelize(np.array([[0.0, np.inf, 0.0]]))
    with pytest.raises(InputError, match="shape"):
        voxelize(np.zeros((4, 2)))
    with pytest.raises(InputError, match="features"):
        voxelize(points, features="colour")
    with pytest.raises(InputError, match="lacks"):
        points_xyz(np.zeros(3, dtype=[("x", "f4"), ("y", "f4")]))


def test_batch_coordinates_stack_clouds_in_order() -> None:
    first, second = voxelize(cloud(300, 2)), voxelize(cloud(100, 3))
    coordinates, features = batch_coordinates([first, second])
    assert coordinates.shape == (first.voxel_count + second.voxel_count, 4)
    assert np.array_equal(coordinates[: first.voxel_count, 0], np.zeros(first.voxel_count))
    assert np.array_equal(coordinates[first.voxel_count :, 1:], second.coordinates)
    assert features.shape[0] == coordinates.shape[0]


def reference_grouping(integer: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    unique, inverse, counts = np.unique(integer, axis=0, return_inverse=True, return_counts=True)
    return unique.astype(np.int32), inverse.reshape(-1), counts


@pytest.mark.parametrize("scale", [3.0, 4.0e5])  # the packed value sort, and its argsort fallback
def test_grouping_equals_numpy_unique_on_narrow_and_wide_clouds(scale: float) -> None:
    generator = np.random.default_rng(5)
    integer = np.floor(generator.uniform(-scale, scale, (4000, 3))).astype(np.int64)
    integer[2000:] = integer[:2000]  # every voxel hit twice at least
    coordinates, point_to_voxel, point_counts = group_voxels(np.ascontiguousarray(integer.T))
    expected = reference_grouping(integer)
    assert coordinates.dtype == np.int32 and np.array_equal(coordinates, expected[0])
    assert np.array_equal(point_to_voxel, expected[1])
    assert np.array_equal(point_counts, expected[2])


def test_far_points_voxelise_and_beyond_range_is_an_input_error() -> None:
    points = np.array([[1.0e5, -1.0e5, 3.0], [0.0, 0.0, 0.0], [-1.0e5, 1.0e5, -2.0]], np.float32)
    voxels = voxelize(points, 0.2)
    assert voxels.coordinates.tolist() == [[-500000, 500000, -10], [0, 0, 0], [500000, -500000, 15]]
    with pytest.raises(InputError, match="beyond"):
        voxelize(np.array([[3.0e5, 0.0, 0.0]], np.float32), 0.2)


def test_offset_features_are_the_geometry_inside_each_voxel() -> None:
    points = np.array([[0.05, 0.05, 0.05], [0.15, 0.05, 0.15], [0.31, 0.1, 0.1]], np.float32)
    voxels = voxelize(points, 0.2, "occupancy_offsets", point_offsets=True)
    assert voxels.features.shape == (2, 5)
    # Voxel (0, 0, 0): points at 0.25 and 0.75 of an edge in x and z, 0.25 in y.
    assert voxels.features[0] == pytest.approx([1.0, 0.0, -0.25, 0.0, 0.25], abs=1e-6)
    assert voxels.features[1] == pytest.approx([1.0, 0.05, 0.0, 0.0, 0.0], abs=1e-6)
    expected = [[-0.25, -0.25, -0.25], [0.25, -0.25, 0.25], [0.05, 0.0, 0.0]]
    np.testing.assert_allclose(voxels.point_offsets, expected, atol=1e-5)
    # Shifting the cloud by whole voxels (another mount height) changes no feature.
    shifted = voxelize(points + np.float32(0.2 * 7), 0.2, "occupancy_offsets")
    assert shifted.features == pytest.approx(voxels.features, abs=1e-5)
    assert voxelize(points, 0.2, "occupancy").point_offsets is None
