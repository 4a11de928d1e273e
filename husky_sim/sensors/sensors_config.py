"""YAML section `sensors`: one subsection per sensor, importable without the sensors themselves.

Only the light config modules (no numba, open3d or the ray engine), so a scenario loads and is
checked fast; husky_sim.sensors.suite re-exports `SensorsConfig` and builds the sensors.
"""

from __future__ import annotations

from dataclasses import dataclass

from husky_sim.sensors.camera import CameraConfig
from husky_sim.sensors.gnss_config import GnssConfig
from husky_sim.sensors.imu import ImuConfig
from husky_sim.sensors.lidar_config import LidarConfig
from husky_sim.sensors.odometry import OdometryConfig


@dataclass(frozen=True)
class SensorsConfig:
    """YAML section `sensors`: GNSS 10 Hz, IMU 100 Hz, wheel odometry 50 Hz and LiDAR 10 Hz on;
    camera off."""

    gnss: GnssConfig = GnssConfig()
    imu: ImuConfig = ImuConfig()
    odometry: OdometryConfig = OdometryConfig()
    lidar: LidarConfig = LidarConfig()
    camera: CameraConfig = CameraConfig()
