"""Figures for the `controllers` experiment: trajectory vs path, v and w with the band, XTE.

Each function takes runs keyed by a label (e.g. the controller name); a run is anything with
1-D arrays `t` (s), `x`, `y` (m, local ENU), `v` (m/s), `w` (rad/s) and `cross_track_error` (m),
such as `husky_sim.control.kinematic.TrackingRun`. Figures are drawn on matplotlib's Agg canvas
directly (no pyplot, no global backend switch) and written as PNG.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Protocol

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from husky_sim.control.controllers import SaturationLimits

COLORS = {"pd": "tab:blue", "lyapunov": "tab:orange", "pure_pursuit": "tab:green"}


class PlottedRun(Protocol):
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    v: np.ndarray
    w: np.ndarray
    cross_track_error: np.ndarray


def _save(figure: Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(figure)
    figure.savefig(path, dpi=110)
    return path


def _color(label: str) -> str | None:
    return COLORS.get(label)


def plot_trajectories(
    path_waypoints: np.ndarray, runs: Mapping[str, PlottedRun], title: str, out_path: Path
) -> Path:
    """Top view: the waypoint polyline and each run's driven trajectory (m, equal axes)."""
    figure = Figure(figsize=(8.0, 6.0), layout="constrained")
    axes = figure.add_subplot()
    axes.plot(path_waypoints[:, 0], path_waypoints[:, 1], "k.-", lw=0.8, ms=3, label="waypoints")
    for label, run in runs.items():
        axes.plot(run.x, run.y, lw=1.3, color=_color(label), label=label)
    axes.set_aspect("equal", adjustable="datalim")
    axes.set_xlabel("x east (m)")
    axes.set_ylabel("y north (m)")
    axes.set_title(title)
    axes.grid(True, alpha=0.3)
    axes.legend(loc="best", fontsize="small")
    return _save(figure, out_path)


def plot_commands(
    runs: Mapping[str, PlottedRun], limits: SaturationLimits, title: str, out_path: Path
) -> Path:
    """Commanded v (m/s) and w (rad/s) over time, with the saturation band shaded."""
    figure = Figure(figsize=(9.0, 6.0), layout="constrained")
    linear, angular = figure.subplots(2, 1, sharex=True)
    for axes, band, name, unit in (
        (linear, (limits.v_min, limits.v_max), "v", "m/s"),
        (angular, (limits.w_min, limits.w_max), "w", "rad/s"),
    ):
        axes.axhspan(band[0], band[1], color="0.9", label="saturation band")
        for bound in band:
            axes.axhline(bound, color="0.5", lw=0.8, ls="--")
        axes.set_ylabel(f"{name} ({unit})")
        axes.grid(True, alpha=0.3)
    for label, run in runs.items():
        linear.plot(run.t, run.v, lw=1.0, color=_color(label), label=label)
        angular.plot(run.t, run.w, lw=1.0, color=_color(label), label=label)
    linear.set_title(title)
    linear.legend(loc="upper right", fontsize="small")
    angular.set_xlabel("time (s)")
    return _save(figure, out_path)


def plot_cross_track(runs: Mapping[str, PlottedRun], title: str, out_path: Path) -> Path:
    """Cross-track error (m) over time, with each run's mean as a dashed line."""
    figure = Figure(figsize=(9.0, 4.0), layout="constrained")
    axes = figure.add_subplot()
    for label, run in runs.items():
        mean = float(np.mean(run.cross_track_error)) if len(run.cross_track_error) else 0.0
        color = _color(label)
        axes.plot(run.t, run.cross_track_error, lw=1.0, color=color, label=f"{label}")
        axes.axhline(mean, lw=0.8, ls="--", color=color or "k", label=f"{label} mean {mean:.4f} m")
    axes.set_xlabel("time (s)")
    axes.set_ylabel("cross-track error (m)")
    axes.set_title(title)
    axes.grid(True, alpha=0.3)
    axes.legend(loc="upper right", fontsize="small")
    return _save(figure, out_path)
