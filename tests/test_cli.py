"""The CLI end to end in a temporary folder: outputs, exit codes, determinism, bad input."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from husky_sim.cli import main

WORLDS = Path(__file__).resolve().parents[1] / "worlds"


def test_drive_writes_trajectory_metrics_and_recording(tmp_path, capsys):
    out = tmp_path / "drive"
    code = main(
        [
            "drive",
            "--world",
            str(WORLDS / "open_field.yaml"),
            "--v",
            "0.5",
            "--w",
            "0",
            "--duration",
            "4",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    for key in (
        "scenario",
        "seed",
        "success",
        "reason",
        "sim_time_s",
        "wall_time_s",
        "real_time_factor",
        "distance_m",
        "collisions",
        "waypoints_total",
        "waypoints_reached",
        "waypoints_skipped",
        "xte_mean_m",
        "xte_max_m",
        "plans",
        "plan_time_mean_s",
        "classify_time_mean_s",
    ):
        assert key in metrics
    assert metrics["success"] is True and metrics["sim_time_s"] == pytest.approx(4.0)
    assert metrics["distance_m"] == pytest.approx(1.95, abs=0.1)  # 4 s at 0.5 m/s less the ramp
    lines = (out / "trajectory.csv").read_text().splitlines()
    assert lines[0].startswith("t,x,y,yaw,lat,lon,v_cmd,w_cmd,xte,target_index")
    assert len(lines) == 1 + 41
    assert (out / "run.rrd").stat().st_size > 1000
    assert "outputs" in capsys.readouterr().out


def test_drive_is_deterministic(tmp_path):
    outputs = []
    for name in ("a", "b"):
        out = tmp_path / name
        main(
            [
                "drive",
                "--world",
                str(WORLDS / "rough_terrain.yaml"),
                "--v",
                "0.6",
                "--w",
                "0.2",
                "--duration",
                "3",
                "--out",
                str(out),
                "--no-record",
            ]
        )
        outputs.append((out / "trajectory.csv").read_bytes())
        assert not (out / "run.rrd").exists()
    assert outputs[0] == outputs[1]


def test_drive_from_commands_csv_and_collision_exit_code(tmp_path):
    world = tmp_path / "wall.yaml"
    world.write_text(
        "size: [30, 30]\nobstacles:\n  - {type: wall, pos: [3, 0], yaw: 90, size: [4, 0.3, 1.5]}\n"
    )
    commands = tmp_path / "commands.csv"
    commands.write_text("t,v,w\n0,0.8,0\n")
    out = tmp_path / "hit"
    code = main(
        [
            "drive",
            "--world",
            str(world),
            "--commands",
            str(commands),
            "--duration",
            "8",
            "--out",
            str(out),
            "--no-record",
        ]
    )
    assert code == 1
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["collisions"] == 1 and metrics["collision_classes"] == ["wall"]
    assert metrics["reason"].startswith("collision with wall")


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--v", "nan", "--duration", "2"], "--v: expected a finite number"),
        (["--v", "0.5"], "--duration: required"),
        (["--v", "0.5", "--duration", "-1"], "--duration: expected a positive number"),
        (["--v", "0.5", "--duration", "1", "--start", "500,0,0"], "start: expected a pose inside"),
        (["--commands", "missing.csv"], "--commands: file not found"),
    ],
)
def test_bad_drive_input_exits_2_with_one_line(tmp_path, capsys, arguments, message):
    out = tmp_path / "out"
    code = main(
        ["drive", "--world", str(WORLDS / "open_field.yaml"), "--out", str(out), *arguments]
    )
    assert code == 2
    error = capsys.readouterr().err.strip()
    assert message in error and "\n" not in error and "Traceback" not in error
    assert not out.exists()


def test_bad_input_leaves_earlier_outputs_intact(tmp_path):
    out = tmp_path / "keep"
    assert (
        main(
            [
                "drive",
                "--world",
                str(WORLDS / "open_field.yaml"),
                "--v",
                "0.3",
                "--duration",
                "1",
                "--out",
                str(out),
                "--no-record",
            ]
        )
        == 0
    )
    before = (out / "metrics.json").read_bytes()
    bad = tmp_path / "bad.yaml"
    bad.write_text("world: {size: [10, 10], unknown_key: 1}\n")
    assert main(["run", str(bad), "--out", str(out)]) == 2
    assert (out / "metrics.json").read_bytes() == before


def test_run_default_scenario_and_console_script(tmp_path):
    """The default is the obstacle-course navigation; its first 60 s reach the first waypoint
    (the whole loop is `husky-sim experiment obstacles`). A cut-short mission is a failure."""
    out = tmp_path / "default"
    result = subprocess.run(
        [sys.executable, "-m", "husky_sim.cli", "run", "--duration", "60", "--out", str(out),
         "--no-record"],
        capture_output=True,
        text=True,
        timeout=300,
    )  # fmt: skip
    assert result.returncode == 1, result.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["scenario"] == "obstacle_navigation" and metrics["collisions"] == 0
    assert metrics["reason"] == "timeout" and metrics["sim_time_s"] == pytest.approx(60, abs=0.2)
    assert metrics["waypoints_reached"] >= 1 and metrics["plans"] >= 2
    assert metrics["real_time_factor"] > 1.0
    assert main(["run", "--duration", "nan", "--out", str(out)]) == 2


def test_view_fails_clearly_headless(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", str(WORLDS / "open_field.yaml")]) == 1
    assert "no display" in capsys.readouterr().err


def test_unknown_verb_exits_2():
    with pytest.raises(SystemExit) as error:
        main(["fly"])
    assert error.value.code == 2


def test_scan_writes_npz_and_preview(tmp_path, capsys):
    import numpy as np

    out = tmp_path / "scan.npz"
    code = main(
        [
            "scan",
            "--world",
            str(WORLDS / "obstacle_course.yaml"),
            "--pose",
            "18,0,90",
            "--columns",
            "512",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    scan = np.load(out)
    points = scan["points"]
    assert set(("x", "y", "z", "range", "ring", "column", "t", "intensity", "label")) <= set(
        points.dtype.names
    )
    assert points["ring"].max() == 127 and points["column"].max() == 511
    assert np.all(points["range"] >= 0.8)
    assert scan["sensor_position"][2] == pytest.approx(0.70, abs=0.02)
    assert (tmp_path / "scan.png").stat().st_size > 10_000
    assert "points" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--pose", "180,0,0"], "--pose: expected a point inside the world"),
        (["--pose", "1,2"], "--pose: expected 3 comma-separated numbers"),
        (["--pose", "0,0,0", "--columns", "1000"], "--columns: expected 512, 1024 or 2048"),
    ],
)
def test_scan_bad_input_exits_2(tmp_path, capsys, arguments, message):
    out = tmp_path / "scan.npz"
    code = main(["scan", "--world", str(WORLDS / "open_field.yaml"), "--out", str(out), *arguments])
    assert code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_sigint_ends_the_run_cleanly(tmp_path):
    import signal
    import time

    out = tmp_path / "interrupted"
    process = subprocess.Popen(
        [sys.executable, "-m", "husky_sim.cli", "run", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 120
    while not (out / "run.rrd").exists() and time.time() < deadline:
        time.sleep(0.2)  # the recording opens once the world is built and the run starts
    time.sleep(2.0)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["reason"] == "interrupted" and metrics["success"] is False
    assert 0.0 < metrics["sim_time_s"] < 40.0
    assert len((out / "trajectory.csv").read_text().splitlines()) > 2
    rerun = Path(sys.executable).parent / "rerun"
    if rerun.exists():  # the recording was flushed and is readable
        verify = subprocess.run(
            [str(rerun), "rrd", "verify", str(out / "run.rrd")],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert verify.returncode == 0, verify.stderr
