"""Open-loop runs: a schedule of Twist commands driven through the simulator, with outputs.

Used by `husky-sim drive` and, until a scenario names a mission, by `husky-sim run`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from husky_sim.recording.outputs import TrajectoryLog, write_metrics
from husky_sim.recording.rerun import RerunRecorder
from husky_sim.scenario import ScenarioConfig, command_at
from husky_sim.sensors.suite import attach_sensors
from husky_sim.sim.simulation import Simulation
from husky_sim.sim.world import build_world
from husky_sim.types import Twist


@dataclass(frozen=True)
class RunResult:
    """What a finished run reports: the metrics dict and where the files went."""

    metrics: dict[str, Any]
    out_dir: Path

    @property
    def success(self) -> bool:
        return bool(self.metrics["success"])


def base_metrics(scenario: ScenarioConfig) -> dict[str, Any]:
    """metrics.json keys every run writes (DESIGN.md), with not-applicable values as null."""
    return {
        "scenario": scenario.name,
        "seed": scenario.seed,
        "success": False,
        "reason": "",
        "sim_time_s": 0.0,
        "wall_time_s": 0.0,
        "real_time_factor": 0.0,
        "distance_m": 0.0,
        "collisions": 0,
        "collision_classes": [],
        "waypoints_total": 0,
        "waypoints_reached": 0,
        "waypoints_skipped": 0,
        "xte_mean_m": None,
        "xte_max_m": None,
        "plans": 0,
        "plan_time_mean_s": None,
        "classify_time_mean_s": None,
    }


def run_open_loop(scenario: ScenarioConfig, out_dir: Path, record: bool = True) -> RunResult:
    """Drive the scenario's command schedule for `scenario.duration` s (or until a collision)."""
    wall_start = time.perf_counter()
    sim = Simulation(
        build_world(scenario.world), scenario.simulation, scenario.drive, scenario.start
    )
    out_dir.mkdir(parents=True, exist_ok=True)
    recorder = RerunRecorder(
        out_dir / "run.rrd" if record else None, f"{scenario.name}-{scenario.seed}"
    )
    recorder.log_world(sim.model, sim.data, sim.semantics)
    recorder.set_lidar_mount(sim.model.site("lidar").pos)
    suite = attach_sensors(sim, scenario.sensors, scenario.seed)
    trajectory = TrajectoryLog()
    metrics = base_metrics(scenario)
    period = scenario.simulation.control_period
    ticks = int(math.ceil(scenario.duration / period - 1e-9))
    distance = 0.0
    truth = sim.ground_truth()
    reason = "schedule complete"
    try:  # Ctrl-C ends the run cleanly: outputs are still written, reason `interrupted`
        for tick in tqdm(range(ticks), desc=scenario.name, unit="tick", leave=False, disable=None):
            v, w = command_at(scenario.commands, sim.time)
            command = sim.drive.clip(Twist(v, w))
            log_tick(recorder, trajectory, sim, truth, command, tick)
            for name, measurement in sim.step(command):
                recorder.log_measurement(name, measurement)
            previous, truth = truth, sim.ground_truth()
            distance += math.hypot(truth.x - previous.x, truth.y - previous.y)
            if sim.collisions:
                event = sim.collisions[0]
                reason = f"collision with {event.obstacle_class} ({event.obstacle_geom})"
                break
    except KeyboardInterrupt:
        reason = "interrupted"
    log_tick(recorder, trajectory, sim, truth, sim.drive.current, ticks)
    wall = time.perf_counter() - wall_start
    metrics.update(
        success=not sim.collisions and reason != "interrupted",
        reason=reason,
        sim_time_s=sim.time,
        wall_time_s=wall,
        real_time_factor=sim.time / wall if wall > 0 else 0.0,
        distance_m=distance,
        collisions=len(sim.collisions),
        collision_classes=sorted({event.obstacle_class for event in sim.collisions}),
    )
    trajectory.write(out_dir / "trajectory.csv")
    write_metrics(out_dir / "metrics.json", metrics)
    recorder.close()
    suite.close()
    return RunResult(metrics, out_dir)


def log_tick(
    recorder: RerunRecorder,
    trajectory: TrajectoryLog,
    sim: Simulation,
    truth,
    command: Twist,
    tick: int,
    **believed,
) -> None:
    """One control tick: a trajectory row (truth, command, and what the robot believed, given
    as extra columns: xte, target_index, est_x, ...) and the pose and command in the recording."""
    believed.setdefault("target_index", -1)
    trajectory.append(
        t=truth.t,
        x=truth.x,
        y=truth.y,
        yaw=truth.yaw,
        lat=truth.latitude,
        lon=truth.longitude,
        v_cmd=command.v,
        w_cmd=command.w,
        v=truth.v,
        w=truth.w,
        **believed,
    )
    recorder.set_time(truth.t, tick)
    recorder.log_pose(truth.x, truth.y, truth.z, sim.data.qpos[3:7])
    recorder.log_command(command.v, command.w)
