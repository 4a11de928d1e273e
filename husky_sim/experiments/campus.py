"""Experiment `campus` (thesis 6.2): name a building, plan over the campus roads, drive there.

Innova -> Altet (the thesis' ~250 m demo) and two more building pairs, each a full `goto` run on
the campus world built from the same OSM extract: path length, success, time, XTE mean/max.
"""

from __future__ import annotations

from pathlib import Path

from husky_sim.navigation.goto import DEFAULT_WORLD, load_campus, run_goto
from husky_sim.progress import progress_bar
from husky_sim.recording.outputs import atomic_write_text, write_metrics, write_rows_csv

PAIRS = (("Innova", "Altet"), ("Rectorado", "Polideportivo"), ("La Galia", "Vinalopó"))


def run_campus_experiment(out_dir: Path, seed: int = 0, pairs=PAIRS) -> dict:
    """One goto run per building pair; table.md/table.csv/metrics.json and a figure per pair."""
    out_dir = Path(out_dir)
    campus = load_campus(DEFAULT_WORLD)
    rows = []
    for origin, goal in progress_bar(pairs, total=len(pairs), desc="campus", unit="run"):
        folder = out_dir / f"{origin}-{goal}".replace(" ", "_").lower()
        result = run_goto(campus, origin, goal, folder, seed=seed, record=False)
        metrics = result.metrics
        rows.append(
            {
                "route": f"{origin} -> {goal}",
                "path_length_m": round(_or_nan(metrics.global_path_length_m), 1),
                "success": metrics.success,
                "reason": metrics.reason,
                "time_s": round(metrics.sim_time_s, 1),
                "distance_m": round(metrics.distance_m, 1),
                "xte_mean_m": round(_or_nan(metrics.xte_mean_m), 4),
                "xte_max_m": round(_or_nan(metrics.xte_max_m), 4),
                "figure": f"{folder.name}/route.png",
            }
        )
    write_rows_csv(out_dir / "table.csv", rows)
    lines = [
        "| route | path (m) | success | time (s) | driven (m) | XTE mean (m) | XTE max (m) |",
        "|---|---|---|---|---|---|---|",
        "| thesis: Innova -> Altet, real Husky | ~250 | yes | - | - | - | - |",
    ]
    for row in rows:
        lines.append(
            f"| {row['route']} | {row['path_length_m']} | {'yes' if row['success'] else 'no'} | "
            f"{row['time_s']} | {row['distance_m']} | {row['xte_mean_m']} | {row['xte_max_m']} |"
        )
    atomic_write_text(out_dir / "table.md", "\n".join(lines) + "\n")
    metrics = {"experiment": "campus", "seed": seed, "rows": rows}
    write_metrics(out_dir / "metrics.json", metrics)
    return metrics


def _or_nan(value: float | None) -> float:
    return float("nan") if value is None else value
