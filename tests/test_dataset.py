"""Traversability dataset: shards, manifest, reproducibility, label consistency, world variety."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from husky_sim.errors import InputError
from husky_sim.perception.dataset import (
    DatasetConfig,
    generate_dataset,
    generate_world_scans,
    iter_scans,
    random_world,
    read_manifest,
    scan_poses,
    world_seeds,
)
from husky_sim.sim.semantics import CLASS_IDS, GROUND_CLASSES, OBSTACLE_CLASSES
from husky_sim.sim.world import build_world

TINY = DatasetConfig(worlds=2, scans_per_world=1, seed=3, columns=512)


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("dataset")
    return out, generate_dataset(TINY, out, progress=False)


def test_files_and_manifest(tiny_dataset):
    out, manifest = tiny_dataset
    assert sorted(path.name for path in out.iterdir()) == [
        "manifest.json",
        "world_0000.npz",
        "world_0001.npz",
    ]
    assert json.loads((out / "manifest.json").read_text()) == read_manifest(out)
    assert manifest["world_seeds"] == world_seeds(TINY)
    assert manifest["scans"] == 2
    assert manifest["config"]["columns"] == 512
    assert manifest["config"]["max_slope_deg"] == pytest.approx(20.0)
    assert sum(manifest["class_points"].values()) == manifest["points"]
    assert sum(shard["points"] for shard in manifest["shards"]) == manifest["points"]
    assert 0.05 < manifest["traversable_fraction"] < 0.95
    scans = list(iter_scans(out))
    assert len(scans) == 2
    # 128 x 512 rays; the robot's body and the sky take some.
    assert all(20_000 < scan.xyz.shape[0] <= 128 * 512 for scan in scans)
    assert sum(scan.xyz.shape[0] for scan in scans) == manifest["points"]


def test_labels_consistent(tiny_dataset):
    out, _ = tiny_dataset
    ground = [CLASS_IDS[name] for name in GROUND_CLASSES]
    obstacle = [CLASS_IDS[name] for name in OBSTACLE_CLASSES]
    for scan in iter_scans(out):
        assert np.isin(scan.label[scan.traversable], ground).all()
        assert not scan.traversable[np.isin(scan.label, obstacle)].any()


def test_flat_ground_around_the_robot_is_traversable():
    seed = next(seed for seed in range(100) if random_world(seed).terrain.type == "flat")
    arrays = generate_world_scans(TINY, seed)
    xyz, traversable = arrays["xyz"], arrays["traversable"]
    # The sensor rides 0.7 m up: on flat ground, points within 4 m at ground level are drivable.
    near = (np.hypot(xyz[:, 0], xyz[:, 1]) < 4.0) & (np.abs(xyz[:, 2] + 0.7) < 0.1)
    assert near.sum() > 1000
    assert traversable[near].mean() > 0.95


def test_reproducible_for_a_seed():
    seed = world_seeds(TINY)[0]
    first = generate_world_scans(TINY, seed)
    second = generate_world_scans(TINY, seed)
    for key in ("xyz", "traversable", "label", "scan_offsets", "poses"):
        np.testing.assert_array_equal(first[key], second[key])
    assert world_seeds(DatasetConfig(worlds=2, seed=4)) != world_seeds(TINY)
    assert len(set(world_seeds(DatasetConfig(worlds=50, seed=0)))) == 50


def test_random_worlds_cover_every_class_and_both_ramp_slopes():
    worlds = [random_world(seed) for seed in range(12)]
    types = {scatter.type for world in worlds for scatter in world.scatter if scatter.count}
    assert types == set(OBSTACLE_CLASSES) | {"ramp"}
    assert {world.terrain.type for world in worlds} == {"flat", "fractal"}
    assert len({world.terrain.surface for world in worlds}) == 3
    slopes = [
        math.degrees(math.atan(bound[2] / bound[0]))
        for world in worlds
        for scatter in world.scatter
        if scatter.type == "ramp"
        for bound in (scatter.size_min, scatter.size_max)
    ]
    assert min(slopes) < 10.0 and max(slopes) > 35.0
    assert not any(18.01 < slope < 22.99 for slope in slopes)  # a margin about the 20 deg limit


def test_poses_are_free_of_obstacles():
    world = build_world(random_world(5))
    poses = scan_poses(world, 6, np.random.default_rng(0))
    assert len(poses) == 6
    for x, y, _ in poses:
        for obstacle in world.obstacles:
            assert math.hypot(x - obstacle.x, y - obstacle.y) > obstacle.footprint_radius + 1.0


def test_bad_input():
    with pytest.raises(InputError, match="columns"):
        DatasetConfig(columns=300)
    with pytest.raises(InputError, match="manifest"):
        read_manifest(__import__("pathlib").Path(__file__).parent)
