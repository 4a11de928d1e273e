"""Waypoint missions through the real simulator: sensors -> estimate -> controller -> drive."""

import json
from pathlib import Path

import pytest

from husky_sim.cli import main

SCENARIOS = Path(__file__).resolve().parents[1] / "worlds" / "scenarios"


def test_five_waypoints_reached_with_small_cross_track_error(tmp_path):
    out = tmp_path / "five"
    assert main(["run", str(SCENARIOS / "five_waypoints.yaml"), "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["success"] and metrics["reason"] == "all waypoints reached"
    assert metrics["waypoints_reached"] == metrics["waypoints_total"] == 5
    assert metrics["collisions"] == 0
    assert 0.0 < metrics["xte_mean_m"] < 0.15 and metrics["xte_max_m"] < 0.5
    assert metrics["controller"] == "lyapunov" and metrics["heading"] == "gnss"
    rows = (out / "trajectory.csv").read_text().splitlines()
    header = rows[0].split(",")
    last = dict(zip(header, rows[-1].split(","), strict=True))
    assert float(last["x"]) == pytest.approx(6.0, abs=0.4)
    assert float(last["y"]) == pytest.approx(8.0, abs=0.4)
    assert last["est_x"] != ""  # the robot's belief is logged beside the truth
    assert (out / "run.rrd").stat().st_size > 10_000


def test_mission_is_deterministic(tmp_path):
    outputs = []
    for name in ("a", "b"):
        out = tmp_path / name
        main(
            [
                "run",
                str(SCENARIOS / "five_waypoints.yaml"),
                "--out",
                str(out),
                "--no-record",
                "--seed",
                "3",
            ]
        )
        outputs.append((out / "trajectory.csv").read_bytes())
    assert outputs[0] == outputs[1]


def write_scenario(tmp_path: Path, mission: str, extra: str = "") -> Path:
    path = tmp_path / "scenario.yaml"
    path.write_text(
        "world: {size: [40, 40]}\nduration: 30\nsensors: {lidar: {enabled: false}}\n"
        f"mission:\n{mission}\n{extra}"
    )
    return path


@pytest.mark.parametrize(
    ("mission", "extra", "message"),
    [
        (
            "  route: {waypoints_xy: [[1, 1], [90, 0]]}",
            "",
            "mission.route: waypoint 1 at (90.00, 0.00) m is outside the world",
        ),
        (
            "  route: {waypoints_xy: [[1, 1]]}\n  precision: -1",
            "",
            "mission.precision: expected a positive number, got -1",
        ),
        (
            "  route: {waypoints_xy: [[1, 1]]}",
            "controller: {type: mpc}",
            "controller.type: expected one of",
        ),
        ("  route: {csv: nowhere.csv}", "", "nowhere.csv"),
        (
            "  route: {waypoints_xy: [[1, 1]]}",
            "commands: [[0, 1, 0]]",
            "commands: expected either a mission or open-loop commands",
        ),
    ],
)
def test_bad_missions_exit_2(tmp_path, capsys, mission, extra, message):
    path = write_scenario(tmp_path, mission, extra)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err
    assert message in error and "Traceback" not in error


def test_route_csv_with_nan_is_rejected(tmp_path):
    route = tmp_path / "route.csv"
    route.write_text("latitude,longitude\n38.274883,-0.685636\nnan,-0.6856\n38.2749,-0.6857\n")
    path = write_scenario(tmp_path, "  route: {csv: route.csv}")
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    assert not (tmp_path / "out").exists()  # rejected before anything is written


def test_goto_plans_from_the_fix_and_drives_to_the_goal(tmp_path, capsys):
    out = tmp_path / "goto"
    code = main(["goto", "--from", "Innova", "--to-xy=-60,20", "--out", str(out), "--no-record"])
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["success"] and metrics["collisions"] == 0
    assert metrics["global_path_length_m"] == pytest.approx(40.0, abs=2.0)
    assert metrics["distance_m"] == pytest.approx(metrics["global_path_length_m"], rel=0.1)
    assert metrics["xte_max_m"] < 0.3
    header = (out / "global_path.csv").read_text().splitlines()[0]
    assert header == "latitude,longitude"
    assert (out / "route.png").stat().st_size > 10_000
    assert "Innova" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--to", "Atlantis"], "unknown building 'Atlantis'"),
        (["--to-xy", "abc"], "--to-xy: expected X,Y"),
        (["--to-xy=900,900"], "goal"),
        (["--world", str(SCENARIOS.parent / "open_field.yaml"), "--to", "Altet"], "no OSM extract"),
    ],
)
def test_goto_bad_input_exits_2(tmp_path, capsys, arguments, message):
    out = tmp_path / "goto"
    assert main(["goto", *arguments, "--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()
