"""Training: world-level splits, a few steps lower the loss, the threshold comes from validation."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from husky_sim.errors import InputError
from husky_sim.perception.dataset import DatasetConfig, generate_dataset, iter_scans
from husky_sim.perception.network import NetworkConfig, TraversabilityNetwork, load_network
from husky_sim.perception.training import (
    TrainingConfig,
    _prepare,
    point_loss,
    save_trained,
    split_worlds,
    train,
    train_steps,
)
from husky_sim.sim.semantics import CLASS_IDS

SMALL_NETWORK = NetworkConfig(
    stem_channels=8,
    encoder_channels=(8, 16),
    decoder_channels=(8, 8),
    decoder_skips=(True, True),
    encoder_blocks=(1, 1),
    decoder_blocks=(1, 1),
)


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory):
    out = tmp_path_factory.mktemp("data")
    generate_dataset(DatasetConfig(worlds=3, scans_per_world=1, seed=11, columns=512), out, False)
    return out


def test_split_by_world_is_a_deterministic_partition():
    seeds = list(range(100, 140))
    splits = split_worlds(seeds, seed=0, validation_fraction=0.1, test_fraction=0.2)
    parts = [set(splits[name]) for name in ("train", "validation", "test")]
    assert [len(part) for part in parts] == [28, 4, 8]
    assert set.union(*parts) == set(seeds)
    assert sum(len(part) for part in parts) == len(seeds)  # disjoint
    assert split_worlds(seeds[::-1], 0, 0.1, 0.2) == splits  # order of the input is irrelevant
    assert split_worlds(seeds, 1, 0.1, 0.2) != splits
    small = split_worlds([5, 6, 7], 0, 0.1, 0.1)
    assert [len(small[name]) for name in ("train", "validation", "test")] == [1, 1, 1]
    with pytest.raises(InputError, match="world"):
        split_worlds([], 0, 0.1, 0.1)
    with pytest.raises(InputError, match="2 world"):
        split_worlds([1, 2], 0, 0.5, 0.5)


def test_focal_loss_down_weights_easy_points():
    logits = torch.tensor([4.0, -4.0, 0.0])
    truth = torch.tensor([1.0, 0.0, 1.0])
    bce = point_loss(logits, truth, "bce", 2.0)
    focal = point_loss(logits, truth, "focal", 2.0)
    assert float(focal) < 0.5 * float(bce)
    assert float(point_loss(logits, truth, "focal", 0.0)) == pytest.approx(float(bce))


def test_small_obstacle_points_weigh_more(tiny_data):
    logits = torch.tensor([2.0, -1.0, 0.5])
    truth = torch.tensor([1.0, 1.0, 0.0])
    weight = torch.tensor([1.0, 5.0, 1.0])
    each = torch.nn.functional.binary_cross_entropy_with_logits(logits, truth, reduction="none")
    expected = float((each * weight).sum() / weight.sum())
    assert float(point_loss(logits, truth, "bce", 2.0, weight)) == pytest.approx(expected)
    scan = list(iter_scans(tiny_data))[0]
    network = TraversabilityNetwork(SMALL_NETWORK, torch.Generator().manual_seed(0))
    weights = _prepare(network, [scan], small_obstacle_weight=5.0)[0].weight.numpy()
    small = np.isin(scan.label, [CLASS_IDS["rock"], CLASS_IDS["box"]])
    assert small.any() and np.all(weights[small] == 5.0) and np.all(weights[~small] == 1.0)


def test_a_few_steps_reduce_the_loss(tiny_data):
    torch.set_num_threads(1)
    scans = list(iter_scans(tiny_data))[:1]
    network = TraversabilityNetwork(SMALL_NETWORK, torch.Generator().manual_seed(0))
    prepared = _prepare(network, scans)
    config = TrainingConfig(learning_rate=1e-2, scans_per_step=1)
    losses = train_steps(network, prepared, config, 12, torch.Generator().manual_seed(0))
    assert len(losses) == 12
    assert losses[0] == pytest.approx(np.log(2.0), abs=0.1)  # an untrained head says 0.5
    assert np.mean(losses[-3:]) < 0.8 * np.mean(losses[:3])


def test_train_chooses_a_threshold_and_saves_metadata(tiny_data, tmp_path):
    config = TrainingConfig(epochs=2, seed=0, network=SMALL_NETWORK, threads=1)
    messages = []
    result = train(tiny_data, config, log=messages.append)
    assert [len(result.splits[name]) for name in ("train", "validation", "test")] == [1, 1, 1]
    assert 0.0 < result.threshold < 1.0
    assert len(result.history["validation_f1"]) == 2
    assert result.metrics["test"]["scans"] == 1
    assert 0.0 <= result.metrics["test"]["cnn"]["f1"] <= 1.0
    assert "geometric" in result.metrics["test"]
    assert any("epoch 2/2" in message for message in messages)
    path = tmp_path / "model.pt"
    save_trained(result, path, tiny_data, config)
    network, metadata = load_network(path)
    assert metadata["threshold"] == result.threshold
    assert metadata["input_features"] == "occupancy"
    assert metadata["dataset"]["seed"] == 11
    assert metadata["splits"] == result.splits
    assert network.parameter_count() == result.network.parameter_count()
