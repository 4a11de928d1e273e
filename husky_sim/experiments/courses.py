"""Experiment `courses` (issue 17): the navigator on unseen procedural courses, in both modes.

A benchmark, not a map: each seed is a course of its own (husky_sim.courses: terrain, a route,
obstacles placed on its legs by kind, checked solvable on the ground truth), driven by the
shipped navigator in each mode as one sweep (husky_sim.sweep, variant
`husky_sim.courses:course_variant`: course seed = run seed). Every run is judged on the world's
ground truth (husky_sim.outcomes): success only with every waypoint reached or truly
unreachable and no collision; false skips counted; the path-length ratio, time ratio and the
minimum clearance reported. Seeds REPORTED are the published table; the navigator was tuned on
courses from TUNING (a disjoint range), never on these.

Outputs beside the sweep's report: table.md (one row per mode, then every failed run with its
reason), table.csv (one row per run), metrics.json and courses.png (path-length ratio per
course, coloured by outcome).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from husky_sim.recording.outputs import atomic_write_text, write_metrics, write_rows_csv
from husky_sim.scenario import WORLDS_DIR

SCENARIO = WORLDS_DIR / "scenarios" / "course_navigation.yaml"
MODES = ("stop_and_plan", "continuous")
VARIANT = "husky_sim.courses:course_variant"
REPORTED = range(0, 50)  # the README's courses
TUNING = range(1000, 1050)  # the courses the navigator's settings were tried on
# The bar per mode: success rate, and no collision, no false skip in any run.
TARGET_SUCCESS = 0.95
_RATIO_TOP = 3.0  # courses.png: path ratios above this are drawn at it, as triangles


def run_courses_experiment(
    out_dir: Path,
    courses: int = len(REPORTED),
    first_seed: int = REPORTED.start,
    difficulty: str = "medium",
    modes=MODES,
    scenario: Path = SCENARIO,
    jobs: int | None = 1,
    ray: str | None = None,
) -> dict:
    """Drive courses first_seed .. first_seed + courses - 1 at `difficulty` in every mode as a
    sweep into out_dir (resumable; jobs: worker processes, None: the cores; ray: a Ray
    address) and write the tables and the figure. Ctrl-C: the tables of the finished runs,
    then KeyboardInterrupt."""
    from husky_sim.sweep import run_sweep

    out_dir = Path(out_dir)
    sweep = run_sweep(
        scenario,
        out_dir,
        seeds=range(first_seed, first_seed + courses),
        set={"course.difficulty": difficulty},
        grid={"navigator.mode": list(modes)},
        jobs=jobs,
        ray=ray,
        variant=VARIANT,
    )
    rows = [
        course_row(record["cell"]["navigator.mode"], record["seed"], record)
        for record in sweep.records
    ]
    summary = {mode: summarise([row for row in rows if row["mode"] == mode]) for mode in modes}
    metrics = {
        "experiment": "courses",
        "difficulty": difficulty,
        "seeds": [first_seed, first_seed + courses - 1],
        "summary": summary,
        "passed": all(passes(figures) for figures in summary.values()),
        "rows": rows,
    }
    write_rows_csv(out_dir / "table.csv", rows)
    write_metrics(out_dir / "metrics.json", metrics)
    atomic_write_text(out_dir / "table.md", table_markdown(summary, rows, difficulty))
    _figure(rows, modes, out_dir / "courses.png")
    if sweep.interrupted:
        raise KeyboardInterrupt
    return metrics


def course_row(mode: str, seed: int, record: dict[str, Any]) -> dict[str, Any]:
    """One run's row; a run that failed to execute counts as a failure."""
    metrics = record.get("metrics")
    if metrics is None:
        reason = f"{record.get('status')}: {record.get('reason')}".rstrip(": ")
        return {"mode": mode, "course": seed, "success": False, "reason": reason} | dict.fromkeys(
            (
                "waypoints",
                "skipped",
                "false_skips",
                "collisions",
                "path_ratio",
                "time_ratio",
                "min_clearance_m",
                "sim_time_s",
                "real_time_factor",
            )
        )
    return {
        "mode": mode,
        "course": seed,
        "success": bool(metrics["success"]),
        "reason": metrics["reason"],
        "waypoints": f"{metrics['waypoints_reached']}/{metrics['waypoints_total']}",
        "skipped": metrics["waypoints_skipped"],
        "false_skips": metrics.get("false_skips"),
        "collisions": metrics["collisions"],
        "path_ratio": _round(metrics.get("path_length_ratio"), 3),
        "time_ratio": _round(metrics.get("time_ratio"), 3),
        "min_clearance_m": _round(metrics.get("min_clearance_m"), 3),
        "sim_time_s": _round(metrics.get("sim_time_s"), 1),
        "real_time_factor": _round(metrics.get("real_time_factor"), 2),
    }


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """A mode's figures over its runs: rates, counts, medians (None where no run has one)."""

    def values(name: str) -> list[float]:
        return [row[name] for row in rows if row.get(name) is not None]

    def median(name: str) -> float | None:
        found = values(name)
        return round(float(np.median(found)), 3) if found else None

    skipped, false_skips = sum(values("skipped")), sum(values("false_skips"))
    clearances = values("min_clearance_m")
    return {
        "runs": len(rows),
        "success_rate": round(float(np.mean([row["success"] for row in rows])), 3) if rows else 0,
        "runs_with_collision": sum(1 for row in rows if (row.get("collisions") or 0) > 0),
        "skips": skipped,
        "false_skips": false_skips,
        "truly_unreachable_skips": skipped - false_skips,
        "path_ratio_median": median("path_ratio"),
        "time_ratio_median": median("time_ratio"),
        "min_clearance_m": round(min(clearances), 3) if clearances else None,
        "min_clearance_median_m": median("min_clearance_m"),
        "real_time_factor_median": median("real_time_factor"),
    }


def passes(summary: dict[str, Any]) -> bool:
    """The issue's bar for one mode."""
    return (
        summary["success_rate"] >= TARGET_SUCCESS
        and summary["runs_with_collision"] == 0
        and summary["false_skips"] == 0
    )


def table_markdown(summary: dict[str, dict], rows: list[dict], difficulty: str) -> str:
    names = [
        ("success_rate", "success"),
        ("runs_with_collision", "runs with a collision"),
        ("skips", "skips"),
        ("false_skips", "false skips"),
        ("path_ratio_median", "path ratio (median)"),
        ("time_ratio_median", "time ratio (median)"),
        ("min_clearance_m", "min clearance m (worst run)"),
        ("min_clearance_median_m", "min clearance m (median)"),
        ("real_time_factor_median", "real-time factor (median)"),
    ]
    first, last = min(row["course"] for row in rows), max(row["course"] for row in rows)
    lines = [
        f"{len({row['course'] for row in rows})} {difficulty} courses (seeds {first}-{last})",
        "",
        "| mode | runs | " + " | ".join(label for _, label in names) + " | meets the bar |",
        "|---|---|" + "---|" * len(names) + "---|",
    ]
    for mode, figures in summary.items():
        cells = []
        for key, _ in names:
            value = figures[key]
            cells.append(f"{100 * value:.0f} %" if key == "success_rate" else str(value))
        verdict = "yes" if passes(figures) else "no"
        lines.append(f"| {mode} | {figures['runs']} | " + " | ".join(cells) + f" | {verdict} |")
    failed = [row for row in rows if not row["success"]]
    if failed:
        lines += ["", "failed runs:"]
        lines += [f"- {row['mode']}, course {row['course']}: {row['reason']}" for row in failed]
    return "\n".join(lines) + "\n"


def _round(value: float | None, digits: int) -> float | None:
    return None if value is None else round(float(value), digits)


def _figure(rows: list[dict], modes, path: Path) -> None:
    """Path-length ratio per course and mode: green success, orange a false skip, red a
    collision, grey another failure (a timeout, a stall); unfinished runs under the 1.0 line,
    ratios above _RATIO_TOP at the top as triangles."""
    figure = Figure(figsize=(9.0, 3.2 + 0.4 * len(modes)))
    FigureCanvasAgg(figure)
    axes = figure.add_subplot(1, 1, 1)
    for offset, mode in zip(np.linspace(-0.15, 0.15, len(modes)), modes, strict=True):
        mine = [row for row in rows if row["mode"] == mode]
        for row in mine:
            colour = (
                "tab:green"
                if row["success"]
                else "tab:red"
                if row.get("collisions")
                else "tab:orange"
                if row.get("false_skips")
                else "tab:grey"
            )
            ratio = row.get("path_ratio")
            marker = "o" if mode == modes[0] else "s"
            if ratio is None:
                ratio = 0.95  # unfinished: no ratio, drawn under the line
            elif ratio > _RATIO_TOP:
                ratio, marker = _RATIO_TOP, "^"  # off the scale: drawn at the top
            axes.plot(row["course"] + offset, ratio, marker, color=colour, markersize=5)
        axes.plot([], [], "o" if mode == modes[0] else "s", color="black", label=mode)
    axes.axhline(1.0, color="0.6", linewidth=0.8)
    axes.set_ylim(0.9, _RATIO_TOP + 0.05)
    axes.set_xlabel("course seed")
    axes.set_ylabel("path length / shortest free path")
    axes.set_title("green: success, orange: false skip, red: collision, grey: other failure")
    axes.legend(loc="upper right", fontsize=8)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
