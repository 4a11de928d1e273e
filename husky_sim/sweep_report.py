"""A sweep's report (husky_sim.sweep): runs.csv, summary.json, summary.md and figures in DIR.

- runs.csv: one row per planned run: its folder, status (complete / failed / not run), the
  failure's reason, every override (the `set` keys and the grid keys), the seed, every
  metrics.json field (mappings and lists as compact JSON).
- summary.json / summary.md: per grid cell, over its complete runs: success rate with its 95 %
  Wilson score interval, collisions, waypoints reached and skipped, loop time (sim_time_s:
  median, 10th and 90th percentiles), cross-track error, and the percentiles over runs of each
  run's median plan and classify times (ms).
- Figures: success_rate.png (per cell, with its interval), loop_time.png (the distribution of
  sim_time_s per cell) and paths/<cell>.png (every driven path of the cell over its world's
  obstacles and route; worlds that a variant moves per seed are drawn as configured).
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from husky_sim.recording.outputs import atomic_write_text, write_metrics

if TYPE_CHECKING:
    from husky_sim.sweep import SweepPlan, SweepRun

WILSON_Z = 1.959963984540054  # two-sided 95 %


def wilson_interval(successes: int, trials: int, z: float = WILSON_Z) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion ((0, 1) with no trials)."""
    if trials == 0:
        return (0.0, 1.0)
    rate = successes / trials
    denominator = 1.0 + z * z / trials
    centre = (rate + z * z / (2 * trials)) / denominator
    half = z / denominator * math.sqrt(rate * (1 - rate) / trials + z * z / (4 * trials * trials))
    return (max(0.0, centre - half), min(1.0, centre + half))


def write_reports(
    out_dir: Path,
    plan: SweepPlan,
    runs: Sequence[SweepRun],
    records: Sequence[dict[str, Any]],
    figures: bool = True,
) -> dict[str, Any]:
    """Write every aggregate of the sweep into out_dir; return summary.json's mapping."""
    from husky_sim.sweep import cell_label

    _write_runs_csv(out_dir / "runs.csv", plan, runs, records)
    cells = []
    for cell in plan.cells:
        members = [record for run, record in zip(runs, records, strict=True) if run.cell == cell]
        cells.append(cell_summary(cell_label(cell), dict(cell), members))
    statuses = Counter(record.get("status") for record in records)
    summary = {
        "scenario": runs[0].identity["scenario"] if runs else "",
        "seeds": sorted({run.seed for run in runs}),
        "set": dict(plan.common),
        "grid": {key: _unique([dict(cell)[key] for cell in plan.cells]) for key in plan.grid_keys},
        "runs": len(records),
        "complete": statuses.get("complete", 0),
        "failed": statuses.get("failed", 0),
        "not_run": statuses.get("not run", 0),
        "cells": cells,
    }
    write_metrics(out_dir / "summary.json", summary)
    atomic_write_text(out_dir / "summary.md", summary_markdown(summary))
    if figures:
        from husky_sim.sweep_figures import write_figures

        write_figures(out_dir, plan, runs, records, cells)
    return summary


def _unique(values: list[Any]) -> list[Any]:
    seen: list[Any] = []
    for value in values:
        if value not in seen:
            seen.append(value)
    return seen


def cell_summary(label: str, overrides: dict[str, Any], records: list[dict]) -> dict[str, Any]:
    """One cell's figures over its complete runs (see the module docstring)."""
    metrics = [r["metrics"] for r in records if r.get("status") == "complete" and "metrics" in r]
    successes = sum(bool(m.get("success")) for m in metrics)
    low, high = wilson_interval(successes, len(metrics))

    def values(name: str, scale: float = 1.0) -> np.ndarray:
        found = [m.get(name) for m in metrics]
        return np.array([scale * v for v in found if isinstance(v, (int, float))], dtype=float)

    return {
        "cell": label,
        "overrides": overrides,
        "runs": len(records),
        "complete": len(metrics),
        "failed": sum(r.get("status") == "failed" for r in records),
        "successes": successes,
        "success_rate": successes / len(metrics) if metrics else None,
        "success_interval_95": [low, high],
        "collisions": int(values("collisions").sum()),
        "runs_with_collisions": int(np.count_nonzero(values("collisions"))),
        "waypoints_total": _statistic(values("waypoints_total"), "max"),
        "waypoints_reached_mean": _statistic(values("waypoints_reached"), "mean"),
        "waypoints_skipped_mean": _statistic(values("waypoints_skipped"), "mean"),
        "waypoints_skipped_total": int(values("waypoints_skipped").sum()),
        "sim_time_s": _percentiles(values("sim_time_s"), (10, 50, 90)),
        "xte_mean_m": _percentiles(values("xte_mean_m"), (50,))
        | {"max": _statistic(values("xte_max_m"), "max")},
        "plan_time_ms": _percentiles(values("plan_time_median_s", 1000.0), (50, 90)),
        "classify_time_ms": _percentiles(values("classify_time_median_s", 1000.0), (50, 90)),
        "wall_time_s": _percentiles(values("wall_time_s"), (50,))
        | {"total": float(values("wall_time_s").sum())},
        "reasons": dict(Counter(str(m.get("reason")) for m in metrics).most_common()),
        "failures": [
            f"{r.get('folder')}: {r.get('reason')}" for r in records if r.get("status") == "failed"
        ],
    }


def _statistic(values: np.ndarray, how: str) -> float | None:
    if values.size == 0:
        return None
    return float(np.max(values) if how == "max" else np.mean(values))


def _percentiles(values: np.ndarray, levels: Sequence[int]) -> dict[str, float | None]:
    names = {50: "median"}
    if values.size == 0:
        return {names.get(level, f"p{level}"): None for level in levels}
    return {names.get(level, f"p{level}"): float(np.percentile(values, level)) for level in levels}


def summary_markdown(summary: dict[str, Any]) -> str:
    """summary.md: what was swept, then one table row per cell."""
    lines = [
        f"# Sweep: {summary['scenario']}",
        "",
        f"{summary['runs']} runs ({summary['complete']} complete, {summary['failed']} failed, "
        f"{summary['not_run']} not run); seeds {_seed_text(summary['seeds'])}",
    ]
    if summary["set"]:
        lines.append("set: " + ", ".join(f"{k}={v}" for k, v in summary["set"].items()))
    lines += [
        "",
        "| cell | runs | success | 95 % interval | collisions | waypoints reached | skipped "
        "| loop time median (p10-p90) s | XTE median m | plan p50/p90 ms | classify p50/p90 ms "
        "| failed |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for cell in summary["cells"]:
        rate = cell["success_rate"]
        low, high = cell["success_interval_95"]
        times = cell["sim_time_s"]
        columns = [
            cell["cell"],
            cell["complete"],
            "-" if rate is None else f"{100 * rate:.0f} %",
            f"{100 * low:.0f}-{100 * high:.0f} %",
            cell["collisions"],
            f"{_number(cell['waypoints_reached_mean'], 1)}/{_number(cell['waypoints_total'], 0)}",
            cell["waypoints_skipped_total"],
            f"{_number(times['median'], 1)} "
            f"({_number(times['p10'], 1)}-{_number(times['p90'], 1)})",
            _number(cell["xte_mean_m"]["median"], 3),
            _pair(cell["plan_time_ms"]),
            _pair(cell["classify_time_ms"]),
            cell["failed"],
        ]
        lines.append("| " + " | ".join(str(column) for column in columns) + " |")
    failures = [line for cell in summary["cells"] for line in cell["failures"]]
    if failures:
        lines += ["", "failed runs:", *(f"- {line}" for line in failures)]
    return "\n".join(lines) + "\n"


def _seed_text(seeds: list[int]) -> str:
    if seeds and seeds == list(range(seeds[0], seeds[-1] + 1)) and len(seeds) > 2:
        return f"{seeds[0]}-{seeds[-1]}"
    return ", ".join(str(seed) for seed in seeds)


def _number(value: float | None, decimals: int) -> str:
    return "-" if value is None else f"{value:.{decimals}f}"


def _pair(values: dict[str, float | None]) -> str:
    return f"{_number(values['median'], 0)}/{_number(values['p90'], 0)}"


def _write_runs_csv(
    path: Path, plan: SweepPlan, runs: Sequence[SweepRun], records: Sequence[dict[str, Any]]
) -> None:
    from husky_sim.results import RunMetrics

    override_keys = [key for key, _ in plan.common] + list(plan.grid_keys)
    metric_keys = [name for name in RunMetrics.field_names() if name != "seed"]
    header = ["folder", "status", "error", *override_keys, "seed", *metric_keys]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    for run, record in zip(runs, records, strict=True):
        overrides = dict(run.task.overrides)
        metrics = record.get("metrics") or {}
        failed = record.get("status") != "complete"
        row = [record.get("folder", run.folder), record.get("status"), record.get("reason", "")]
        row += [_cell(overrides.get(key)) for key in override_keys]
        row.append(run.seed)
        row += (
            [_cell(metrics.get(key)) for key in metric_keys]
            if not failed
            else [""] * len(metric_keys)
        )
        writer.writerow(row)
    atomic_write_text(path, buffer.getvalue())


def _cell(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, (dict, list, tuple)):
        return json.dumps(value, separators=(",", ":"), sort_keys=True)
    return value
