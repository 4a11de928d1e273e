"""The simulation loop: physics at its timestep, drive and sensors at their own rates.

`Simulation.step(twist)` advances one control period. Inside it the physics steps at
`timestep`; the skid-steer controller updates at its rate; each scheduled sensor samples at its
own period (a whole multiple of the timestep) and its measurement is delivered after its latency.
Contacts between robot geoms and obstacle geoms are counted as collision events (a new event
when the robot touches an obstacle it has not touched for COLLISION_GAP_S).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import mujoco
import numpy as np

from husky_sim.config import constrained
from husky_sim.errors import InputError
from husky_sim.geo import LocalFrame
from husky_sim.sim.husky import ROOT_BODY, DriveConfig, SkidSteerDrive
from husky_sim.sim.world import World
from husky_sim.types import Twist

SETTLE_TIME_S = 0.3  # physics run before t = 0 so that the wheels rest on the ground
# Contacts are checked every 10 physics steps (20 ms at the default step, with the 50 Hz drive
# update): a 73 kg robot bumping a static obstacle stays in contact far longer than that, and
# checking every step would cost more than the physics itself.
CONTACT_CHECK_STEPS = 10
COLLISION_GAP_S = 0.5  # s without contact before touching the same obstacle is a new event


@dataclass(frozen=True)
class SimulationConfig:
    """Physics timestep and control period (s); the period must be a multiple of the step."""

    timestep: float = constrained(0.002, positive=True, max=0.05)
    control_period: float = constrained(0.1, positive=True)

    def __post_init__(self) -> None:
        steps_per_period(self.control_period, self.timestep, "control_period")


@dataclass(frozen=True)
class StartPose:
    """Where the robot starts: local ENU metres and heading (deg in YAML, rad here)."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = constrained(0.0, unit="deg")


def steps_per_period(period: float, timestep: float, field_name: str) -> int:
    """Physics steps in `period`; InputError unless it is a whole multiple of `timestep`."""
    ratio = period / timestep
    steps = int(round(ratio))
    if steps < 1 or abs(ratio - steps) > 1e-6 * max(1.0, ratio):
        raise InputError(
            f"{field_name}: expected a whole multiple of the physics timestep {timestep:g} s, "
            f"got {period:g} s"
        )
    return steps


class Sensor(Protocol):
    """What the loop needs of a sensor: a sample method reading the current MjData. A sensor
    sampled on demand (`Simulation.set_demand`) may also have `skip(data)`, called at the
    times it is not sampled, to draw that sample's noise and so keep its stream in step."""

    def sample(self, data: mujoco.MjData) -> Any: ...


@dataclass
class _Scheduled:
    name: str
    sensor: Sensor
    period_steps: int
    latency_s: float
    pending: deque = field(default_factory=deque)
    wanted: Callable[[float], bool] | None = None  # cast only when wanted(t); None: always


@dataclass(frozen=True)
class GroundTruth:
    """The robot's true state at `t` (s): pose in the local ENU frame and WGS84, body rates."""

    t: float
    x: float
    y: float
    z: float
    roll: float
    pitch: float
    yaw: float
    latitude: float
    longitude: float
    v: float  # m/s, forward speed in the body frame
    w: float  # rad/s, yaw rate about the world z axis


@dataclass(frozen=True)
class CollisionEvent:
    """A robot geom started touching an obstacle geom."""

    t: float
    robot_geom: str
    obstacle_geom: str
    obstacle_class: str


def quat_to_euler(quat_wxyz: np.ndarray) -> tuple[float, float, float]:
    """Roll, pitch, yaw (rad, ZYX intrinsic) of a unit quaternion in MuJoCo's wxyz order."""
    w, x, y, z = (float(value) for value in quat_wxyz)
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


class Simulation:
    """One robot in one world, stepped headless."""

    def __init__(
        self,
        world: World,
        config: SimulationConfig | None = None,
        drive: DriveConfig | None = None,
        start: StartPose | None = None,
    ) -> None:
        self.world = world
        self.config = config or SimulationConfig()
        self.model, self.semantics = world.compile()
        self.model.opt.timestep = self.config.timestep
        self.data = mujoco.MjData(self.model)
        self.frame = LocalFrame(world.config.reference.latitude, world.config.reference.longitude)
        self.drive = SkidSteerDrive(drive or DriveConfig(), self.model)
        self.start = start or StartPose()
        self._steps_per_control = steps_per_period(
            self.config.control_period, self.config.timestep, "simulation.control_period"
        )
        self._steps_per_drive = max(1, int(round(self.drive.period_s / self.config.timestep)))
        self._root = self.model.body(ROOT_BODY).id
        self._free_qpos = self.model.jnt_qposadr[self.model.body_jntadr[self._root]]
        self._free_qvel = self.model.jnt_dofadr[self.model.body_jntadr[self._root]]
        self._is_robot = self.semantics.is_robot
        self._is_obstacle = self.semantics.is_obstacle
        self._sensors: list[_Scheduled] = []
        # Step periods of everything that interrupts the physics: drive, contacts, sensors.
        self._event_periods = {self._steps_per_drive, CONTACT_CHECK_STEPS}
        self._last_touch: dict[int, float] = {}  # obstacle geom id -> last contact time (s)
        self.collisions: list[CollisionEvent] = []
        self.step_count = 0
        self.reset()

    @property
    def time(self) -> float:
        """Simulation time (s) since the start."""
        return float(self.data.time)

    def reset(self) -> None:
        """Place the robot at the start pose, let it settle, and set t = 0."""
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key("home").id)
        x, y, yaw = self.start.x, self.start.y, self.start.yaw
        if not self.world.config.contains(x, y, margin=0.5):
            raise InputError(f"start: expected a pose inside the world, got [{x:g}, {y:g}]")
        reach = 0.6  # m, covers the wheel footprint
        probes = [(x + dx, y + dy) for dx in (-reach, 0, reach) for dy in (-reach, 0, reach)]
        ground = max(self.world.ground_height(px, py) for px, py in probes)
        qpos = self.data.qpos
        qpos[self._free_qpos : self._free_qpos + 3] = (x, y, ground + 0.01)
        qpos[self._free_qpos + 3 : self._free_qpos + 7] = (
            math.cos(yaw / 2),
            0,
            0,
            math.sin(yaw / 2),
        )
        self.data.ctrl[:] = 0.0
        mujoco.mj_step(
            self.model, self.data, nstep=int(round(SETTLE_TIME_S / self.config.timestep))
        )
        self.data.time = 0.0
        self.drive.reset()
        self.step_count = 0
        self._last_touch = {}
        self.collisions = []
        for scheduled in self._sensors:
            scheduled.pending.clear()
        mujoco.mj_forward(self.model, self.data)

    def add_sensor(self, name: str, sensor: Sensor, rate_hz: float, latency_s: float = 0.0) -> None:
        """Schedule `sensor.sample(data)` every 1/rate_hz s, delivered `latency_s` later."""
        period_steps = steps_per_period(
            1.0 / rate_hz, self.config.timestep, f"sensors.{name}.rate_hz"
        )
        self._sensors.append(_Scheduled(name, sensor, period_steps, latency_s))
        self._event_periods.add(period_steps)

    def set_demand(self, name: str, wanted: Callable[[float], bool] | None) -> None:
        """Sample sensor `name` only at its scheduled times t where wanted(t) (None: always).

        For a consumer that reads an expensive sensor rarely (the navigator and its LiDAR):
        a skipped sample costs only its `skip(data)` (when the sensor has one), which draws its
        noise, so the samples taken are bit for bit those of the full rate: what is skipped
        (what a recording also wants, say) changes nothing else.
        """
        for scheduled in self._sensors:
            if scheduled.name == name:
                scheduled.wanted = wanted
                return
        raise KeyError(f"no sensor named {name!r}")

    def step(self, twist: Twist) -> list[tuple[str, Any]]:
        """Advance one control period under `twist`; return the measurements delivered in it.

        Physics runs in `mj_step(nstep=...)` chunks between events (drive update, contact check,
        sensor sample), so the Python overhead does not grow with the physics rate.
        """
        delivered: list[tuple[str, Any]] = []
        end = self.step_count + self._steps_per_control
        while self.step_count < end:
            if self.step_count % self._steps_per_drive == 0:
                self.drive.apply(self.data, twist)
            gap = self._steps_to_next_event(end)
            mujoco.mj_step(self.model, self.data, nstep=gap)
            self.step_count += gap
            if self.step_count % CONTACT_CHECK_STEPS == 0 or self.step_count == end:
                self._check_contacts()
            for scheduled in self._sensors:
                if self.step_count % scheduled.period_steps == 0:
                    if scheduled.wanted is None or scheduled.wanted(self.time):
                        sample = scheduled.sensor.sample(self.data)
                        scheduled.pending.append((self.time + scheduled.latency_s, sample))
                    elif hasattr(scheduled.sensor, "skip"):
                        scheduled.sensor.skip(self.data)
                while scheduled.pending and scheduled.pending[0][0] <= self.time + 1e-9:
                    delivered.append((scheduled.name, scheduled.pending.popleft()[1]))
        return delivered

    def _steps_to_next_event(self, end: int) -> int:
        """Physics steps until the next drive update, contact check, sensor sample or `end`."""
        count = self.step_count
        following = min(count + period - count % period for period in self._event_periods)
        return max(1, min(following, end) - count)

    def _check_contacts(self) -> None:
        """Record a collision event when the robot touches an obstacle it has not touched in the
        last COLLISION_GAP_S (contacts flicker while the robot pushes against something)."""
        ncon = self.data.ncon
        if ncon == 0:
            return
        geoms = self.data.contact.geom[:ncon]
        first, second = geoms[:, 0], geoms[:, 1]
        hit = (self._is_robot[first] & self._is_obstacle[second]) | (
            self._is_robot[second] & self._is_obstacle[first]
        )
        if not hit.any():
            return
        now = self.time
        for a, b in geoms[hit]:
            robot, obstacle = (int(a), int(b)) if self._is_robot[a] else (int(b), int(a))
            last = self._last_touch.get(obstacle)
            if last is None or now - last > COLLISION_GAP_S:
                self.collisions.append(
                    CollisionEvent(
                        now,
                        self.model.geom(robot).name,
                        self.model.geom(obstacle).name,
                        self.semantics.class_name(obstacle),
                    )
                )
            self._last_touch[obstacle] = now

    def ground_truth(self) -> GroundTruth:
        """The robot's true pose and rates now."""
        qpos = self.data.qpos[self._free_qpos : self._free_qpos + 7]
        qvel = self.data.qvel[self._free_qvel : self._free_qvel + 6]
        roll, pitch, yaw = quat_to_euler(qpos[3:7])
        rotation = self.data.xmat[self._root].reshape(3, 3)
        forward = float(rotation[:, 0] @ qvel[0:3])
        yaw_rate = float((rotation @ qvel[3:6])[2])
        latitude, longitude = self.frame.to_latlon(qpos[0], qpos[1])
        return GroundTruth(
            t=self.time,
            x=float(qpos[0]),
            y=float(qpos[1]),
            z=float(qpos[2]),
            roll=roll,
            pitch=pitch,
            yaw=yaw,
            latitude=float(latitude),
            longitude=float(longitude),
            v=forward,
            w=yaw_rate,
        )
