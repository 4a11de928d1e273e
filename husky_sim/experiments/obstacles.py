"""Experiment `obstacles` (thesis Figs 8.8-8.11): the 12-waypoint loop through the obstacle course.

A preset over the sweep engine (husky_sim.sweep): the grid is the navigator's mode
(stop_and_plan, continuous), over seeds 0 .. N-1: seed 0 is the published world, seed s > 0 a
variant with its own sensor noise and plan streams and every placed obstacle jittered (up to
0.5 m and 10 degrees, `world_config.jittered`; `seed_variant`) and new scatter. The runs go in
parallel (`jobs`), resume when re-run into the same folder, and leave the sweep's report
(runs.csv, summary.md/json, its figures) beside this experiment's: table.md/table.csv/
metrics.json with waypoints reached/skipped, the three cases' counts, collisions, time, plan and
classify times, XTE to the global route; and, drawn in the worker from seed 0's plans
(`figure_writer`, kept in the run folder and copied here as <mode>_<figure>.png), a classified
cloud with its goal, an RRT tree with its path, a detour, a not-reached-then-replanned plan and
the driven loop over the world map.
"""

from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from husky_sim.errors import InputError
from husky_sim.navigation.navigator import PlanRecord
from husky_sim.observers import PlanKeeper
from husky_sim.planning.smoothing import arc_lengths
from husky_sim.recording.outputs import atomic_write_text, write_metrics, write_rows_csv
from husky_sim.scenario import WORLDS_DIR, ScenarioConfig, load_scenario
from husky_sim.sim.world_config import jittered
from husky_sim.sweep_figures import draw_obstacles

SCENARIO = WORLDS_DIR / "scenarios" / "obstacle_navigation.yaml"
MODES = ("stop_and_plan", "continuous")
_JITTER_STREAM = 1000
FIGURE_PLANS = 60  # plans whose clouds and trees are kept for the figures (seed 0)
FIGURES = ("classified_cloud", "rrt_tree", "detour", "replan", "loop")
_VARIANT = "husky_sim.experiments.obstacles:seed_variant"
_FIGURE_WRITER = "husky_sim.experiments.obstacles:figure_writer"


def run_obstacles_experiment(
    out_dir: Path,
    seeds: int = 1,
    modes=MODES,
    scenario: Path = SCENARIO,
    jobs: int | None = 1,
    ray: str | None = None,
) -> dict:
    """Run every mode x seed of a navigator scenario (default the obstacle course) as a sweep
    into out_dir (jobs: worker processes, None: the cores; ray: a Ray address); write
    table.md/table.csv/metrics.json and the figures. Ctrl-C: the tables of the finished runs
    are written, then KeyboardInterrupt (a re-run finishes the rest)."""
    from husky_sim.sweep import run_sweep

    out_dir = Path(out_dir)
    base = load_scenario(scenario)
    if base.navigator is None:
        raise InputError(f"{scenario}: navigator: the obstacles experiment needs a navigator")
    sweep = run_sweep(
        scenario,
        out_dir,
        seeds=range(seeds),
        grid={"navigator.mode": list(modes)},
        jobs=jobs,
        ray=ray,
        variant=_VARIANT,
        observers=(_FIGURE_WRITER,),
    )
    rows, skips = [], []
    for record in sweep.records:
        mode, seed = record["cell"]["navigator.mode"], record["seed"]
        metrics = record.get("metrics")
        rows.append(_row(mode, seed, metrics, record))
        skips += [
            f"- {mode}, seed {seed}: waypoint {skip['waypoint']} at {skip['t']:.0f} s, "
            f"{skip['why']}; ground truth: {skip.get('truth', 'not judged').replace('_', ' ')}"
            for skip in (metrics or {}).get("skips") or []
        ]
        if seed == 0 and metrics is not None:
            for name in FIGURES:
                figure = out_dir / record["folder"] / f"{name}.png"
                if figure.is_file():
                    shutil.copyfile(figure, out_dir / f"{mode}_{name}.png")
    success = {
        mode: float(np.mean([r["success"] for r in rows if r["mode"] == mode] or [0.0]))
        for mode in modes
    }
    _write_tables(rows, out_dir, success, seeds, skips)
    metrics = {"experiment": "obstacles", "seeds": seeds, "rows": rows, "success_rate": success}
    write_metrics(out_dir / "metrics.json", metrics)
    if sweep.interrupted:
        raise KeyboardInterrupt
    return metrics


def seed_variant(config: ScenarioConfig, seed: int) -> ScenarioConfig:
    """The experiment's world for `seed`: the published one at seed 0, else jittered."""
    if seed == 0:
        return config
    return replace(config, world=jittered(config.world, _jitter_rng(seed)))


def _jitter_rng(seed: int) -> np.random.Generator:
    """The obstacle-jitter stream of variant `seed` (apart from the sensor and plan streams)."""
    return np.random.default_rng([seed, _JITTER_STREAM])


def _row(mode: str, seed: int, metrics: dict[str, Any] | None, record: dict[str, Any]) -> dict:
    if metrics is None:  # the run failed (or was not run): it counts as a failure
        reason = f"{record.get('status')}: {record.get('reason')}".rstrip(": ")
        return {"mode": mode, "seed": seed, "success": False, "reason": reason} | dict.fromkeys(
            (
                "waypoints",
                "skipped",
                "false_skips",
                "reached",
                "not_reached",
                "unreachable",
                "path_checks",
                "collisions",
                "time_s",
                "plan_ms_median",
                "classify_ms_median",
                "xte_mean_m",
                "path_ratio",
                "min_clearance_m",
            )
        )
    cases = metrics.get("cases") or {}
    xte = metrics.get("xte_mean_m")
    return {
        "mode": mode,
        "seed": seed,
        "success": metrics["success"],
        "reason": metrics["reason"],
        "waypoints": f"{metrics['waypoints_reached']}/{metrics['waypoints_total']}",
        "skipped": metrics["waypoints_skipped"],
        "false_skips": metrics.get("false_skips"),
        "reached": cases.get("reached", 0),
        "not_reached": cases.get("not_reached", 0),
        "unreachable": cases.get("unreachable", 0),
        "path_checks": metrics.get("path_checks") or 0,
        "collisions": metrics["collisions"],
        "time_s": round(metrics["sim_time_s"], 1),
        "plan_ms_median": _ms(metrics.get("plan_time_median_s")),
        "classify_ms_median": _ms(metrics.get("classify_time_median_s")),
        "xte_mean_m": None if xte is None else round(xte, 3),
        "path_ratio": _round(metrics.get("path_length_ratio"), 2),
        "min_clearance_m": _round(metrics.get("min_clearance_m"), 2),
    }


def _round(value: float | None, digits: int) -> float | None:
    return None if value is None else round(value, digits)


def _ms(seconds: float | None) -> float | None:
    return None if seconds is None else round(1000.0 * seconds, 1)


def _write_tables(
    rows: list[dict], out_dir: Path, success: dict, seeds: int, skips: list[str]
) -> None:
    write_rows_csv(out_dir / "table.csv", rows)
    names = list(rows[0])
    lines = ["| " + " | ".join(names) + " |", "|" + "---|" * len(names)]
    lines += ["| " + " | ".join(str(row[name]) for name in names) + " |" for row in rows]
    lines.append(
        "| thesis (Gazebo, stop and plan) | - | yes | completed | 12/12 | - | - | - | - | - | - "
        "| 0 | - | - | 1300 (classify + plan) | - | - | - |"
    )
    lines.append("")
    lines += [
        f"success rate, {mode}: {100 * rate:.0f} % of {seeds} seed(s)"
        for mode, rate in success.items()
    ]
    if skips:
        lines += ["", "skipped waypoints:", *skips]
    atomic_write_text(out_dir / "table.md", "\n".join(lines) + "\n")


def figure_writer(out_dir: Path, config: ScenarioConfig) -> FigureWriter | None:
    """The sweep's observer factory: figures of seed 0's run, drawn into its run folder."""
    return FigureWriter(FIGURE_PLANS, out_dir, config) if config.seed == 0 else None


class FigureData(PlanKeeper):
    """What the figures need of a run: the first `limit` plans whole (clouds, trees), the route
    and the world's obstacles as built (scatter included)."""

    def __init__(self, limit: int) -> None:
        super().__init__(limit)
        self.obstacles: tuple = ()

    def on_start(self, sim, scenario) -> None:
        self.obstacles = tuple(sim.world.obstacles)


class FigureWriter(FigureData):
    """FigureData that draws the figures into `out_dir` (FIGURES, as <name>.png) at the end of
    the run, from the plans it kept and the driven track (x, y m per tick)."""

    def __init__(self, limit: int, out_dir: Path, scenario: ScenarioConfig) -> None:
        super().__init__(limit)
        self.out_dir = Path(out_dir)
        self.scenario = scenario
        self.track: list[tuple[float, float]] = []

    def on_tick(self, t, tick, truth, command, columns) -> None:
        self.track.append((truth.x, truth.y))

    def on_end(self, metrics) -> None:
        _figures(self, self.scenario, np.array(self.track).reshape(-1, 2), self.out_dir)


def _figures(kept: FigureData, scenario: ScenarioConfig, track: np.ndarray, out_dir: Path) -> None:
    plans = [plan for plan in kept.plans if plan.traversable is not None]
    if not plans:
        return
    _plot_plan(
        plans[0],
        out_dir / "classified_cloud.png",
        "classified cloud and goal (Fig 8.9a)",
        tree=False,
    )
    _plot_plan(plans[0], out_dir / "rrt_tree.png", "RRT tree and smoothed path (Fig 8.9c)")
    detours = [p for p in plans if p.case == "reached" and _detour_ratio(p) > 1.1]
    if detours:
        _plot_plan(
            max(detours, key=_detour_ratio),
            out_dir / "detour.png",
            "detour around an obstacle (Fig 8.10)",
        )
    replans = [p for p in plans if p.case == "not_reached"]
    if replans:
        _plot_plan(
            replans[0],
            out_dir / "replan.png",
            "goal not reached: nearest node, then re-plan (Fig 8.11)",
        )
    start = (scenario.start.x, scenario.start.y)
    _plot_loop(kept, start, track, out_dir / "loop.png")


def _detour_ratio(plan: PlanRecord) -> float:
    length = float(arc_lengths(plan.path)[-1])
    straight = float(np.hypot(plan.goal[0] - plan.start[0], plan.goal[1] - plan.start[1]))
    return length / straight if straight > 0 else 0.0


def _plot_plan(plan: PlanRecord, out_path: Path, title: str, tree: bool = True) -> None:
    figure = Figure(figsize=(7, 7), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.add_subplot()
    axes.scatter(
        plan.traversable[::3, 0],
        plan.traversable[::3, 1],
        s=0.5,
        c="tab:green",
        label="traversable",
    )
    axes.scatter(
        plan.obstacles[::2, 0], plan.obstacles[::2, 1], s=0.8, c="tab:red", label="obstacle"
    )
    if tree and plan.result is not None:
        for (x0, y0), (x1, y1) in plan.result.tree.edges():
            axes.plot([x0, x1], [y0, y1], color="tab:blue", lw=0.3)
        axes.plot(
            plan.path[:, 0], plan.path[:, 1], color="magenta", lw=2, label=f"path ({plan.case})"
        )
    axes.plot(*plan.start, "ko", label="robot")
    axes.plot(*plan.goal, "r*", ms=14, label=f"waypoint {plan.waypoint + 1}")
    axes.set_aspect("equal")
    axes.set_xlim(plan.start[0] - 20, plan.start[0] + 20)
    axes.set_ylim(plan.start[1] - 20, plan.start[1] + 20)
    axes.legend(loc="upper right", fontsize=8, markerscale=4)
    axes.set_title(f"{title}: {plan.nodes} nodes")
    figure.savefig(out_path, dpi=110)


def _plot_loop(
    kept: FigureData, start: tuple[float, float], track: np.ndarray, out_path: Path
) -> None:
    figure = Figure(figsize=(8, 8), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.add_subplot()
    draw_obstacles(axes, kept.obstacles)
    route = kept.route.waypoints
    axes.plot(
        *np.vstack([start, route]).T,
        "k--",
        lw=0.8,
        label="global route",
    )
    axes.plot(route[:, 0], route[:, 1], "ko", ms=5)
    axes.plot(track[:, 0], track[:, 1], color="tab:blue", lw=1.2, label="driven")
    axes.set_xlim(-30, 30)
    axes.set_ylim(-30, 30)
    axes.set_aspect("equal")
    axes.legend(loc="upper right")
    axes.set_title("obstacle course: the driven loop")
    figure.savefig(out_path, dpi=110)
