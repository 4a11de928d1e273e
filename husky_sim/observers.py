"""Observers of a run: they see everything (truth, commands, every measurement, the policy's
events) and change nothing.

The runner (husky_sim.runner) calls, in order: `on_start(sim, scenario)` once the simulation,
its sensors and the policy are ready; per control tick `on_tick(t, tick, truth, command,
columns)` (columns: the tick's trajectory row, see recording.outputs.TRAJECTORY_COLUMNS) and
`on_event(event)` for each of the policy's events; `on_measurement(name, measurement)` for every
measurement the sensors delivered; `on_end(metrics)`; `close()` (also after an error).

`wants(sensor, t)` is how an observer asks an on-demand sensor (the LiDAR) for the sample at t.
Such a sample is cast and shown to the observers only: the policy gets only the samples it
wanted itself, and a skipped sample still draws its noise (Lidar.skip), so an observer never
changes what is simulated or what the policy sees.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from husky_sim.policy import Event
from husky_sim.types import Twist

if TYPE_CHECKING:
    from husky_sim.results import RunMetrics
    from husky_sim.scenario import ScenarioConfig
    from husky_sim.sim.simulation import GroundTruth, Simulation


@runtime_checkable
class Observer(Protocol):
    """What the runner calls on an observer (see the module docstring)."""

    def on_start(self, sim: Simulation, scenario: ScenarioConfig) -> None: ...

    def on_tick(
        self, t: float, tick: int, truth: GroundTruth, command: Twist, columns: dict[str, Any]
    ) -> None: ...

    def on_measurement(self, name: str, measurement: Any) -> None: ...

    def on_event(self, event: Event) -> None: ...

    def wants(self, sensor: str, t: float) -> bool: ...

    def on_end(self, metrics: RunMetrics) -> None: ...

    def close(self) -> None: ...


class BaseObserver:
    """An observer that does nothing: subclasses override what they need."""

    def on_start(self, sim: Simulation, scenario: ScenarioConfig) -> None:
        pass

    def on_tick(
        self, t: float, tick: int, truth: GroundTruth, command: Twist, columns: dict[str, Any]
    ) -> None:
        pass

    def on_measurement(self, name: str, measurement: Any) -> None:
        pass

    def on_event(self, event: Event) -> None:
        pass

    def wants(self, sensor: str, t: float) -> bool:
        return False

    def on_end(self, metrics: RunMetrics) -> None:
        pass

    def close(self) -> None:
        pass


def quaternion_from_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """The (w, x, y, z) unit quaternion of Z-Y-X intrinsic roll, pitch, yaw (rad)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


class RecordingObserver(BaseObserver):
    """run.rrd (husky_sim.recording.rerun): the world and robot, the route (`route` events),
    plans (`plan` events), the road map (`map` events), state text (`state`, `skip`, `note`
    events), poses, commands, the cross-track error and the measurements. It asks the LiDAR
    for a sweep every CLOUD_PERIOD_S to log (seen by no one else)."""

    def __init__(self, path: Path | None, recording_id: str) -> None:
        from husky_sim.recording.rerun import RerunRecorder

        self.recorder = RerunRecorder(path, recording_id)

    def on_start(self, sim: Simulation, scenario: ScenarioConfig) -> None:
        from husky_sim.runner import robot_geometry

        self.recorder.log_world(sim.model, sim.data, sim.semantics)
        self.recorder.set_lidar_mount(np.array(robot_geometry(sim.model, scenario.sensors).lidar))

    def on_tick(
        self, t: float, tick: int, truth: GroundTruth, command: Twist, columns: dict[str, Any]
    ) -> None:
        recorder = self.recorder
        recorder.set_time(t, tick)
        quaternion = quaternion_from_euler(truth.roll, truth.pitch, truth.yaw)
        recorder.log_pose(truth.x, truth.y, truth.z, quaternion)
        recorder.log_command(command.v, command.w)
        xte = columns.get("xte")
        if xte is not None and math.isfinite(xte):
            recorder.log_scalar("plots/xte", xte)

    def on_measurement(self, name: str, measurement: Any) -> None:
        self.recorder.log_measurement(name, measurement)

    def on_event(self, event: Event) -> None:
        recorder = self.recorder
        if event.kind == "route" and event.data is not None:
            route = event.data
            recorder.log_route(route.waypoints, route.latitudes, route.longitudes)
        elif event.kind == "plan" and event.data is not None:
            from husky_sim.recording.plan_log import log_plan

            log_plan(recorder, event.data)
        elif event.kind == "map" and event.data is not None:
            recorder.log_osm(event.data)
        if event.text:
            recorder.log_text(event.text)

    def wants(self, sensor: str, t: float) -> bool:
        return sensor == "lidar" and self.recorder.wants_cloud(t)

    def close(self) -> None:
        self.recorder.close()


class PlanKeeper(BaseObserver):
    """Keeps the first `limit` plans' records whole (clouds and RRT trees, for figures) and the
    last route; the runner's own event list keeps plans without their clouds."""

    def __init__(self, limit: int) -> None:
        self.limit = limit
        self.plans: list[Any] = []
        self.route: Any = None

    def on_event(self, event: Event) -> None:
        if event.kind == "plan" and len(self.plans) < self.limit:
            self.plans.append(event.data)
        elif event.kind == "route":
            self.route = event.data
