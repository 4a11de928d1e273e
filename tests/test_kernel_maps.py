"""Kernel maps against brute-force neighbour search on small random coordinate sets."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from husky_sim.perception.kernel_maps import (
    CoordinateManager,
    pack_keys,
    parent_keys,
    unpack_keys,
)


def random_coordinates(seed: int, count: int = 300, batches: int = 2, span: int = 9) -> np.ndarray:
    """(M, 4) distinct (batch, x, y, z) rows, negatives included, shuffled."""
    generator = np.random.default_rng(seed)
    rows = np.concatenate(
        [generator.integers(0, batches, (count, 1)), generator.integers(-span, span, (count, 3))],
        axis=1,
    )
    rows = np.unique(rows, axis=0)
    return rows[generator.permutation(rows.shape[0])]


def brute_force_table(queries: np.ndarray, inputs: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Entry (q, j) = row of `inputs` at queries[q] + offsets[j] (same batch), else len(inputs)."""
    where = {tuple(row): index for index, row in enumerate(inputs.tolist())}
    table = np.full((queries.shape[0], offsets.shape[0]), inputs.shape[0], dtype=np.int64)
    for q, row in enumerate(queries.tolist()):
        for j, offset in enumerate(offsets.tolist()):
            key = (row[0], row[1] + offset[0], row[2] + offset[1], row[3] + offset[2])
            table[q, j] = where.get(key, inputs.shape[0])
    return table


def kernel_offsets(kernel_size: int, start: int) -> np.ndarray:
    """(k^3, 3) offsets in C order over (x, y, z), each axis from `start`."""
    axis = range(start, start + kernel_size)
    return np.array(list(itertools.product(axis, axis, axis)), dtype=np.int64)


@pytest.mark.parametrize("kernel_size", [1, 3, 5])
def test_submanifold_map_equals_brute_force(kernel_size: int) -> None:
    coordinates = random_coordinates(kernel_size)
    kernel_map = CoordinateManager(coordinates).submanifold_map(0, kernel_size)
    offsets = kernel_offsets(kernel_size, -(kernel_size // 2))
    expected = brute_force_table(coordinates, coordinates, offsets)
    assert np.array_equal(kernel_map.table().numpy(), expected)
    assert kernel_map.pair_count == int(np.count_nonzero(expected != coordinates.shape[0]))
    assert kernel_map.identity_offset == kernel_size**3 // 2


def test_parent_keys_floor_divide_and_give_parity() -> None:
    coordinates = random_coordinates(4, count=500, batches=3, span=70)
    parents, parity = parent_keys(pack_keys(coordinates))
    expected = coordinates.copy()
    expected[:, 1:] = np.floor_divide(coordinates[:, 1:], 2)
    assert np.array_equal(unpack_keys(parents), expected)
    remainder = coordinates[:, 1:] - 2 * expected[:, 1:]
    assert np.array_equal(parity, remainder[:, 0] * 4 + remainder[:, 1] * 2 + remainder[:, 2])


@pytest.mark.parametrize("kernel_size", [2, 3])
def test_downsample_and_upsample_maps_equal_brute_force(kernel_size: int) -> None:
    coordinates = random_coordinates(10 + kernel_size)
    manager = CoordinateManager(coordinates)
    down = manager.downsample_map(0, kernel_size)
    coarse = manager.coordinates(1).numpy()
    expected_coarse = np.unique(
        np.concatenate([coordinates[:, :1], np.floor_divide(coordinates[:, 1:], 2)], axis=1),
        axis=0,
    )
    assert np.array_equal(coarse, expected_coarse)  # sorted lexicographically, batch first
    base = coarse.copy()
    base[:, 1:] *= 2
    offsets = kernel_offsets(kernel_size, -((kernel_size - 1) // 2))
    expected = brute_force_table(base, coordinates, offsets)
    assert np.array_equal(down.table().numpy(), expected)
    up = manager.upsample_map(0, kernel_size)
    assert np.array_equal(up.table().numpy(), down.transposed().table().numpy())
    if kernel_size == 2:  # every fine voxel has exactly one parent: the single-source form
        rows, offsets_used = np.nonzero(expected != coordinates.shape[0])
        single = np.empty(coordinates.shape[0], dtype=np.int64)
        single[expected[rows, offsets_used]] = rows * 8 + offsets_used
        assert np.array_equal(up.single_source().numpy(), single)


def test_levels_chain_and_maps_are_cached() -> None:
    coordinates = random_coordinates(20, count=800, span=30)
    manager = CoordinateManager(coordinates)
    expected = coordinates
    for level in range(4):
        assert manager.downsample_map(level, 2) is manager.downsample_map(level, 2)
        expected = np.unique(
            np.concatenate([expected[:, :1], np.floor_divide(expected[:, 1:], 2)], axis=1),
            axis=0,
        )
        assert np.array_equal(manager.coordinates(level + 1).numpy(), expected)
        assert manager.size(level + 1) == expected.shape[0]
    assert manager.submanifold_map(2, 3) is manager.submanifold_map(2, 3)


def test_empty_and_invalid_coordinates() -> None:
    manager = CoordinateManager(np.zeros((0, 4), dtype=np.int64))
    assert manager.submanifold_map(0, 3).table().shape == (0, 27)
    assert manager.downsample_map(0, 2).output_count == 0
    with pytest.raises(ValueError, match="duplicate"):
        CoordinateManager(np.array([[0, 1, 2, 3], [0, 1, 2, 3]]))
    with pytest.raises(ValueError, match="shape"):
        CoordinateManager(np.zeros((3, 3), dtype=np.int64))
