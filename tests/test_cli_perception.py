"""The dataset, train, evaluate and classify verbs end to end on tiny data."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from husky_sim.cli.perception import add_perception_parsers, run_perception_command
from husky_sim.errors import InputError

WORLDS = Path(__file__).resolve().parents[1] / "worlds"


def run(*arguments: str) -> int:
    parser = argparse.ArgumentParser(prog="husky-sim")
    add_perception_parsers(parser.add_subparsers(dest="verb", required=True))
    return run_perception_command(parser.parse_args(list(arguments)))


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    folder = tmp_path_factory.mktemp("verbs")
    data = folder / "data"
    assert (
        run(
            "dataset",
            "--out",
            str(data),
            "--worlds",
            "3",
            "--scans-per-world",
            "1",
            "--seed",
            "5",
            "--columns",
            "512",
            "--quiet",
        )
        == 0
    )
    model = folder / "model.pt"
    assert run("train", "--data", str(data), "--out", str(model), "--epochs", "1") == 0
    return folder, data, model


def test_dataset_and_train_outputs(trained, capsys):
    folder, data, model = trained
    manifest = json.loads((data / "manifest.json").read_text())
    assert manifest["scans"] == 3 and len(manifest["shards"]) == 3
    assert model.is_file() and model.with_suffix(".png").stat().st_size > 10_000


def test_evaluate_json(trained, capsys):
    _, data, model = trained
    assert run("evaluate", "--data", str(data), "--model", str(model), "--json") == 0
    result = json.loads(capsys.readouterr().out)
    assert result["scans"] == 3
    for name in ("cnn", "geometric"):
        assert set(result[name]) >= {"precision", "recall", "f1", "iou", "accuracy"}
        assert 0.0 <= result[name]["f1"] <= 1.0
    assert run("evaluate", "--data", str(data), "--model", str(model)) == 0
    assert "| geometric |" in capsys.readouterr().out


def test_classify_a_scan_file(trained, tmp_path, capsys):
    from husky_sim.cli import main

    _, _, model = trained
    scan = tmp_path / "scan.npz"
    assert (
        main(
            [
                "scan",
                "--world",
                str(WORLDS / "open_field.yaml"),
                "--pose",
                "0,0,0",
                "--columns",
                "512",
                "--out",
                str(scan),
            ]
        )
        == 0
    )
    out = tmp_path / "classified.npz"
    assert run("classify", "--scan", str(scan), "--model", str(model), "--out", str(out)) == 0
    points = np.load(scan)["points"]
    with np.load(out) as result:
        assert result["traversable_mask"].shape == points.shape
        assert len(result["traversable_world"]) + len(result["obstacle_world"]) == points.size
    ply = tmp_path / "classified.ply"
    assert run("classify", "--scan", str(scan), "--backend", "ground_truth", "--out", str(ply)) == 0
    import open3d as o3d

    cloud = o3d.io.read_point_cloud(str(ply))
    assert len(cloud.points) == points.size
    colours = np.unique(np.round(np.asarray(cloud.colors) * 255).astype(int), axis=0)
    assert {tuple(row) for row in colours} <= {(95, 158, 160), (106, 90, 205)}
    # A .pcd written by Open3D (no labels, no pose) goes through the geometric backend.
    pcd = tmp_path / "cloud.pcd"
    o3d.io.write_point_cloud(str(pcd), cloud)
    out = tmp_path / "from_pcd.npz"
    assert run("classify", "--scan", str(pcd), "--backend", "geometric", "--out", str(out)) == 0
    assert np.load(out)["traversable_mask"].mean() > 0.5  # an open field


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (("dataset", "--out", "x", "--worlds", "0"), "--worlds"),
        (("dataset", "--out", "x", "--seed", "-1"), "--seed"),
        (("dataset", "--out", "x", "--sensors", "OS2-32"), "--sensors: unknown LiDAR model"),
        (("dataset", "--out", "x", "--sensors", ","), "--sensors"),
        (("dataset", "--out", "x", "--mount-height", "2", "1"), "--mount-height"),
        (("dataset", "--out", "x", "--dropout", "nan"), "--dropout"),
        (("dataset", "--out", "x", "--dropout", "0", "0.1", "0.2"), "--dropout"),
        (("dataset", "--out", "x", "--mount-height", "5"), "mount_height"),
        (("tune-geometric", "--data", "/nonexistent"), "--data"),
        (("train", "--data", "/nonexistent"), "--data"),
        (("train", "--data", ".", "--out", "model.bin"), "--out"),
        (("evaluate", "--data", "/nonexistent", "--model", "/nonexistent.pt"), "not found"),
        (("classify", "--scan", "/nonexistent.npz", "--backend", "geometric"), "--scan"),
        (("classify", "--scan", "x.npz", "--out", "x.txt"), "--out"),
    ],
)
def test_bad_input_is_an_input_error(arguments, message):
    with pytest.raises(InputError, match=message):
        run(*arguments)


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (("dataset", "--out", "x", "--columns", "300"), "--columns"),
        (("train", "--data", ".", "--feature", "colour"), "--feature"),
        (("train", "--data", ".", "--loss", "hinge"), "--loss"),
        (("classify", "--scan", "x.npz", "--backend", "magic"), "--backend"),
    ],
)
def test_values_outside_a_fixed_set_are_usage_errors(capsys, arguments, message):
    """Fixed value sets are argparse choices: refused before any work, listed in --help."""
    with pytest.raises(SystemExit) as error:
        run(*arguments)
    assert error.value.code == 2
    assert message in capsys.readouterr().err


def test_help_lists_the_verbs(capsys):
    with pytest.raises(SystemExit):
        run("dataset", "--help")
    assert "--scans-per-world" in capsys.readouterr().out


def test_handlers_table_is_filled():
    handlers: dict = {"run": print}
    parser = argparse.ArgumentParser(prog="husky-sim")
    add_perception_parsers(parser.add_subparsers(dest="verb"), handlers)
    assert set(handlers) == {"run", "dataset", "train", "evaluate", "classify", "tune-geometric"}
    assert handlers["train"] is run_perception_command
