"""The interface between a run and the robot's brain.

A run is a **runner** (husky_sim.runner: the simulation, the sensor suite, the pose estimator,
the observers such as the rerun recorder, and the metrics) driving a **policy**: the open-loop
schedule, the waypoint mission, the obstacle navigator, or a user's own. A policy never sees
the simulator. It gets a `PolicyContext` once (the scenario, the robot's mounts read from the
model's sites, the local frame) and, every control tick, an `Observation` (the time, the pose
estimate, the latest measurement of each sensor); it answers an `Action` (a Twist, the events
worth recording, and whether its mission is over).

Policies are pure: this module and the policies import nothing from MuJoCo or husky_sim.sim,
so they run, and are tested, on synthetic observations.

Frames: local ENU metres (x east, y north), yaw counter-clockwise from east (rad); mounts are in
the robot's base frame (x forward, y left, z up, origin at the base body).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

from husky_sim.types import Twist

if TYPE_CHECKING:
    from husky_sim.geo import LocalFrame
    from husky_sim.scenario import ScenarioConfig


# The Husky A200's footprint (m, base frame: back, front, right, left; x forward, y left): the
# extent of its colliding geoms, as the runner reads it from the model (runner.robot_geometry).
HUSKY_FOOTPRINT = (-0.495, 0.495, -0.332, 0.332)


@dataclass(frozen=True)
class RobotGeometry:
    """Where the sensors sit on the robot: positions (m) of the configured sites in the base
    body's frame, read from the compiled model at its initial pose (the one source); and the
    footprint of its colliding geoms (back, front, right, left, m, base frame)."""

    lidar: tuple[float, float, float]
    gnss_antenna: tuple[float, float, float]
    imu: tuple[float, float, float]
    footprint: tuple[float, float, float, float] = HUSKY_FOOTPRINT


@dataclass(frozen=True)
class PolicyContext:
    """What a policy knows before the first tick."""

    scenario: ScenarioConfig
    geometry: RobotGeometry
    frame: LocalFrame
    control_period_s: float


@dataclass(frozen=True)
class Estimate:
    """What the robot believes of its pose: the body centre (x, y m; husky_sim.navigation.
    estimator: GNSS fixes moved from the antenna, rolled on by the wheel odometry) and the
    heading estimate (yaw rad). fix_time: stamp (s) of the latest fix; -inf before the
    first. position_std: how far off the position may be (m, RMS radius: the fix's stated
    accuracy, or the position filter's own once it runs; 0 when unknown)."""

    x: float = math.nan
    y: float = math.nan
    yaw: float = 0.0
    fix_time: float = -math.inf
    position_std: float = 0.0

    def valid(self, now: float, timeout_s: float) -> bool:
        """A position is known and its fix is at most timeout_s old."""
        return math.isfinite(self.x) and now - self.fix_time <= timeout_s + 1e-9


@dataclass(frozen=True)
class Observation:
    """One control tick's view. latest: sensor name -> its latest measurement (gnss NavSatFix,
    imu ImuReading, lidar PointCloud, camera Image); fresh: the sensors whose measurement
    arrived since the previous tick. Only measurements the policy asked for (`Policy.wants`)
    ever reach it, so what observers record never changes what it sees."""

    t: float
    estimate: Estimate
    latest: Mapping[str, Any] = field(default_factory=dict)
    fresh: frozenset[str] = frozenset()


@dataclass(frozen=True)
class Event:
    """Something worth recording. kind: `state` (a state change, text), `route` (data: the
    Route being followed), `plan` (data: a navigation PlanRecord), `skip` (a skipped
    waypoint), `map` (data: an OsmMap to show), `note`. t: simulated seconds."""

    t: float
    kind: str
    text: str = ""
    data: Any = None


@dataclass(frozen=True)
class Action:
    """A policy's answer: the command (clipped to the drive's limits by the runner), the events
    of this tick, and done (the mission is over: the run ends after this tick)."""

    twist: Twist = Twist()
    events: tuple[Event, ...] = ()
    done: bool = False


@runtime_checkable
class Policy(Protocol):
    """The robot's brain. The runner calls reset once, then act every control tick."""

    def reset(self, context: PolicyContext) -> None:
        """Before the first tick (a policy object may be reused for another run)."""
        ...

    def act(self, observation: Observation) -> Action:
        """The command for the next control period."""
        ...

    def wants(self, sensor: str, t: float) -> bool:
        """Whether the measurement of `sensor` stamped at t is needed (on-demand sensors, e.g.
        the LiDAR with navigator.lidar_on_demand); False ones are not delivered."""
        ...

    def outcome(self) -> dict[str, Any]:
        """The policy's part of the run's metrics (RunMetrics field names: waypoints_total,
        waypoints_reached, skips, plans, ...) once the run is over. `success` and `reason`
        given here override the runner's when the run ended by the policy's done or by the
        timeout (e.g. a mission that ended with false skips), never a collision, being stuck or
        an interruption."""
        ...

    def score(self, x: float, y: float) -> dict[str, float]:
        """Trajectory columns scored against the ground-truth body position (x, y m): e.g.
        the cross-track error of the current segment and its target index. Called after act;
        it must not change what the policy does."""
        ...


class BasePolicy:
    """Defaults for the optional parts of a Policy: every sensor wanted, nothing to report.
    Subclasses implement act (and usually reset, calling super().reset)."""

    context: PolicyContext | None = None

    def reset(self, context: PolicyContext) -> None:
        self.context = context

    def act(self, observation: Observation) -> Action:  # pragma: no cover - abstract
        raise NotImplementedError

    def wants(self, sensor: str, t: float) -> bool:
        return True

    def outcome(self) -> dict[str, Any]:
        return {}

    def score(self, x: float, y: float) -> dict[str, float]:
        return {}
