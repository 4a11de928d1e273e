"""Tuning the geometric baseline on training scans: coordinate ascent of F1 over a value grid.

The baseline (husky_sim.perception.geometric) has five thresholds. `tune_geometric` starts from
a config and, round after round, tries every grid value of one parameter at a time with the
others held, keeping a value only when it raises the summed-confusion F1 over the scans; it
stops after a round without a change. The points of small obstacles may count several times
(`small_obstacle_weight`, as in the CNN's loss): plain F1 is so dominated by the ground that
its optimum calls a third of the rocks and curbs traversable. It only ever sees the scans it
is given: pass the training split (training.split_worlds), never a held-out set.
`husky-sim tune-geometric --data DIR` runs it on a dataset's training worlds and prints the
config; the shipped defaults of `GeometricConfig` come from that run (see its docstring).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from husky_sim.perception.dataset import Scan
from husky_sim.perception.geometric import GeometricClassifier, GeometricConfig
from husky_sim.perception.scores import ConfusionCounts
from husky_sim.perception.training import SMALL_OBSTACLES
from husky_sim.sim.semantics import CLASS_IDS

# The values tried per parameter (metres). max_slope is not tuned: it is the label's own
# definition (the slope the robot may take, 20 deg), and tuned freely it climbs to 35 deg,
# where the baseline calls ramps the Husky cannot take traversable (too few points in the data
# to weigh against the ground's).
GRID: dict[str, tuple[float, ...]] = {
    "cell_size": (0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5),
    "step_threshold": (0.06, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.7),
    "slope_margin": (0.0, 0.02, 0.05, 0.08, 0.12, 0.16, 0.2, 0.3, 0.4),
    "ground_radius": (0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0),
}


def geometric_f1(
    scans: Sequence[Scan], config: GeometricConfig, small_obstacle_weight: int = 1
) -> ConfusionCounts:
    """Summed confusion counts of the baseline with `config` over `scans`, the points of
    small obstacles (training.SMALL_OBSTACLES: rocks, boxes, curbs) counted
    `small_obstacle_weight` times: the weight the CNN's loss gives them."""
    classifier = GeometricClassifier(config)
    small_ids = [CLASS_IDS[name] for name in SMALL_OBSTACLES if name in CLASS_IDS]
    counts = ConfusionCounts()
    for scan in scans:
        if not scan.xyz.shape[0]:
            continue
        flags = classifier.traversable(scan.xyz)
        counts = counts + ConfusionCounts.from_predictions(flags, scan.traversable)
        if small_obstacle_weight > 1:
            small = np.isin(scan.label, small_ids)
            extra = ConfusionCounts.from_predictions(flags[small], scan.traversable[small])
            for _ in range(small_obstacle_weight - 1):
                counts = counts + extra
    return counts


def tune_geometric(
    scans: Sequence[Scan],
    start: GeometricConfig | None = None,
    grid: dict[str, tuple[float, ...]] | None = None,
    rounds: int = 4,
    small_obstacle_weight: int = 1,
    log: Callable[[str], None] = lambda message: None,
) -> tuple[GeometricConfig, ConfusionCounts, list[dict]]:
    """The best config found, its (weighted: geometric_f1) counts, and the trail of accepted
    changes."""
    grid = GRID if grid is None else grid
    best = start if start is not None else GeometricConfig()
    best_counts = geometric_f1(scans, best, small_obstacle_weight)
    trail = [{"change": "start", "f1": best_counts.f1}]
    log(f"start: F1 {best_counts.f1:.4f}")
    for round_index in range(rounds):
        changed = False
        for name, values in grid.items():
            for value in values:
                if np.isclose(getattr(best, name), value):
                    continue
                candidate = replace(best, **{name: value})
                counts = geometric_f1(scans, candidate, small_obstacle_weight)
                if counts.f1 > best_counts.f1 + 1e-6:
                    best, best_counts, changed = candidate, counts, True
                    shown = math.degrees(value) if name == "max_slope" else value
                    trail.append({"change": f"{name} = {shown:g}", "f1": counts.f1})
                    log(f"round {round_index + 1}: {name} = {shown:g}: F1 {counts.f1:.4f}")
        if not changed:
            break
    return best, best_counts, trail
