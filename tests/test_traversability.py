"""Traversability service: backends on a fresh scan, the shipped model, edge cases."""

from __future__ import annotations

import numpy as np
import pytest

from husky_sim.errors import InputError
from husky_sim.perception.dataset import random_world, scan_poses
from husky_sim.perception.scores import ConfusionCounts
from husky_sim.perception.traversability import DEFAULT_MODEL, TraversabilityClassifier
from husky_sim.sensors.lidar import Lidar, LidarConfig, to_world
from husky_sim.sensors.raycast import Raycaster
from husky_sim.sensors.suite import sensor_rng
from husky_sim.sim.simulation import Simulation, StartPose
from husky_sim.sim.world import build_world

# Not drawn by the training dataset's SeedSequence: mild fractal, rough fractal (1 m peak to
# peak; its per-triangle slope labels are speckled) and flat terrain.
FRESH_WORLDS = (424242, 515151, 111)


def fresh_scan(world_seed: int, columns: int = 1024):
    """One OS1 scan in a random world the shipped model never saw, as `husky-sim scan` casts."""
    world = build_world(random_world(world_seed))
    pose = scan_poses(world, 1, np.random.default_rng([world_seed, 1]))[0]
    sim = Simulation(world, start=StartPose(*pose))
    raycaster = Raycaster.from_model(sim.model, sim.data, sim.semantics)
    lidar = Lidar(
        LidarConfig(columns=columns), sim.model, sim.semantics, sensor_rng(0, "lidar"), raycaster
    )
    return lidar.sample(sim.data)


@pytest.fixture(scope="module")
def scans():
    return [fresh_scan(seed) for seed in FRESH_WORLDS]


def test_ground_truth_backend_and_world_split(scans):
    cloud = scans[0]
    service = TraversabilityClassifier(backend="ground_truth")
    result = service.classify(cloud)
    np.testing.assert_array_equal(result.traversable_mask, cloud.points["traversable"])
    assert result.dropped == 0 and result.time_s >= 0.0
    traversable, obstacle = service.split_world(cloud, result.traversable_mask)
    assert len(traversable) + len(obstacle) == cloud.points.size
    np.testing.assert_allclose(traversable, to_world(cloud)[cloud.points["traversable"]], atol=1e-5)


def test_geometric_backend_beats_chance(scans):
    result = TraversabilityClassifier(backend="geometric").classify(scans[0])
    counts = ConfusionCounts.from_predictions(
        result.traversable_mask, scans[0].points["traversable"]
    )
    assert counts.accuracy > 0.7
    assert set(np.unique(result.probabilities)) <= {0.0, 1.0}


def test_shipped_model_beats_all_traversable_on_fresh_worlds(scans):
    assert DEFAULT_MODEL.is_file() and DEFAULT_MODEL.stat().st_size < 10 * 2**20
    service = TraversabilityClassifier(threads=1)
    assert 0.0 < service.threshold < 1.0
    assert not set(FRESH_WORLDS) & {
        s for seeds in service.metadata["splits"].values() for s in seeds
    }
    geometric = TraversabilityClassifier(backend="geometric")
    cnn, trivial, baseline = ConfusionCounts(), ConfusionCounts(), ConfusionCounts()
    for seed, cloud in zip(FRESH_WORLDS, scans, strict=True):
        truth = cloud.points["traversable"]
        result = service.classify(cloud)
        assert result.probabilities.dtype == np.float32
        assert ((result.probabilities >= 0) & (result.probabilities <= 1)).all()
        counts = ConfusionCounts.from_predictions(result.traversable_mask, truth)
        if random_world(seed).terrain.amplitude < 0.5 or random_world(seed).terrain.type == "flat":
            assert counts.f1 >= 0.95  # measured 0.994 on both
        cnn = cnn + counts
        trivial = trivial + ConfusionCounts.from_predictions(np.ones_like(truth), truth)
        baseline = baseline + ConfusionCounts.from_predictions(
            geometric.classify(cloud).traversable_mask, truth
        )
    assert cnn.f1 > trivial.f1 + 0.1
    assert cnn.f1 >= baseline.f1 - 0.005
    assert cnn.accuracy > 0.85


def test_nan_points_are_dropped_and_counted(scans):
    points = scans[0].points.copy()
    points["x"][:5] = np.nan
    points["z"][5] = np.inf
    result = TraversabilityClassifier(backend="geometric").classify(points)
    assert result.dropped == 6
    assert not result.traversable_mask[:6].any() and not result.valid[:6].any()
    assert result.valid[6:].all()
    # The service answer: two finite clouds that partition the kept points, and probabilities.
    traversable, obstacles, probabilities = result
    assert len(traversable) + len(obstacles) == len(points) - 6
    assert np.isfinite(traversable).all() and np.isfinite(obstacles).all()
    assert traversable.shape[1] == 3 and len(traversable) == result.traversable_mask.sum()
    assert probabilities.shape == (len(points),)


def test_empty_or_all_nan_clouds_give_empty_outputs():
    classifier = TraversabilityClassifier(backend="geometric")
    empty = classifier.classify(np.zeros((0, 3)))
    assert empty.traversable_mask.shape == (0,) and empty.probabilities.shape == (0,)
    traversable, obstacles, probabilities = empty
    assert traversable.shape == (0, 3) and obstacles.shape == (0, 3) and probabilities.size == 0
    nan = classifier.classify(np.full((4, 3), np.nan))
    assert nan.dropped == 4 and not nan.traversable_mask.any()


def test_bad_input():
    with pytest.raises(InputError, match="backend"):
        TraversabilityClassifier(backend="magic")
    with pytest.raises(InputError, match="threshold"):
        TraversabilityClassifier(backend="geometric", threshold=1.5)
    with pytest.raises(InputError, match="not found"):
        TraversabilityClassifier("/nonexistent/model.pt")
    with pytest.raises(InputError, match="traversable"):
        TraversabilityClassifier(backend="ground_truth").classify(np.zeros((3, 3)))


def test_corrupt_model_is_an_input_error(tmp_path):
    path = tmp_path / "broken.pt"
    path.write_bytes(b"not a checkpoint")
    with pytest.raises(InputError, match="unreadable"):
        TraversabilityClassifier(path)
