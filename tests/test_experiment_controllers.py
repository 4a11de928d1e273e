"""The `controllers` experiment: Table 5.4 ordering in kinematic mode, outputs, physics hook."""

from __future__ import annotations

import csv
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from husky_sim.control.controllers import ControllerConfig, LyapunovGains, make_controller
from husky_sim.control.kinematic import TrackingRun, run_kinematic_tracking
from husky_sim.errors import InputError
from husky_sim.experiments import controllers as experiment
from husky_sim.experiments.controllers import (
    PATH_NAMES,
    THESIS_XTE_MEAN,
    run_controllers_experiment,
    run_kinematic,
)


@pytest.fixture(scope="module")
def kinematic_runs() -> dict[str, dict[str, TrackingRun]]:
    paths = experiment.experiment_paths()
    return {
        path_name: {
            name: run_kinematic(path, ControllerConfig(type=name))
            for name in ("pd", "lyapunov", "pure_pursuit")
        }
        for path_name, path in paths.items()
    }


def test_lyapunov_beats_pd_on_every_path(kinematic_runs) -> None:
    for path_name in PATH_NAMES:
        runs = kinematic_runs[path_name]
        assert runs["lyapunov"].completed and runs["pd"].completed, path_name
        assert runs["lyapunov"].xte_mean < runs["pd"].xte_mean, path_name


def test_magnitudes_are_within_a_factor_two_of_table_5_4(kinematic_runs) -> None:
    for controller, by_path in THESIS_XTE_MEAN.items():
        for path_name, thesis in by_path.items():
            measured = kinematic_runs[path_name][controller].xte_mean
            assert 0.5 * thesis <= measured <= 2.0 * thesis, (controller, path_name, measured)


def test_pd_strays_about_a_metre_at_the_right_angle_turns(kinematic_runs) -> None:
    turns = kinematic_runs["right_angle_turns"]
    assert 0.8 <= turns["pd"].xte_max <= 1.6
    assert turns["lyapunov"].xte_max < 0.7 * turns["pd"].xte_max


def test_commands_stay_in_the_band_and_pure_pursuit_finishes(kinematic_runs) -> None:
    for runs in kinematic_runs.values():
        for run in runs.values():
            assert run.v.min() >= 0.1 - 1e-12 and run.v.max() <= 0.3 + 1e-12
            assert np.abs(run.w).max() <= 0.35 + 1e-12
        assert runs["pure_pursuit"].completed


def test_the_ordering_check_fails_for_a_mistuned_lyapunov(kinematic_runs) -> None:
    """The comparison is not vacuous: with kpsi cut to 0.05 the Lyapunov law loses to PD."""
    weak = replace(ControllerConfig(type="lyapunov"), lyapunov=LyapunovGains(kd=0.175, kpsi=0.05))
    for path_name, path in experiment.experiment_paths().items():
        assert run_kinematic(path, weak).xte_mean > kinematic_runs[path_name]["pd"].xte_mean


def _short_paths() -> dict[str, np.ndarray]:
    return {
        "elliptical": experiment.elliptical_path(straight=2.0, radius=1.0),
        "sinusoidal": experiment.sinusoidal_path(amplitude=1.0, wavelength=10.0, periods=1),
        "right_angle_turns": experiment.right_angle_path(leg=6.0, turns=2),
    }


def _kinematic_physics_runner(
    path_waypoints: np.ndarray,
    controller_config: ControllerConfig,
    *,
    reach_precision: float,
    advance_when_passed: bool,
    time_limit: float,
) -> dict[str, np.ndarray]:
    """A stand-in for the MuJoCo runner that honours the PhysicsRunner contract."""
    run = run_kinematic_tracking(
        path_waypoints[1:],
        experiment.start_pose(path_waypoints),
        make_controller(controller_config, path=path_waypoints),
        precision=reach_precision,
        time_limit=time_limit,
        advance_when_passed=advance_when_passed,
    )
    log = {name: getattr(run, name) for name in ("t", "x", "y", "yaw", "v", "w")}
    return log | {"target_index": run.target_index + 1, "completed": run.completed}


def test_experiment_writes_tables_figures_and_metrics(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setattr(experiment, "experiment_paths", _short_paths)
    metrics = run_controllers_experiment(tmp_path, modes=("kinematic",))
    for name in ("table.md", "table.csv", "metrics.json"):
        assert (tmp_path / name).is_file()
    for path_name in PATH_NAMES:
        for kind in ("trajectory", "commands", "xte"):
            figure = tmp_path / f"{kind}_kinematic_{path_name}.png"
            assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = (tmp_path / "table.md").read_text(encoding="utf-8")
    assert "| right_angle_turns | pd |" in table and "0.3496" in table
    saved = json.loads((tmp_path / "metrics.json").read_text(encoding="utf-8"))
    assert saved["checks"] == metrics["checks"]
    assert len(saved["rows"]) == 9


def test_physics_mode_through_the_runner_is_scored_like_kinematic(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(experiment, "experiment_paths", _short_paths)
    run_controllers_experiment(
        tmp_path,
        modes=("kinematic", "physics"),
        physics_runner=_kinematic_physics_runner,
        plots=False,
    )
    with (tmp_path / "table.csv").open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 2 * 3 * 3
    by_key = {(row["mode"], row["path"], row["controller"]): row for row in rows}
    for path_name in PATH_NAMES:
        for controller in ("pd", "lyapunov", "pure_pursuit"):
            kinematic = by_key[("kinematic", path_name, controller)]
            physics = by_key[("physics", path_name, controller)]
            for column in ("xte_mean_m", "xte_max_m", "waypoints_reached", "completed"):
                assert physics[column] == kinematic[column], (path_name, controller, column)
    assert "physics XTE mean (m)" in (tmp_path / "table.md").read_text(encoding="utf-8")


def test_physics_mode_needs_a_runner_and_a_complete_log(tmp_path: Path, monkeypatch) -> None:
    with pytest.raises(InputError, match="needs a physics runner"):
        run_controllers_experiment(tmp_path, modes=("physics",))
    with pytest.raises(InputError, match="mode: expected one of"):
        run_controllers_experiment(tmp_path, modes=("gazebo",))
    monkeypatch.setattr(experiment, "experiment_paths", _short_paths)
    with pytest.raises(InputError, match="physics runner: log lacks yaw, target_index, completed"):
        run_controllers_experiment(
            tmp_path,
            modes=("physics",),
            physics_runner=lambda path, config, **_: {
                "t": [0.0],
                "x": [0.0],
                "y": [0.0],
                "v": [0.1],
                "w": [0.0],
            },
            plots=False,
        )
