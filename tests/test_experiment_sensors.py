"""`husky-sim experiment sensors`: held-out sensor sets generated once, scored, tabled."""

import json

import pytest

from husky_sim.experiments.sensors import HELD_OUT, HeldOutSet, run_sensors_experiment
from husky_sim.perception.dataset import iter_scans

SETS = (HeldOutSet("OS1-128", 0.7, default=True), HeldOutSet("VLP-16", 0.5))


def test_sets_are_generated_once_and_scored(tmp_path):
    metrics = run_sensors_experiment(tmp_path, worlds=1, scans=1, sets=SETS, log=lambda _: None)
    rows = {row["set"]: row for row in metrics["rows"]}
    assert set(rows) == {"OS1-128@0.70m", "VLP-16@0.50m"}
    vlp = rows["VLP-16@0.50m"]
    (scan,) = iter_scans(tmp_path / "data" / "VLP-16@0.50m")
    assert (scan.sensor, scan.mount_height) == ("VLP-16", 0.5)
    assert vlp["points"] == scan.xyz.shape[0] > 1000
    for name in ("cnn", "geometric", "geometric_tuned"):
        assert 0.5 < vlp[name]["f1"] <= 1.0
    better = max(vlp["geometric"]["f1"], vlp["geometric_tuned"]["f1"])
    assert vlp["f1_margin"] == pytest.approx(vlp["cnn"]["f1"] - better)
    assert vlp["meets_bar"] == (vlp["cnn"]["f1"] >= 0.97 and vlp["f1_margin"] >= 0.02)
    assert rows["OS1-128@0.70m"]["meets_bar"]  # the training default is reported, not judged
    assert metrics["passed"] == vlp["meets_bar"]
    assert json.loads((tmp_path / "metrics.json").read_text()) == metrics
    table = (tmp_path / "table.md").read_text().splitlines()
    assert len(table) == 2 + len(SETS) and table[3].startswith("| VLP-16@0.50m |")
    assert (tmp_path / "table.csv").read_text().count("\n") == 1 + len(SETS)
    # A second run reuses the generated sets (the same shard files, untouched).
    shard = tmp_path / "data" / "VLP-16@0.50m" / "world_0000.npz"
    stamp = shard.stat().st_mtime_ns
    again = run_sensors_experiment(tmp_path, worlds=1, scans=1, sets=SETS, log=lambda _: None)
    assert shard.stat().st_mtime_ns == stamp
    assert again["rows"][1]["cnn"] == vlp["cnn"]


def test_the_published_sets_cover_three_sensors_besides_the_default():
    others = [held_out for held_out in HELD_OUT if not held_out.default]
    assert len({held_out.model for held_out in others}) >= 3
    assert {held_out.name for held_out in others} >= {
        "HDL-64E@1.73m",
        "OS1-64@1.10m",
        "VLP-16@0.50m",
    }
