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
    vegetation = {"bush", "hedge", "curb"}
    assert types == (set(OBSTACLE_CLASSES) - vegetation) | {"ramp"}
    assert not any(world.obstacles for world in worlds)
    # With vegetation: the same worlds, plus every kind of vegetation and ground feature.
    green = [random_world(seed, vegetation=True) for seed in range(12)]
    assert [world.scatter for world in green] == [world.scatter for world in worlds]
    placed = {obstacle.type for world in green for obstacle in world.obstacles}
    assert placed == vegetation | {"tall_grass", "ditch", "rock"}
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


def test_randomised_sensors_mounts_and_vegetation(tmp_path):
    """Each scan draws its LiDAR model and mount; the shard records both, and the clouds are
    those sensors': their ring counts, their mount heights above the ground."""
    from husky_sim.sensors.lidar_models import lidar_model

    config = DatasetConfig(
        worlds=2,
        scans_per_world=3,
        seed=5,
        sensors=("VLP-16", "HDL-32E"),
        mount_height=(0.5, 2.0),
        dropout=(0.05, 0.1),
        vegetation=True,
    )
    manifest = generate_dataset(config, tmp_path, progress=False)
    assert manifest["config"]["sensors"] == ["VLP-16", "HDL-32E"]
    scans = list(iter_scans(tmp_path))
    assert {scan.sensor for scan in scans} <= {"VLP-16", "HDL-32E"}
    assert len({scan.sensor for scan in scans}) == 2
    for index, shard in enumerate(manifest["shards"]):
        arrays = np.load(tmp_path / shard["file"])
        world = build_world(random_world(shard["world_seed"], 50.0, vegetation=True))
        offsets = arrays["scan_offsets"]
        for scan in range(offsets.size - 1):
            name, height = str(arrays["sensor"][scan]), float(arrays["mount_height"][scan])
            assert 0.5 <= height <= 2.0
            x, y, _ = arrays["poses"][scan]
            above = arrays["sensor_position"][scan][2] - world.ground_height(x, y)
            assert above == pytest.approx(height, abs=0.15), (index, scan)
            rings = arrays["ring"][offsets[scan] : offsets[scan + 1]]
            assert rings.max() < lidar_model(name).beams
    with pytest.raises(InputError, match="sensors"):
        DatasetConfig(sensors=("OS2-32",))
    with pytest.raises(InputError, match="mount_height"):
        DatasetConfig(mount_height=(2.0, 1.0))


def test_old_shards_read_as_the_os1_128_at_0_7_m(tiny_dataset, tmp_path):
    out, manifest = tiny_dataset
    shard = dict(np.load(out / manifest["shards"][0]["file"]))
    shard.pop("sensor"), shard.pop("mount_height")
    np.savez(tmp_path / "old.npz", **shard)
    from husky_sim.perception.dataset import read_shard

    (scan,) = read_shard(tmp_path / "old.npz")
    assert (scan.sensor, scan.mount_height) == ("OS1-128", 0.7)
