"""TeNeXt-like traversability network: shapes, determinism, checkpoints, batching, learning."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from husky_sim.config import from_mapping
from husky_sim.errors import InputError
from husky_sim.perception.network import (
    NetworkConfig,
    TraversabilityNetwork,
    load_network,
    save_network,
)

SMALL = NetworkConfig(
    stem_channels=8,
    encoder_channels=(8, 16, 16, 32),
    decoder_channels=(16, 16, 8, 8),
)


@pytest.fixture(autouse=True)
def one_torch_thread():
    """Small sparse tensors gain nothing from a second thread, and on a loaded 2-core machine
    OpenMP barriers make two threads several times slower (measured): run tests on one."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def yard(generator: np.random.Generator, spacing: float = 0.12) -> tuple[np.ndarray, np.ndarray]:
    """Sensor-frame cloud: rough ground 0.7 m below the sensor, a wall and a post.

    Returns (N, 3) float32 xyz and the traversable truth (ground points).
    """
    axis = np.arange(-5.0, 5.0, spacing)
    x, y = np.meshgrid(axis, axis, indexing="ij")
    ground = np.stack([x.ravel(), y.ravel(), -0.7 + 0.03 * np.sin(x.ravel())], axis=1)
    heights = np.arange(-0.7, 1.0, spacing)
    wall_y, wall_z = np.meshgrid(np.arange(-3.0, 3.0, spacing), heights, indexing="ij")
    wall = np.stack([np.full(wall_y.size, 3.5), wall_y.ravel(), wall_z.ravel()], axis=1)
    angle, post_z = np.meshgrid(np.linspace(0, 2 * np.pi, 24), heights, indexing="ij")
    post = np.stack(
        [-2 + 0.3 * np.cos(angle.ravel()), 1 + 0.3 * np.sin(angle.ravel()), post_z.ravel()], 1
    )
    points = np.concatenate([ground, wall, post]) + generator.normal(0, 0.01, (1,))
    truth = np.zeros(points.shape[0], dtype=bool)
    truth[: ground.shape[0]] = True
    return points.astype(np.float32), truth


def test_default_network_size_and_output_range() -> None:
    network = TraversabilityNetwork()
    assert 150_000 < network.parameter_count() < 400_000
    points, _ = yard(np.random.default_rng(0))
    probabilities = network.classify(points)
    assert probabilities.shape == (points.shape[0],)
    assert probabilities.dtype == np.float32
    assert np.all((probabilities >= 0) & (probabilities <= 1))


def test_initialisation_is_seeded_and_leaves_global_rng_alone() -> None:
    state = torch.get_rng_state()
    first = TraversabilityNetwork(SMALL, torch.Generator().manual_seed(3))
    second = TraversabilityNetwork(SMALL, torch.Generator().manual_seed(3))
    other = TraversabilityNetwork(SMALL, torch.Generator().manual_seed(4))
    assert torch.equal(torch.get_rng_state(), state)
    for name, tensor in first.state_dict().items():
        assert torch.equal(tensor, second.state_dict()[name]), name
    assert not torch.equal(first.head.weight, other.head.weight)


def test_classify_is_deterministic_and_handles_empty_and_structured_clouds() -> None:
    network = TraversabilityNetwork(SMALL)
    points, _ = yard(np.random.default_rng(1))
    assert np.array_equal(network.classify(points), network.classify(points))
    assert network.classify(np.zeros((0, 3), dtype=np.float32)).shape == (0,)
    assert network.classify(np.array([[1.0, 2.0, -0.7]])).shape == (1,)  # one voxel, 5 levels
    empty = network.voxelize(np.zeros((0, 3), dtype=np.float32))
    with torch.no_grad():
        assert network.point_logits([empty, network.voxelize(points)]).shape == (len(points),)
    structured = np.zeros(points.shape[0], dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
    structured["x"], structured["y"], structured["z"] = points.T
    assert np.array_equal(network.classify(structured), network.classify(points))


def test_translation_by_coarsest_stride_changes_nothing() -> None:
    network = TraversabilityNetwork(SMALL)
    points, _ = yard(np.random.default_rng(2))
    shift = np.array([16 * 0.2 * 3, -16 * 0.2, 0.0], dtype=np.float32)  # whole coarse voxels
    assert np.allclose(network.classify(points), network.classify(points + shift), atol=1e-5)


def test_batch_equals_separate_clouds() -> None:
    network = TraversabilityNetwork(SMALL)
    first, _ = yard(np.random.default_rng(3))
    second = first[::3] + np.float32(0.37)
    clouds = [network.voxelize(first), network.voxelize(second)]
    with torch.no_grad():
        batched = network.point_logits(clouds)
        alone = torch.cat([network.point_logits([cloud]) for cloud in clouds])
    assert batched.shape == (first.shape[0] + second.shape[0],)
    assert torch.allclose(batched, alone, atol=1e-5)


def test_checkpoint_round_trip(tmp_path) -> None:
    config = dataclasses.replace(SMALL, input_features="occupancy_height", skip_mode="concat")
    network = TraversabilityNetwork(config, torch.Generator().manual_seed(5))
    path = tmp_path / "model.pt"
    save_network(network, path, metadata={"threshold": 0.4863})
    loaded, metadata = load_network(path)
    assert loaded.config == config
    assert metadata == {"threshold": 0.4863}
    points, _ = yard(np.random.default_rng(4))
    assert np.array_equal(loaded.classify(points), network.eval().classify(points))


def test_bad_model_files_are_input_errors(tmp_path) -> None:
    with pytest.raises(InputError, match="not found"):
        load_network(tmp_path / "missing.pt")
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"not a torch file")
    with pytest.raises(InputError, match="unreadable"):
        load_network(corrupt)
    checkpoint = TraversabilityNetwork(SMALL).checkpoint()
    checkpoint["config"]["bottleneck_divisor"] = 2
    with pytest.raises(InputError, match="state_dict"):
        TraversabilityNetwork.from_checkpoint(checkpoint)


def test_config_validation() -> None:
    with pytest.raises(InputError, match="block_kernel_size"):
        NetworkConfig(block_kernel_size=4)
    with pytest.raises(InputError, match="decoder_channels"):
        NetworkConfig(decoder_channels=(8, 8))
    with pytest.raises(InputError, match=r"decoder_channels\[1\]: skip_mode add needs 32"):
        NetworkConfig(decoder_channels=(64, 24, 16, 16))
    assert NetworkConfig(decoder_channels=(64, 24, 16, 16), skip_mode="concat")
    with pytest.raises(InputError, match="unknown key"):
        from_mapping(NetworkConfig, {"channels": 3}, "network")
    built = from_mapping(
        NetworkConfig,
        {
            "encoder_channels": [8, 8],
            "decoder_channels": [8, 4],
            "decoder_skips": [True, False],
            "encoder_blocks": [1, 2],
            "decoder_blocks": [1, 0],  # the last stage only projects 8 -> 4 channels
        },
        "network",
    )
    assert built.encoder_channels == (8, 8) and built.decoder_skips == (True, False)
    assert built.decoder_blocks == (1, 0)
    assert TraversabilityNetwork(built).classify(yard(np.random.default_rng(5))[0]).ndim == 1


def test_a_few_training_steps_lower_the_loss() -> None:
    network = TraversabilityNetwork(SMALL, torch.Generator().manual_seed(6)).train()
    points, truth = yard(np.random.default_rng(6))
    cloud = network.voxelize(points)
    target = torch.from_numpy(truth.astype(np.float32))
    optimiser = torch.optim.AdamW(network.parameters(), lr=3e-3)
    losses = []
    for _ in range(30):
        loss = torch.nn.functional.binary_cross_entropy_with_logits(
            network.point_logits([cloud]), target
        )
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        losses.append(loss.item())
    assert losses[-1] < 0.5 * losses[0], losses


def test_training_is_reproducible() -> None:
    points, truth = yard(np.random.default_rng(7))
    target = torch.from_numpy(truth.astype(np.float32))

    def train() -> dict[str, torch.Tensor]:
        network = TraversabilityNetwork(SMALL, torch.Generator().manual_seed(8))
        cloud = network.voxelize(points)
        optimiser = torch.optim.AdamW(network.parameters(), lr=1e-3)
        for _ in range(3):
            logits = network.point_logits([cloud])
            loss = torch.nn.functional.binary_cross_entropy_with_logits(logits, target)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
        return network.state_dict()

    first, second = train(), train()
    assert all(torch.equal(first[name], second[name]) for name in first)


POINT_HEAD = dataclasses.replace(SMALL, input_features="occupancy_offsets", point_head=True)


def test_the_point_head_separates_points_of_one_voxel() -> None:
    """A 0.1 m step inside 0.2 m voxels: the per-voxel head must give both sides of a voxel
    one label; the point head learns each point's own (its offset in the voxel)."""
    generator = np.random.default_rng(9)
    x, y = np.meshgrid(np.arange(-3.0, 3.0, 0.05), np.arange(-3.0, 3.0, 0.05), indexing="ij")
    x, y = x.ravel(), y.ravel()
    step = x > 0.05  # the step's edge runs through the middle of a voxel column (0 .. 0.2)
    z = -0.7 + 0.1 * step + generator.normal(0, 0.003, x.size)
    points = np.stack([x, y, z], 1).astype(np.float32)
    truth = ~step
    target = torch.from_numpy(truth.astype(np.float32))
    scores = {}
    for name, config in (("voxel", SMALL), ("point", POINT_HEAD)):
        network = TraversabilityNetwork(config, torch.Generator().manual_seed(10)).train()
        cloud = network.voxelize(points)
        optimiser = torch.optim.AdamW(network.parameters(), lr=1e-2)
        for _ in range(60):
            logits = network.point_logits([cloud])
            loss = torch.nn.functional.binary_cross_entropy_with_logits(logits, target)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
        predicted = network.eval().classify(points) >= 0.5
        edge = (x > 0.0) & (x < 0.2)  # the voxels the step cuts
        scores[name] = float(np.mean(predicted[edge] == truth[edge]))
    assert scores["voxel"] < 0.8  # one label for both sides of each cut voxel
    assert scores["point"] > 0.95


def test_point_head_checkpoints_and_batches() -> None:
    network = TraversabilityNetwork(POINT_HEAD, torch.Generator().manual_seed(11))
    first, _ = yard(np.random.default_rng(12))
    second = first[::2] + np.float32(0.31)
    clouds = [network.voxelize(first), network.voxelize(second)]
    assert clouds[0].point_offsets.shape == (first.shape[0], 3)
    assert np.abs(clouds[0].point_offsets).max() <= 0.5 + 1e-5
    with torch.no_grad():
        batched = network.point_logits(clouds)
        alone = torch.cat([network.point_logits([cloud]) for cloud in clouds])
    assert torch.allclose(batched, alone, atol=1e-5)
    with pytest.raises(RuntimeError, match="points_forward"):
        network.forward(network.prepare(clouds[:1])[0])
