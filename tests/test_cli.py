"""The CLI end to end in a temporary folder: outputs, exit codes, determinism, bad input."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from husky_sim.cli import main
from husky_sim.resources import resolve_scenario
from husky_sim.scenario import load_scenario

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


def test_view_without_a_display_is_an_invalid_environment(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", "open_field"]) == 2  # a built-in world by name
    error = capsys.readouterr().err.strip()
    assert "DISPLAY" in error and "\n" not in error and "Traceback" not in error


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


def test_scan_with_another_lidar_and_mount(tmp_path):
    import numpy as np

    out = tmp_path / "vlp.npz"
    arguments = ["--pose", "18,0,90", "--lidar", "VLP-16", "--mount-height", "1.5"]
    world = str(WORLDS / "obstacle_course.yaml")
    code = main(["scan", "--world", world, "--out", str(out), *arguments])
    assert code == 0
    scan = np.load(out)
    assert scan["beams"] == 16 and scan["columns"] == 1800  # the VLP-16 at 10 Hz, 0.2 deg
    assert scan["points"]["ring"].max() <= 15
    assert scan["sensor_position"][2] == pytest.approx(1.5, abs=0.02)


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--pose", "180,0,0"], "--pose: expected a point inside the world"),
        (["--pose", "1,2"], "--pose: expected 3 comma-separated numbers"),
        (["--pose", "0,0,0", "--mount-height", "4"], "--mount-height: expected 0.2 to 3 m"),
        (["--pose", "0,0,0", "--mount-height", "nan"], "--mount-height"),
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
        # A test run started in the background inherits SIGINT ignored; a user's shell does not.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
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
    # Stopped early: well before the scenario's end (how far it got depends on the host's speed).
    assert (
        0.0
        < metrics["sim_time_s"]
        < 0.5 * load_scenario(resolve_scenario("obstacle_navigation")).duration
    )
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


HEAVY_MODULES = ("torch", "open3d", "numba", "scipy", "matplotlib")


@pytest.mark.parametrize(
    "code",
    [
        "import husky_sim.cli; husky_sim.cli.build_parser()",
        "import husky_sim.scenario",
        "from husky_sim.scenario import load_scenario",
    ],
)
def test_parser_and_config_loading_import_nothing_heavy(code):
    """--help and config errors answer at once: building the parser and loading a scenario
    import none of the heavy libraries (each verb imports what it runs)."""
    loaded = f"sorted(name for name in {HEAVY_MODULES!r} if name in sys.modules)"
    probe = f"{code}\nimport sys\nprint({loaded})"
    result = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"


def test_version(capsys):
    from husky_sim import __version__

    with pytest.raises(SystemExit) as error:
        main(["--version"])
    assert error.value.code == 0
    assert capsys.readouterr().out.strip() == f"husky-sim {__version__}"


@pytest.mark.parametrize(
    ("verb", "listed"),
    [
        ("classify", "{cnn,geometric,ground_truth}"),
        ("train", "{occupancy,occupancy_height,occupancy_offsets}"),
        ("train", "{bce,focal}"),
        ("scan", "{512,1024,2048}"),
        ("dataset", "{512,1024,2048}"),
        ("experiment", "{controllers,route,campus,obstacles,courses,sensors}"),
    ],
)
def test_help_lists_fixed_value_sets(capsys, verb, listed):
    with pytest.raises(SystemExit) as error:
        main([verb, "--help"])
    assert error.value.code == 0
    assert listed in capsys.readouterr().out.replace(" ", "").replace("\n", "")


def test_value_sets_stated_for_the_parser_match_their_owners():
    """The parser states fixed value sets itself (to import nothing heavy); they must agree."""
    from husky_sim import cli
    from husky_sim.cli import perception as commands
    from husky_sim.cli.plan import DEFAULT_MAX_SNAP_M
    from husky_sim.experiments.obstacles import MODES
    from husky_sim.perception import training, traversability, voxels
    from husky_sim.planning.roadgraph import RoadGraphConfig
    from husky_sim.sensors.lidar_models import MODEL_NAMES

    assert commands.BACKENDS == traversability.BACKENDS
    assert commands.FEATURES == tuple(voxels.FEATURE_CHOICES)
    assert commands.LOSSES == training.LOSSES
    assert cli.OBSTACLE_MODES == MODES
    assert cli.LIDAR_MODELS == MODEL_NAMES
    assert DEFAULT_MAX_SNAP_M == RoadGraphConfig().max_snap_distance_m


def test_bad_columns_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as error:
        main(["scan", "--world", "open_field", "--pose", "0,0,0", "--columns", "1000"])
    assert error.value.code == 2
    assert "--columns" in capsys.readouterr().err


@pytest.mark.parametrize("seed", ["abc", "-1"])
def test_bad_seed_is_a_usage_error(capsys, seed):
    with pytest.raises(SystemExit) as error:
        main(["run", "open_field", "--seed", seed])
    assert error.value.code == 2
    error_text = capsys.readouterr().err
    assert "--seed" in error_text and seed in error_text


def test_worlds_lists_the_builtins(capsys):
    assert main(["worlds"]) == 0
    out = capsys.readouterr().out
    for name in ("obstacle_course", "rough_terrain", "campus", "obstacle_navigation"):
        assert name in out
    assert str(WORLDS / "obstacle_course.yaml") in out
    assert "70 x 70 m" in out  # the world's size, read from its YAML


def test_run_by_name_is_quiet_off_a_terminal(tmp_path, capsys, monkeypatch):
    """A built-in scenario by name; with stderr not a terminal, no progress bar is drawn."""
    out = tmp_path / "named"
    monkeypatch.chdir(tmp_path)  # names resolve from anywhere
    assert main(["run", "open_field", "--duration", "2", "--no-record", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert json.loads((out / "metrics.json").read_text())["scenario"] == "open_field"
    assert "\r" not in captured.err and "it/s" not in captured.err and "%|" not in captured.err
    assert "\r" not in captured.out


def test_progress_bar_is_silent_off_a_terminal(capsys):
    from husky_sim.progress import progress_bar, progress_print, progress_wanted

    assert not progress_wanted()
    assert list(progress_bar(range(3), desc="work")) == [0, 1, 2]
    bar = progress_bar(total=2, desc="figures")
    bar.update()
    bar.set_postfix(loss="0.1")
    bar.close()
    progress_print("epoch 1/1")
    captured = capsys.readouterr()
    assert captured.err == "" and captured.out == "epoch 1/1\n"


@pytest.mark.parametrize(
    ("arguments", "value"),
    [
        (["run", "no_such_scenario"], "no_such_scenario"),
        (["drive", "--world", "no_such_world", "--v", "1", "--duration", "1"], "no_such_world"),
        (["scan", "--world", "atlantis", "--pose", "0,0,0"], "atlantis"),
        (["experiment", "obstacles", "--scenario", "nowhere"], "nowhere"),
        (["goto", "--world", "mars", "--to", "Altet"], "mars"),
    ],
)
def test_unknown_name_exits_2_with_one_line(tmp_path, monkeypatch, capsys, arguments, value):
    monkeypatch.chdir(tmp_path)
    assert main(arguments) == 2
    error = capsys.readouterr().err.strip()
    assert value in error and "built-in" in error
    assert "\n" not in error and "Traceback" not in error
