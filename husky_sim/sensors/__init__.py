"""Sensors: GNSS-RTK, UM7 IMU, ray-cast Ouster OS1-128 LiDAR, offscreen camera.

Each sensor module holds a frozen config dataclass (a YAML section), the sensor class (built
with an explicit numpy Generator; `sample(data)` at the sensor's rate) and its measurement
dataclass named after the ROS message. Names are exported lazily so that
`husky_sim.sensors.camera.select_gl_backend()` can run before anything imports mujoco.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "Camera": "camera",
    "CameraConfig": "camera",
    "GlUnavailableError": "camera",
    "Image": "camera",
    "select_gl_backend": "camera",
    "FixStatus": "gnss",
    "Gnss": "gnss",
    "GnssConfig": "gnss",
    "NavSatFix": "gnss",
    "Imu": "imu",
    "ImuConfig": "imu",
    "ImuReading": "imu",
    "Lidar": "lidar",
    "LidarConfig": "lidar",
    "POINT_DTYPE": "lidar",
    "PointCloud": "lidar",
    "to_world": "lidar",
    "RayHits": "raycast",
    "Raycaster": "raycast",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    module = importlib.import_module(f"{__name__}.{_EXPORTS[name]}")
    return getattr(module, name)
