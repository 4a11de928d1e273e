"""What a run reports: its metrics as one typed record, its trajectory, its events.

`RunMetrics` is metrics.json: every run writes every field (not-applicable ones as null), with
the keys the experiments, the tables and the CLI summary read. It is built once, by the runner
(husky_sim.runner), from the simulation's figures and the policy's `outcome()`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from husky_sim.policy import Event
from husky_sim.recording.outputs import TRAJECTORY_COLUMNS

# Integer columns of the trajectory array; the rest are float64 (empty cells NaN).
_INTEGER_COLUMNS = {"target_index": -1}


@dataclass(frozen=True)
class RunMetrics:
    """One run's figures (metrics.json). Times in s, distances in m.

    success / reason: how the run ended (`all waypoints reached`, `schedule complete`, `timeout`,
    `collision with <class> (<geom>)`, `stuck: ...`, `interrupted`, or the policy's own words).
    xte_*: the cross-track error the policy scored on the true body position, over the ticks
    (null when it scored none). plans ... classify_time_median_s, cases, skips, path_checks,
    paths_blocked, mode, classifier: the navigator's (null or empty for other policies).
    lidar_sweeps: LiDAR sweeps delivered to the policy. global_path_length_m: goto's road path.
    side_plans / side_switches: continuous mode's extra plans for a detour on the side being
    taken, and the paths adopted on the other side (null for other policies). turns: the
    navigator's turns on the spot checked against the map, those made after a straight shift
    and those made unchecked for want of a clear way (null for other policies). narrowed: the
    visits the navigator planned again with its narrowed obstacle margin (waypoint, t, why).
    fix_waits: the visits it held still for a better fix before a skip (waypoint, t, why).
    false_skips ... min_clearance_m: a navigator run judged on the world's ground truth
    (husky_sim.outcomes: skips that were free and reachable; the shortest collision-free route;
    distance driven over it; mission time over it at top speed; the robot outline's smallest
    distance to an obstacle footprint), null for other runs; each skip then carries `truth`.
    """

    scenario: str
    seed: int
    success: bool = False
    reason: str = ""
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    real_time_factor: float = 0.0
    distance_m: float = 0.0
    collisions: int = 0
    collision_classes: tuple[str, ...] = ()
    waypoints_total: int = 0
    waypoints_reached: int = 0
    waypoints_skipped: int = 0
    xte_mean_m: float | None = None
    xte_max_m: float | None = None
    controller: str | None = None
    heading: str | None = None
    plans: int = 0
    plan_time_mean_s: float | None = None
    plan_time_median_s: float | None = None
    classify_time_mean_s: float | None = None
    classify_time_median_s: float | None = None
    cases: Mapping[str, int] | None = None
    skips: tuple[Mapping[str, Any], ...] = ()
    lidar_sweeps: int = 0
    path_checks: int | None = None
    paths_blocked: int | None = None
    side_plans: int | None = None
    side_switches: int | None = None
    turns: Mapping[str, int] | None = None
    narrowed: tuple[Mapping[str, Any], ...] = ()
    fix_waits: tuple[Mapping[str, Any], ...] = ()
    mode: str | None = None
    classifier: str | None = None
    global_path_length_m: float | None = None
    false_skips: int | None = None
    shortest_path_m: float | None = None
    path_length_ratio: float | None = None
    time_ratio: float | None = None
    min_clearance_m: float | None = None

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(item.name for item in dataclasses.fields(cls))

    def to_json_dict(self) -> dict[str, Any]:
        """The metrics.json mapping: tuples as lists, mappings as dicts (write_metrics rounds)."""

        def plain(value: Any) -> Any:
            if isinstance(value, Mapping):
                return {key: plain(item) for key, item in value.items()}
            if isinstance(value, (list, tuple)):
                return [plain(item) for item in value]
            return value

        return {name: plain(getattr(self, name)) for name in self.field_names()}

    # Read access as a mapping, for code written against the metrics dict of earlier versions
    # (`result.metrics["success"]`, `metrics.get("skips", [])`).
    def __getitem__(self, key: str) -> Any:
        if key not in self.field_names():
            raise KeyError(key)
        return getattr(self, key)

    def get(self, key: str, default: Any = None) -> Any:
        return getattr(self, key) if key in self.field_names() else default

    def __contains__(self, key: object) -> bool:
        return key in self.field_names()

    def keys(self) -> tuple[str, ...]:
        return self.field_names()

    def __iter__(self) -> Iterator[str]:
        return iter(self.field_names())


def check_outcome(outcome: Mapping[str, Any]) -> None:
    """A policy's outcome() may only name RunMetrics fields (ValueError naming the others)."""
    unknown = sorted(set(outcome) - set(RunMetrics.field_names()))
    if unknown:
        raise ValueError(
            f"policy outcome: unknown metrics fields {unknown} "
            f"(known: {', '.join(RunMetrics.field_names())})"
        )


@dataclass(frozen=True)
class RunResult:
    """A finished run: its metrics, its trajectory (one row per control tick, a numpy structured
    array with the trajectory.csv columns), its events (plan events without their clouds and
    trees) and the folder its files went to (None when nothing was written)."""

    metrics: RunMetrics
    trajectory: np.ndarray
    events: list[Event] = field(default_factory=list)
    out_dir: Path | None = None

    @property
    def success(self) -> bool:
        return bool(self.metrics.success)

    @property
    def reason(self) -> str:
        return self.metrics.reason


def trajectory_array(rows: list[tuple]) -> np.ndarray:
    """TrajectoryLog rows (TRAJECTORY_COLUMNS order, None for empty cells) as a structured array:
    target_index int64 (-1 where empty), every other column float64 (NaN where empty)."""
    dtype = [
        (name, np.int64 if name in _INTEGER_COLUMNS else np.float64) for name in TRAJECTORY_COLUMNS
    ]
    array = np.empty(len(rows), dtype=dtype)
    for index, name in enumerate(TRAJECTORY_COLUMNS):
        empty = _INTEGER_COLUMNS.get(name, math.nan)
        array[name] = [empty if row[index] is None else row[index] for row in rows]
    return array
