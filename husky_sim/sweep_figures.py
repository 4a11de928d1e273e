"""A sweep's figures (husky_sim.sweep_report): success rate and loop time per cell, and every
driven path of a cell over its world. matplotlib's object API on an Agg canvas (no pyplot).
Positions in the world frame (ENU metres)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

if TYPE_CHECKING:
    from husky_sim.sweep import SweepPlan, SweepRun


def write_figures(
    out_dir: Path,
    plan: SweepPlan,
    runs: Sequence[SweepRun],
    records: Sequence[dict[str, Any]],
    cells: Sequence[dict[str, Any]],
) -> None:
    """success_rate.png, loop_time.png and paths/<cell>.png in out_dir."""
    from husky_sim.sweep import cell_label

    if not any(cell["complete"] for cell in cells):
        return
    success_rate_figure(out_dir / "success_rate.png", cells)
    times = [
        [r["metrics"]["sim_time_s"] for r in _cell_records(cell, runs, records)]
        for cell in plan.cells
    ]
    successes = [
        [bool(r["metrics"]["success"]) for r in _cell_records(cell, runs, records)]
        for cell in plan.cells
    ]
    labels = [cell_label(cell) for cell in plan.cells]
    loop_time_figure(out_dir / "loop_time.png", labels, times, successes)
    for cell, label in zip(plan.cells, labels, strict=True):
        folders = [
            out_dir / r["folder"] for r in _cell_records(cell, runs, records) if r.get("folder")
        ]
        tracks = [track for track in (read_track(folder) for folder in folders) if track.size]
        name = "all" if not cell else runs_folder_name(runs, cell)
        paths_figure(out_dir / "paths" / f"{name}.png", plan.configs[label], tracks, label)


def _cell_records(cell, runs, records) -> list[dict[str, Any]]:
    return [
        record
        for run, record in zip(runs, records, strict=True)
        if run.cell == cell and record.get("status") == "complete" and "metrics" in record
    ]


def runs_folder_name(runs: Sequence[SweepRun], cell) -> str:
    """The cell's folder name (the first path part of its runs' default folders)."""
    return next(run.folder.split("/")[0] for run in runs if run.cell == cell)


def read_track(folder: Path) -> np.ndarray:
    """(N, 2) x, y (m) of a run's trajectory.csv (empty if absent)."""
    path = folder / "trajectory.csv"
    if not path.is_file():
        return np.zeros((0, 2))
    header = path.open(encoding="utf-8").readline().strip().split(",")
    columns = (header.index("x"), header.index("y"))
    track = np.loadtxt(path, delimiter=",", skiprows=1, usecols=columns, ndmin=2)
    return track.reshape(-1, 2)


def _figure(size: tuple[float, float]) -> tuple[Figure, Any]:
    figure = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(figure)
    return figure, figure.add_subplot()


def success_rate_figure(out_path: Path, cells: Sequence[dict[str, Any]]) -> None:
    """Success rate per cell (%) with its 95 % Wilson interval."""
    figure, axes = _figure((7.0, 1.2 + 0.5 * len(cells)))
    positions = np.arange(len(cells))
    rates = np.array([100 * (cell["success_rate"] or 0.0) for cell in cells])
    low = np.array([100 * cell["success_interval_95"][0] for cell in cells])
    high = np.array([100 * cell["success_interval_95"][1] for cell in cells])
    axes.barh(positions, rates, color="tab:green", alpha=0.6)
    axes.errorbar(
        rates, positions, xerr=[rates - low, high - rates], fmt="none", ecolor="k", capsize=4
    )
    for position, cell in zip(positions, cells, strict=True):
        axes.text(101, position, f"{cell['successes']}/{cell['complete']}", va="center", fontsize=8)
    axes.set_yticks(positions, [cell["cell"] for cell in cells], fontsize=8)
    axes.set_xlim(0, 112)
    axes.set_xlabel("success rate (%), 95 % Wilson interval")
    axes.invert_yaxis()
    out_path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out_path, dpi=110)


def loop_time_figure(
    out_path: Path, labels: Sequence[str], times: Sequence[Sequence[float]], successes
) -> None:
    """Box plots of each cell's loop time (sim_time_s), every run a dot (red: failed)."""
    figure, axes = _figure((7.0, 1.2 + 0.6 * len(labels)))
    kept = [index for index, values in enumerate(times) if values]
    data = [times[index] for index in kept]
    try:  # matplotlib >= 3.10 names the orientation; older ones take vert
        axes.boxplot(data, positions=kept, orientation="horizontal", widths=0.5, showfliers=False)
    except TypeError:
        axes.boxplot(data, positions=kept, vert=False, widths=0.5, showfliers=False)
    rng = np.random.default_rng(0)  # the dots' vertical spread only
    for index in kept:
        spread = index + rng.uniform(-0.15, 0.15, len(times[index]))
        colours = ["tab:blue" if ok else "tab:red" for ok in successes[index]]
        axes.scatter(times[index], spread, s=12, c=colours, zorder=3)
    axes.set_yticks(range(len(labels)), labels, fontsize=8)
    axes.set_ylim(len(labels) - 0.5, -0.5)
    axes.set_xlabel("loop time: simulated s to the end of the run (red: failed)")
    out_path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out_path, dpi=110)


def paths_figure(out_path: Path, config: Any, tracks: Sequence[np.ndarray], label: str) -> None:
    """Every driven path of a cell over the configured world's obstacles and route."""
    figure, axes = _figure((7.0, 7.0))
    try:
        from husky_sim.sim.world import build_world

        draw_obstacles(axes, build_world(config.world).obstacles)
    except Exception:  # a world that cannot be rebuilt here: the paths alone
        pass
    route = getattr(getattr(config.mission, "route", None), "waypoints_xy", ())
    if len(route):
        points = np.vstack([(config.start.x, config.start.y), np.asarray(route)])
        axes.plot(points[:, 0], points[:, 1], "k--", lw=0.8, label="route")
        axes.plot(points[1:, 0], points[1:, 1], "ko", ms=4)
    for index, track in enumerate(tracks):
        axes.plot(
            track[:, 0], track[:, 1], lw=0.9, alpha=0.7, label="driven" if not index else None
        )
    half_x, half_y = config.world.half_extent
    axes.set_xlim(-half_x, half_x)
    axes.set_ylim(-half_y, half_y)
    axes.set_aspect("equal")
    axes.set_xlabel("x east (m)")
    axes.set_ylabel("y north (m)")
    axes.set_title(f"{label}: {len(tracks)} driven paths", fontsize=9)
    if tracks or len(route):
        axes.legend(loc="upper right", fontsize=8)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out_path, dpi=110)


def draw_obstacles(axes: Any, obstacles: Sequence[Any]) -> None:
    """Placed obstacles (husky_sim.sim.world.PlacedObstacle) as patches: a tree as its crown
    (faint, the robot passes under it) and its trunk; anything else as its rotated footprint."""
    from matplotlib.patches import Circle, Rectangle
    from matplotlib.transforms import Affine2D

    for obstacle in obstacles:
        centre = (obstacle.x, obstacle.y)
        if obstacle.type == "tree":
            crown, trunk = obstacle.extents[1] / 2, obstacle.footprint_radius
            axes.add_patch(Circle(centre, crown, color="darkgreen", alpha=0.12, linewidth=0))
            axes.add_patch(Circle(centre, trunk, color="darkgreen", alpha=0.8, linewidth=0))
            continue
        length, width, _ = obstacle.extents
        patch = Rectangle((-length / 2, -width / 2), length, width, color="sienna", alpha=0.7)
        placement = Affine2D().rotate(obstacle.yaw).translate(obstacle.x, obstacle.y)
        patch.set_transform(placement + axes.transData)
        axes.add_patch(patch)
