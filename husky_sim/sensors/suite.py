"""The robot's sensor suite: one YAML section per sensor, scheduled on a Simulation.

`attach_sensors` builds the world's ray-casting scene once (shared by the LiDAR and the GNSS
sky-blockage model), creates each enabled sensor with its own child of the run's seed, and
registers it with the simulation loop at its rate and latency.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from husky_sim.sensors.camera import Camera
from husky_sim.sensors.gnss import Gnss
from husky_sim.sensors.imu import Imu
from husky_sim.sensors.lidar import Lidar
from husky_sim.sensors.odometry import WheelOdometry
from husky_sim.sensors.raycast import Raycaster
from husky_sim.sensors.sensors_config import SensorsConfig  # re-exported
from husky_sim.sim.simulation import Simulation

# Child-seed index per sensor: adding a sensor never changes another sensor's noise.
_STREAMS = {"gnss": 1, "imu": 2, "lidar": 3, "camera": 4, "odometry": 5}


@dataclass
class SensorSuite:
    """The sensors attached to one simulation, by name."""

    raycaster: Raycaster | None = None
    sensors: dict[str, object] = field(default_factory=dict)

    def close(self) -> None:
        camera = self.sensors.get("camera")
        if isinstance(camera, Camera):
            camera.close()


def sensor_rng(seed: int, name: str) -> np.random.Generator:
    """The independent noise stream of sensor `name` for a run seed."""
    return np.random.default_rng([seed, _STREAMS[name]])


def attach_sensors(sim: Simulation, config: SensorsConfig, seed: int) -> SensorSuite:
    """Create the enabled sensors and schedule them on `sim`."""
    suite = SensorSuite()
    if config.lidar.enabled or config.gnss.enabled:
        suite.raycaster = Raycaster.from_model(sim.model, sim.data, sim.semantics)
    # The odometry first: a fix and an odometry reading of the same instant arrive in that order,
    # so the position filter has rolled to the fix's stamp when the fix corrects it.
    if config.odometry.enabled:
        odometry = WheelOdometry(config.odometry, sim.model, sensor_rng(seed, "odometry"), sim.data)
        suite.sensors["odometry"] = odometry
        sim.add_sensor("odometry", odometry, config.odometry.rate_hz, config.odometry.latency_s)
    if config.gnss.enabled:
        gnss = Gnss(
            config.gnss,
            sim.model,
            sim.semantics,
            sim.frame,
            sensor_rng(seed, "gnss"),
            suite.raycaster,
        )
        suite.sensors["gnss"] = gnss
        sim.add_sensor("gnss", gnss, config.gnss.rate_hz, config.gnss.latency_s)
    if config.imu.enabled:
        imu = Imu(config.imu, sim.model, sensor_rng(seed, "imu"))
        suite.sensors["imu"] = imu
        sim.add_sensor("imu", imu, config.imu.rate_hz, config.imu.latency_s)
    if config.lidar.enabled:
        lidar = Lidar(
            config.lidar, sim.model, sim.semantics, sensor_rng(seed, "lidar"), suite.raycaster
        )
        suite.sensors["lidar"] = lidar
        sim.add_sensor("lidar", lidar, config.lidar.rate_hz, config.lidar.latency_s)
    if config.camera.enabled:
        camera = Camera(config.camera, sim.model)
        suite.sensors["camera"] = camera
        sim.add_sensor("camera", camera, config.camera.rate_hz, config.camera.latency_s)
    return suite
