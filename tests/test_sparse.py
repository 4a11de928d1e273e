"""Sparse convolutions against dense torch convolutions on small grids."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as functional

from husky_sim.perception.sparse import (
    CoordinateManager,
    DownsampleConv3d,
    SparseTensor,
    SubmanifoldConv3d,
    TransposedConv3d,
    pack_keys,
    unpack_keys,
)


@pytest.fixture(autouse=True)
def one_torch_thread():
    """Small sparse tensors gain nothing from a second thread, and on a loaded 2-core machine
    OpenMP barriers make two threads several times slower (measured): run tests on one."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


GRID = 8


def random_sites(
    generator: np.random.Generator, count: int, batches: int = 1, grid: int = GRID
) -> torch.Tensor:
    """(count * batches, 4) distinct coordinates inside [0, grid)^3, shuffled (unsorted)."""
    rows = []
    for batch in range(batches):
        flat = generator.choice(grid**3, size=count, replace=False)
        xyz = np.stack(np.unravel_index(flat, (grid, grid, grid)), axis=1)
        rows.append(np.concatenate([np.full((count, 1), batch), xyz], axis=1))
    return torch.as_tensor(np.concatenate(rows), dtype=torch.int64)


def densify(
    coordinates: torch.Tensor, features: torch.Tensor, batches: int, grid: int
) -> torch.Tensor:
    """(B, C, grid, grid, grid) zero grid holding the features at their sites."""
    dense = torch.zeros(batches, features.shape[1], grid, grid, grid, dtype=features.dtype)
    b, x, y, z = coordinates.T
    dense[b, :, x, y, z] = features
    return dense


def dense_weight(weight: torch.Tensor, kernel_size: int) -> torch.Tensor:
    """Our (k^3, C_in, C_out) weight as conv3d's (C_out, C_in, k, k, k)."""
    k = kernel_size
    return weight.reshape(k, k, k, weight.shape[1], weight.shape[2]).permute(4, 3, 0, 1, 2)


def test_keys_round_trip_with_negative_coordinates() -> None:
    coordinates = np.array([[0, -5, 3, -1], [3, 100, -200, 0], [1, 0, 0, 0]])
    assert np.array_equal(unpack_keys(pack_keys(coordinates)), coordinates)
    order = np.argsort(pack_keys(coordinates))
    assert order.tolist() == [0, 2, 1]  # lexicographic: batch first


@pytest.mark.parametrize("kernel_size", [3, 5])
def test_submanifold_equals_dense_conv3d_at_active_sites(kernel_size: int) -> None:
    generator = np.random.default_rng(1)
    coordinates = random_sites(generator, 120, batches=2)
    features = torch.randn(coordinates.shape[0], 3, dtype=torch.float64)
    conv = SubmanifoldConv3d(3, 4, kernel_size, generator=torch.Generator().manual_seed(2))
    conv = conv.double()
    output = conv(SparseTensor.from_coordinates(coordinates, features)).features
    dense = functional.conv3d(
        densify(coordinates, features, 2, GRID),
        dense_weight(conv.weight, kernel_size),
        padding=kernel_size // 2,
    )
    b, x, y, z = coordinates.T
    expected = dense[b, :, x, y, z]
    assert torch.allclose(output, expected, atol=1e-12)


@pytest.mark.parametrize("kernel_size", [2, 3])
def test_stride_two_equals_dense_strided_conv_at_active_outputs(kernel_size: int) -> None:
    generator = np.random.default_rng(3)
    coordinates = random_sites(generator, 90, batches=2)
    features = torch.randn(coordinates.shape[0], 2, dtype=torch.float64)
    conv = DownsampleConv3d(2, 5, kernel_size, generator=torch.Generator().manual_seed(4))
    conv = conv.double()
    output = conv(SparseTensor.from_coordinates(coordinates, features))
    coarse = output.coordinates
    expected_sites = torch.unique(
        torch.cat([coordinates[:, :1], coordinates[:, 1:] // 2], dim=1), dim=0
    )
    assert torch.equal(coarse, expected_sites)
    assert output.level == 1 and output.stride == 2
    dense = functional.conv3d(
        densify(coordinates, features, 2, GRID),
        dense_weight(conv.weight, kernel_size),
        stride=2,
        padding=(kernel_size - 1) // 2,
    )
    b, x, y, z = coarse.T
    assert torch.allclose(output.features, dense[b, :, x, y, z], atol=1e-12)


@pytest.mark.parametrize("kernel_size", [2, 3])
def test_transposed_conv_restores_fine_sites_and_equals_dense(kernel_size: int) -> None:
    generator = np.random.default_rng(5)
    coordinates = random_sites(generator, 100)
    features = torch.randn(coordinates.shape[0], 2, dtype=torch.float64)
    fine = SparseTensor.from_coordinates(coordinates, features)
    down = DownsampleConv3d(2, 3, kernel_size, generator=torch.Generator().manual_seed(6))
    up = TransposedConv3d(3, 4, kernel_size, generator=torch.Generator().manual_seed(7))
    coarse = down.double()(fine)
    restored = up.double()(coarse)
    assert restored.level == 0
    assert torch.equal(restored.coordinates, coordinates)  # same rows, same (unsorted) order
    assert restored.features.shape == (coordinates.shape[0], 4)
    half = GRID // 2
    dense_weight_t = dense_weight(up.weight, kernel_size).transpose(0, 1)  # (C_in, C_out, k^3)
    dense = functional.conv_transpose3d(
        densify(coarse.coordinates, coarse.features, 1, half),
        dense_weight_t,
        stride=2,
        padding=(kernel_size - 1) // 2,
        output_padding=1 if kernel_size == 3 else 0,
    )
    b, x, y, z = coordinates.T
    assert torch.allclose(restored.features, dense[b, :, x, y, z], atol=1e-12)


def test_gradients_flow_and_match_dense() -> None:
    generator = np.random.default_rng(8)
    coordinates = random_sites(generator, 80)
    features = torch.randn(coordinates.shape[0], 2, dtype=torch.float64, requires_grad=True)
    conv = SubmanifoldConv3d(2, 3, 3, generator=torch.Generator().manual_seed(9)).double()
    down = DownsampleConv3d(3, 3, 2, generator=torch.Generator().manual_seed(10)).double()
    up = TransposedConv3d(3, 2, 2, generator=torch.Generator().manual_seed(11)).double()
    output = up(down(conv(SparseTensor.from_coordinates(coordinates, features))))
    (output.features**2).sum().backward()
    for parameter in (conv.weight, down.weight, up.weight):
        assert parameter.grad is not None and parameter.grad.abs().sum() > 0
    assert features.grad is not None and features.grad.abs().sum() > 0

    # The submanifold weight gradient equals the dense one for a loss read at the active sites.
    target = torch.randn(coordinates.shape[0], 3, dtype=torch.float64)
    conv.weight.grad = None
    sparse = conv(SparseTensor.from_coordinates(coordinates, features.detach())).features
    (sparse * target).sum().backward()
    weight = conv.weight.detach().clone().requires_grad_(True)
    dense = functional.conv3d(
        densify(coordinates, features.detach(), 1, GRID), dense_weight(weight, 3), padding=1
    )
    b, x, y, z = coordinates.T
    (dense[b, :, x, y, z] * target).sum().backward()
    assert torch.allclose(weight.grad, conv.weight.grad, atol=1e-10)


@pytest.mark.parametrize("method", ["pairs", "table"])
def test_evaluation_methods_agree(method: str) -> None:
    generator = np.random.default_rng(14)
    coordinates = random_sites(generator, 150, batches=2)
    features = torch.randn(coordinates.shape[0], 3, dtype=torch.float64)
    seeds = torch.Generator().manual_seed(15)
    convs = [
        SubmanifoldConv3d(3, 4, 3, generator=seeds).double(),
        DownsampleConv3d(4, 5, 2, generator=seeds).double(),
        TransposedConv3d(5, 2, 2, generator=seeds).double(),
    ]

    def run(selected: str) -> torch.Tensor:
        tensor = SparseTensor.from_coordinates(coordinates, features)
        for conv in convs:
            conv.method = selected
            tensor = conv(tensor)
        return tensor.features

    reference = run("auto")
    assert torch.allclose(run(method), reference, atol=1e-12)
    up_map = CoordinateManager(coordinates).upsample_map(0, 2)
    assert up_map.single_source() is not None  # kernel 2 upsampling: one parent per fine site


def test_kernel_maps_cached_once_per_level() -> None:
    coordinates = random_sites(np.random.default_rng(12), 50)
    manager = CoordinateManager(coordinates)
    first = manager.submanifold_map(0, 3)
    assert manager.submanifold_map(0, 3) is first
    down = manager.downsample_map(0, 2)
    assert manager.downsample_map(0, 2) is down
    assert down.pair_count == coordinates.shape[0]  # kernel 2: each fine site feeds one output
    up = manager.upsample_map(0, 2)  # built directly with the parity map: equals the transpose
    generic = down.transposed()
    assert torch.equal(up.table(), generic.table())
    assert torch.equal(up.single_source(), generic.single_source())
    for kernel_map in (first, down, up, manager.submanifold_map(1, 5)):
        active = int((kernel_map.table() != kernel_map.input_count).sum())
        assert kernel_map.pair_count == active


def test_deterministic_and_empty_input() -> None:
    coordinates = random_sites(np.random.default_rng(13), 150)
    features = torch.randn(coordinates.shape[0], 4)
    conv = SubmanifoldConv3d(4, 4, 3)
    first = conv(SparseTensor.from_coordinates(coordinates, features)).features
    second = conv(SparseTensor.from_coordinates(coordinates, features)).features
    assert torch.equal(first, second)
    empty = SparseTensor.from_coordinates(torch.empty(0, 4, dtype=torch.int64), torch.empty(0, 4))
    assert conv(empty).features.shape == (0, 4)
    assert DownsampleConv3d(4, 2)(empty).features.shape == (0, 2)


def test_duplicate_coordinates_rejected() -> None:
    coordinates = torch.tensor([[0, 1, 1, 1], [0, 0, 0, 0], [0, 1, 1, 1]])
    with pytest.raises(ValueError, match="duplicate"):
        CoordinateManager(coordinates)
