"""Experiment `controllers`: thesis Table 5.4 regenerated (PD vs Lyapunov, plus RPP).

Three waypoint paths (thesis 5.2.3) x three controllers x modes:
- `kinematic`: the Simulink conditions, a unicycle at 10 Hz with exact pose, reach radius 0.10 m,
  band v in [0.1, 0.3] m/s, w in [-0.35, 0.35] rad/s;
- `physics`: the MuJoCo Husky with GNSS and a heading estimator, through a `PhysicsRunner` the
  caller supplies (this module imports no simulator).

The thesis gives no path dimensions, only shapes and behaviour, so the geometry is chosen to
reproduce that behaviour (see each path function): on the ellipse the robot crawls round the
arcs at the speed floor and reaches full speed on the straights; on the sinusoid it keeps
re-aiming; on the 90-degree turns the waypoints are 3 m apart, far enough that the distance
error saturates v on arrival at a corner, which is what makes PD swing wide (~1 m) and then
weave from waypoint to waypoint along the next leg, while Lyapunov slows down to turn.
Regulated Pure Pursuit follows the whole polyline and may cut corners, so for it a waypoint
also counts as reached once passed.

Outputs in out_dir: table.md, table.csv, metrics.json, and per mode and path three PNGs.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Protocol

import numpy as np

from husky_sim.control.controllers import ControllerConfig, make_controller
from husky_sim.control.kinematic import TrackingRun, run_kinematic_tracking
from husky_sim.control.tracking import cross_track_errors
from husky_sim.errors import InputError
from husky_sim.progress import progress_bar
from husky_sim.recording.control_plots import plot_commands, plot_cross_track, plot_trajectories
from husky_sim.types import Pose2D

PATH_NAMES = ("elliptical", "sinusoidal", "right_angle_turns")
CONTROLLER_NAMES = ("pd", "lyapunov", "pure_pursuit")
MODES = ("kinematic", "physics")
REACH_PRECISION = 0.10  # m, thesis 5.2.3
THESIS_XTE_MEAN = {  # m, thesis Table 5.4 (kinematic Simulink model)
    "pd": {"elliptical": 0.0143, "sinusoidal": 0.0236, "right_angle_turns": 0.3496},
    "lyapunov": {"elliptical": 0.0104, "sinusoidal": 0.0125, "right_angle_turns": 0.1230},
}


class PhysicsRunner(Protocol):
    """Drives the simulated Husky through a path and returns its per-tick log.

    path_waypoints: (N, 2) local ENU metres; row 0 is the start (the robot is placed there,
    facing row 1), rows 1..N-1 are the targets, in order. controller_config: the controller to
    use (for pure_pursuit, the whole array is its path). A target is reached within
    `reach_precision` (m), or also once passed when `advance_when_passed`; the run stops at the
    last target or after `time_limit` s of simulated time.

    Returns arrays of one row per control tick: `t` (s), `x`, `y` (m, ground truth), `yaw`
    (rad, ground truth), `v` (m/s), `w` (rad/s) as commanded, `target_index` (the row of
    path_waypoints targeted at that tick: 1 at the start); and `completed` (bool: the last
    target was reached). Other keys are ignored. The cross-track error is recomputed here from
    x, y and target_index, exactly as in kinematic mode.
    """

    def __call__(
        self,
        path_waypoints: np.ndarray,
        controller_config: ControllerConfig,
        *,
        reach_precision: float,
        advance_when_passed: bool,
        time_limit: float,
    ) -> Mapping[str, np.ndarray]: ...


def elliptical_path(
    straight: float = 10.0, radius: float = 5.0, spacing: float = 0.75
) -> np.ndarray:
    """Two parallel straights joined by two half circles (a 20 x 10 m stadium), closed.

    Waypoints every `spacing` m on the arcs and only at the ends of the straights, so a
    controller runs the straights at full speed and the arcs at the speed floor.
    """
    steps = max(2, math.ceil(math.pi * radius / spacing))
    arc = np.linspace(-0.5 * math.pi, 0.5 * math.pi, steps + 1)[1:]
    right = np.column_stack([straight + radius * np.cos(arc), radius + radius * np.sin(arc)])
    left = np.column_stack([-radius * np.cos(arc), radius - radius * np.sin(arc)])
    return np.vstack([[0.0, 0.0], [straight, 0.0], right, [0.0, 2 * radius], left])


def sinusoidal_path(
    amplitude: float = 2.0, wavelength: float = 20.0, periods: int = 2, spacing: float = 1.0
) -> np.ndarray:
    """y = amplitude sin(2 pi x / wavelength) over `periods` periods, a waypoint every `spacing` m
    in x; the heading swings +-32 degrees, so the robot re-aims at every waypoint."""
    length = wavelength * periods
    x = np.linspace(0.0, length, round(length / spacing) + 1)
    return np.column_stack([x, amplitude * np.sin(2.0 * math.pi * x / wavelength)])


def right_angle_path(leg: float = 12.0, turns: int = 6, spacing: float = 3.0) -> np.ndarray:
    """A square-wave street path: legs of `leg` m joined by alternately left and right 90-degree
    turns, a waypoint every `spacing` m (so each corner is approached from 3 m out)."""
    directions = ((1.0, 0.0), (0.0, 1.0), (1.0, 0.0), (0.0, -1.0))
    corners = [np.zeros(2)]
    for index in range(turns + 1):
        corners.append(corners[-1] + leg * np.asarray(directions[index % 4]))
    points = [corners[0]]
    steps = max(1, math.ceil(leg / spacing - 1e-9))
    for start, end in zip(corners[:-1], corners[1:], strict=True):
        points.extend(start + (end - start) * k / steps for k in range(1, steps + 1))
    return np.asarray(points)


def experiment_paths() -> dict[str, np.ndarray]:
    """The three paths of Table 5.4, keyed by PATH_NAMES."""
    return {
        "elliptical": elliptical_path(),
        "sinusoidal": sinusoidal_path(),
        "right_angle_turns": right_angle_path(),
    }


def time_limit_for(path: np.ndarray, config: ControllerConfig) -> float:
    """Simulated-time budget (s): 1.5 x the path length at the speed floor."""
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    return 1.5 * length / config.limits.v_min


def start_pose(path: np.ndarray) -> Pose2D:
    """At row 0, facing row 1."""
    return Pose2D(
        float(path[0, 0]),
        float(path[0, 1]),
        math.atan2(path[1, 1] - path[0, 1], path[1, 0] - path[0, 0]),
    )


def run_kinematic(path: np.ndarray, config: ControllerConfig) -> TrackingRun:
    """One kinematic run; target_index is re-based to rows of `path` (1 = first target)."""
    run = run_kinematic_tracking(
        path[1:],
        start_pose(path),
        make_controller(config, path=path),
        precision=REACH_PRECISION,
        control_period=config.control_period,
        time_limit=time_limit_for(path, config),
        advance_when_passed=config.type == "pure_pursuit",
    )
    return replace(run, target_index=run.target_index + 1)


def run_physics(path: np.ndarray, config: ControllerConfig, runner: PhysicsRunner) -> TrackingRun:
    """One physics run through `runner`, its log checked and scored like a kinematic one."""
    log = runner(
        path,
        config,
        reach_precision=REACH_PRECISION,
        advance_when_passed=config.type == "pure_pursuit",
        time_limit=time_limit_for(path, config),
    )
    required = ("t", "x", "y", "yaw", "v", "w", "target_index", "completed")
    missing = [key for key in required if key not in log]
    if missing:
        raise InputError(f"physics runner: log lacks {', '.join(missing)}")
    arrays = {key: np.asarray(log[key], dtype=float) for key in required[:6]}
    targets = np.asarray(log["target_index"], dtype=int)
    if len(targets) == 0 or any(len(array) != len(targets) for array in arrays.values()):
        raise InputError("physics runner: log arrays must be non-empty and of equal length")
    completed = bool(log["completed"])
    return TrackingRun(
        **arrays,
        cross_track_error=cross_track_errors(arrays["x"], arrays["y"], targets, path),
        target_index=targets,
        completed=completed,
        waypoints_reached=(len(path) - 1) if completed else max(int(targets[-1]) - 1, 0),
    )


def _row(mode: str, path_name: str, controller: str, run: TrackingRun, path: np.ndarray) -> dict:
    thesis = THESIS_XTE_MEAN.get(controller, {}).get(path_name)
    return {
        "mode": mode,
        "path": path_name,
        "controller": controller,
        "xte_mean_m": round(run.xte_mean, 5),
        "xte_max_m": round(run.xte_max, 4),
        "thesis_xte_mean_m": thesis,
        "ratio_to_thesis": round(run.xte_mean / thesis, 3) if thesis else None,
        "completed": run.completed,
        "duration_s": round(float(run.t[-1]) if len(run.t) else 0.0, 1),
        "waypoints_total": len(path) - 1,
        "waypoints_reached": run.waypoints_reached,
        "v_range_mps": [round(float(run.v.min()), 4), round(float(run.v.max()), 4)],
        "w_range_radps": [round(float(run.w.min()), 4), round(float(run.w.max()), 4)],
    }


def write_tables(rows: list[dict], out_dir: Path) -> None:
    """table.csv (one row per run) and table.md (path x controller, modes side by side)."""
    columns = [key for key in rows[0] if key not in ("v_range_mps", "w_range_radps")]
    with (out_dir / "table.csv").open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    modes = list(dict.fromkeys(row["mode"] for row in rows))
    header = ["path", "controller"]
    for mode in modes:
        header += [f"{mode} XTE mean (m)", f"{mode} XTE max (m)"]
    header.append("thesis Table 5.4 mean (m)")
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    by_key = {(row["mode"], row["path"], row["controller"]): row for row in rows}
    for path_name in PATH_NAMES:
        for controller in CONTROLLER_NAMES:
            cells = [path_name, controller]
            for mode in modes:
                row = by_key.get((mode, path_name, controller))
                flag = "" if row is None or row["completed"] else " (unfinished)"
                cells += (
                    ["-", "-"]
                    if row is None
                    else [f"{row['xte_mean_m']:.4f}{flag}", f"{row['xte_max_m']:.3f}"]
                )
            thesis = THESIS_XTE_MEAN.get(controller, {}).get(path_name)
            cells.append(f"{thesis:.4f}" if thesis else "-")
            lines.append("| " + " | ".join(cells) + " |")
    (out_dir / "table.md").write_text("\n".join(lines) + "\n", encoding="utf-8")


def run_controllers_experiment(
    out_dir: Path,
    modes: tuple[str, ...] = ("kinematic",),
    physics_runner: PhysicsRunner | None = None,
    plots: bool = True,
) -> dict:
    """Run every path x controller x mode; write tables, figures and metrics.json; return them.

    The returned dict (also metrics.json) has `rows` (one per run, as in table.csv) and
    `checks`: per mode, whether Lyapunov beats PD on every path, PD's largest XTE on the
    90-degree turns, and the kinematic means' ratios to Table 5.4.
    """
    for mode in modes:
        if mode not in MODES:
            raise InputError(f"controllers experiment: mode: expected one of {MODES}, got {mode!r}")
    if "physics" in modes and physics_runner is None:
        raise InputError("controllers experiment: mode 'physics' needs a physics runner, got none")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = experiment_paths()
    base = ControllerConfig()
    rows: list[dict] = []
    checks: dict[str, dict] = {}
    total = len(modes) * len(paths) * len(CONTROLLER_NAMES)
    bar = progress_bar(total=total, desc="controllers", unit="run")
    for mode in modes:
        results: dict[str, dict[str, TrackingRun]] = {}
        for path_name, path in paths.items():
            results[path_name] = {}
            for controller in CONTROLLER_NAMES:
                config = replace(base, type=controller)
                if mode == "kinematic":
                    run = run_kinematic(path, config)
                else:
                    run = run_physics(path, config, physics_runner)
                results[path_name][controller] = run
                rows.append(_row(mode, path_name, controller, run, path))
                bar.update()
            if plots:
                _plot(out_dir, mode, path_name, path, results[path_name], base)
        checks[mode] = _checks(results)
    bar.close()
    metrics = {"experiment": "controllers", "reach_precision_m": REACH_PRECISION, "rows": rows}
    metrics["checks"] = checks
    write_tables(rows, out_dir)
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    return metrics


def _checks(results: dict[str, dict[str, TrackingRun]]) -> dict:
    lyapunov_wins = {
        path: runs["lyapunov"].xte_mean < runs["pd"].xte_mean for path, runs in results.items()
    }
    ratios = {
        controller: {
            path: round(results[path][controller].xte_mean / THESIS_XTE_MEAN[controller][path], 3)
            for path in results
        }
        for controller in ("pd", "lyapunov")
    }
    return {
        "lyapunov_beats_pd": lyapunov_wins,
        "lyapunov_beats_pd_everywhere": all(lyapunov_wins.values()),
        "pd_right_angle_xte_max_m": round(results["right_angle_turns"]["pd"].xte_max, 4),
        "ratio_to_thesis": ratios,
        "all_completed": all(run.completed for runs in results.values() for run in runs.values()),
    }


def _plot(
    out_dir: Path,
    mode: str,
    path_name: str,
    path: np.ndarray,
    runs: dict[str, TrackingRun],
    config: ControllerConfig,
) -> None:
    title = f"{path_name.replace('_', ' ')} ({mode})"
    plot_trajectories(path, runs, title, out_dir / f"trajectory_{mode}_{path_name}.png")
    plot_commands(runs, config.limits, title, out_dir / f"commands_{mode}_{path_name}.png")
    plot_cross_track(runs, title, out_dir / f"xte_{mode}_{path_name}.png")
