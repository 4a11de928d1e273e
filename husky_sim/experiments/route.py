"""Experiment `route` (thesis chapter 7): the recorded 173 m campus loop, followed by the
simulated Husky with RTK GNSS, forwards, with `follow_reverse`, and with `recover_route` from
mid-route; table beside the real robot's 0.054 m mean / 0.173 m max XTE, and one figure."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from husky_sim.experiments.physics import mission_log, mission_route, run_physics_mission
from husky_sim.progress import progress_bar
from husky_sim.recording.outputs import atomic_write_text, write_metrics, write_rows_csv
from husky_sim.scenario import WORLDS_DIR, load_scenario
from husky_sim.sim.simulation import StartPose

THESIS_XTE_MEAN_M = 0.054
THESIS_XTE_MAX_M = 0.173
SCENARIO = WORLDS_DIR / "scenarios" / "route_campus_loop.yaml"


def _variants(base) -> dict:
    """Forward (with each heading source), reversed, and recovered from mid-route.

    The reversed run starts facing the reversed route (the robot is placed as a user would);
    the recovered one starts 8 m off the loop and joins it at the nearest route point.
    """
    mission = base.mission
    reverse_route = replace(mission.route, follow_reverse=True)
    recover_route = replace(mission.route, recover_route=True)
    return {
        "forward": base,
        "forward, heading=fused": replace(base, heading=replace(base.heading, source="fused")),
        "forward, heading=imu": replace(base, heading=replace(base.heading, source="imu")),
        "follow_reverse": replace(
            base,
            start=replace(base.start, yaw=math.pi),
            mission=replace(mission, route=reverse_route),
        ),
        "recover_route": replace(
            base, start=StartPose(20.0, 35.0, 0.0), mission=replace(mission, route=recover_route)
        ),
    }


def run_route_experiment(out_dir: Path, seed: int = 0) -> dict:
    """Run the three variants; write table.md, table.csv, route.png and metrics.json."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    base = replace(load_scenario(SCENARIO), seed=seed)
    rows, tracks, route = [], {}, None
    variants = _variants(base)
    for name, scenario in progress_bar(
        variants.items(), total=len(variants), desc="route", unit="run"
    ):
        result = run_physics_mission(scenario)
        log, outcome = mission_log(result), result.metrics
        if name == "forward":
            route = mission_route(result).waypoints
        tracks[name] = (log["x"], log["y"])
        rows.append(
            {
                "variant": name,
                "success": outcome.success,
                "waypoints": f"{outcome.waypoints_reached}/{outcome.waypoints_total}",
                "distance_m": round(outcome.distance_m, 1),
                "time_s": round(float(log["t"][-1]), 1),
                "xte_mean_m": round(outcome.xte_mean_m, 4),
                "xte_max_m": round(outcome.xte_max_m, 4),
                "v_cmd_range": _band(log["v_cmd"]),
            }
        )
    _write_tables(rows, out_dir)
    _plot(route, tracks, out_dir / "route.png")
    metrics = {
        "experiment": "route",
        "seed": seed,
        "rows": rows,
        "thesis": {"xte_mean_m": THESIS_XTE_MEAN_M, "xte_max_m": THESIS_XTE_MAX_M},
    }
    write_metrics(out_dir / "metrics.json", metrics)
    return metrics


def _band(v_cmd: np.ndarray) -> str:
    moving = v_cmd[v_cmd > 0]
    return f"{moving.min():.2f}-{moving.max():.2f}" if moving.size else "-"


def _write_tables(rows: list[dict], out_dir: Path) -> None:
    write_rows_csv(out_dir / "table.csv", rows)
    header = (
        "| variant | success | waypoints | distance (m) | time (s) | XTE mean (m) | XTE max (m) |"
    )
    thesis = (
        f"| thesis, real Husky | yes | - | 173 | - | {THESIS_XTE_MEAN_M} | {THESIS_XTE_MAX_M} |"
    )
    lines = [header + " v_cmd (m/s) |", "|---|---|---|---|---|---|---|---|", thesis + " 0.1-0.3 |"]
    for row in rows:
        lines.append(
            f"| {row['variant']} | {'yes' if row['success'] else 'no'} | {row['waypoints']} | "
            f"{row['distance_m']} | {row['time_s']} | {row['xte_mean_m']} | {row['xte_max_m']} | "
            f"{row['v_cmd_range']} |"
        )
    atomic_write_text(out_dir / "table.md", "\n".join(lines) + "\n")


def _plot(route: np.ndarray, tracks: dict, out_path: Path) -> None:
    figure = Figure(figsize=(8, 7), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.add_subplot()
    axes.plot(route[:, 0], route[:, 1], "k.", ms=3, label="route waypoints (1.2 m)")
    for name, (x, y) in tracks.items():
        axes.plot(x, y, lw=1.0, label=name)
    axes.set_aspect("equal")
    axes.set_xlabel("x east (m)")
    axes.set_ylabel("y north (m)")
    axes.legend(loc="center", fontsize=8)
    axes.set_title("campus loop, RTK GNSS, Lyapunov: driven tracks")
    figure.savefig(out_path, dpi=120)
