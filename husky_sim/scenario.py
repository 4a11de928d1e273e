"""A scenario: world + robot + simulation settings + what to do, from one YAML file.

The world may be inline (a mapping) or a path to a world YAML relative to the scenario file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from husky_sim.config import constrained, from_mapping, load_yaml
from husky_sim.control.controllers import ControllerConfig
from husky_sim.control.heading import HeadingConfig
from husky_sim.courses.config import CourseConfig
from husky_sim.errors import InputError
from husky_sim.navigation.estimator import PositionConfig
from husky_sim.navigation.mission_config import MissionConfig, NavigatorConfig
from husky_sim.resources import worlds_dir
from husky_sim.sensors.sensors_config import SensorsConfig
from husky_sim.sim.husky import DriveConfig
from husky_sim.sim.simulation import SimulationConfig, StartPose
from husky_sim.sim.world_config import WorldConfig, load_world, world_from_mapping

WORLDS_DIR = worlds_dir()
DEFAULT_SCENARIO = WORLDS_DIR / "scenarios" / "obstacle_navigation.yaml"  # the headline


@dataclass(frozen=True)
class ScenarioConfig:
    """Everything one run needs.

    With a `mission` the robot drives its route closed-loop (sensors -> estimate -> controller);
    without one it follows `commands`, an open-loop schedule of [t (s), v (m/s), w (rad/s)] rows,
    each held until the next row's time.
    """

    name: str = "scenario"
    seed: int = constrained(0, nonnegative=True)
    duration: float = constrained(60.0, positive=True)  # s of simulated time before a timeout
    world: WorldConfig = WorldConfig()
    simulation: SimulationConfig = SimulationConfig()
    drive: DriveConfig = DriveConfig()
    start: StartPose = StartPose()
    commands: tuple[tuple[float, ...], ...] = ()
    mission: MissionConfig | None = None
    navigator: NavigatorConfig | None = None  # with a mission: plan around obstacles (Fig 8.6)
    controller: ControllerConfig = ControllerConfig()
    heading: HeadingConfig = HeadingConfig()
    position: PositionConfig = PositionConfig()
    sensors: SensorsConfig = SensorsConfig()
    # A procedural course (husky_sim.courses): its world, start and route replace the three.
    course: CourseConfig | None = None
    duration_from_course: bool = False  # set by the loader: `duration` is the course's
    base_dir: str = ""  # folder relative paths (route CSVs) resolve against; set by the loader

    def __post_init__(self) -> None:
        previous = -1.0
        for index, row in enumerate(self.commands):
            if len(row) != 3:
                raise InputError(f"commands[{index}]: expected [t, v, w], got {list(row)}")
            if row[0] < 0 or row[0] < previous:
                raise InputError(
                    f"commands[{index}].t: expected a time >= 0, not before the previous row, "
                    f"got {row[0]:g}"
                )
            previous = row[0]
        if self.navigator is not None and self.mission is None:
            raise InputError("navigator: needs a mission (the waypoints to navigate between)")
        if self.mission is not None and self.commands:
            raise InputError("commands: expected either a mission or open-loop commands, not both")
        tilt = self.sensors.lidar.mount_rpy
        if self.navigator is not None and tilt and any(abs(angle) > 1e-9 for angle in tilt):
            # SweepPerception turns sweeps into the world by the robot's yaw and the mount's
            # position only.
            shown = ", ".join(f"{math.degrees(angle):g}" for angle in tilt)
            raise InputError(
                f"sensors.lidar.mount_rpy: the navigator needs a level LiDAR facing forward "
                f"(empty or [0, 0, 0]), got [{shown}]"
            )
        if abs(self.controller.control_period - self.simulation.control_period) > 1e-9:
            raise InputError(
                f"controller.control_period: expected the simulation's control period "
                f"{self.simulation.control_period:g} s, got {self.controller.control_period:g}"
            )
        if not self.world.contains(self.start.x, self.start.y, margin=0.5):
            raise InputError(
                f"start: expected a pose inside the world {self.world.name!r}, "
                f"got [{self.start.x:g}, {self.start.y:g}]"
            )


def load_scenario(path: str | Path) -> ScenarioConfig:
    """Read and validate a scenario YAML file."""
    path = Path(path)
    mapping = load_yaml(path)
    return scenario_from_mapping(mapping, source=str(path), base_dir=path.parent)


def scenario_from_mapping(
    mapping: dict, source: str = "", base_dir: Path | None = None
) -> ScenarioConfig:
    """Build a ScenarioConfig; a `world:` string is a world YAML path relative to base_dir; a
    `course:` section generates the world, start and route (husky_sim.courses.scenario)."""
    mapping = dict(mapping)
    base_dir = base_dir or Path.cwd()
    if mapping.get("course") is not None:
        from husky_sim.courses.scenario import expand_course_section

        mapping = expand_course_section(mapping, source)
    world_value = mapping.get("world")
    if isinstance(world_value, str):
        world_path = Path(world_value)
        if not world_path.is_absolute():
            world_path = base_dir / world_path
        if not world_path.is_file():
            prefix = f"{source}: " if source else ""
            raise InputError(f"{prefix}world: file not found: {world_value}")
        mapping["world"] = load_world(world_path)
    elif isinstance(world_value, dict):
        mapping["world"] = world_from_mapping(
            world_value, source=source, where="world", base_dir=base_dir
        )
    mapping.setdefault("base_dir", str(base_dir))
    return from_mapping(ScenarioConfig, mapping, source=source)


def command_at(commands: tuple[tuple[float, ...], ...], t: float) -> tuple[float, float]:
    """The (v, w) of the schedule row in force at time t (zero before the first row)."""
    v, w = 0.0, 0.0
    for row_t, row_v, row_w in commands:
        if row_t > t + 1e-9:
            break
        v, w = row_v, row_w
    return v, w
