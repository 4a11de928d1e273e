"""The LiDAR sweep as data: the point layout (`POINT_DTYPE`) and one sweep (`PointCloud`).

Kept apart from the ray-casting sensor (husky_sim.sensors.lidar, which re-exports both) so that
what reads sweeps (the navigator, its tests with synthetic clouds, the classifiers) imports
neither MuJoCo nor the ray engine.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["POINT_DTYPE", "PointCloud"]

POINT_DTYPE = np.dtype(
    [
        ("x", np.float32),  # m, sensor frame at the point's firing time
        ("y", np.float32),
        ("z", np.float32),
        ("range", np.float32),  # m, measured (noisy, quantised)
        ("ring", np.uint16),  # beam index, 0 = highest
        ("column", np.uint16),  # firing column, 0 .. columns - 1
        ("t", np.float32),  # s from the start of the sweep
        ("intensity", np.float32),  # 0..1, reflectivity of the class times cos(incidence)
        ("label", np.int16),  # semantic class id of the geom hit (semantics.CLASS_NAMES)
        ("traversable", np.bool_),  # ground truth: traversable geom and slope below the limit
        ("geom", np.int32),  # MuJoCo geom id hit
    ]
)


@dataclass(frozen=True)
class PointCloud:
    """One sweep (like sensor_msgs/PointCloud2 from the Ouster driver), valid returns only.

    points: structured array of POINT_DTYPE, in firing order (column by column, each column
    ring 0 first). sensor_position (3,) m and sensor_rotation (3, 3)
    (world-from-sensor) are the pose of the `lidar` site at `stamp` (s, end of the sweep).
    """

    stamp: float
    points: np.ndarray
    sensor_position: np.ndarray
    sensor_rotation: np.ndarray
    beams: int
    columns: int
    sweep_period_s: float
    frame_id: str = "lidar"

    def xyz(self) -> np.ndarray:
        """Point coordinates (N, 3) float64, sensor frame."""
        return np.stack((self.points["x"], self.points["y"], self.points["z"]), axis=1).astype(
            np.float64
        )

    def sensor_quaternion(self) -> np.ndarray:
        """Sensor orientation at `stamp` as a (w, x, y, z) unit quaternion, world frame."""
        import mujoco  # only here: reading a cloud never needs it

        quaternion = np.zeros(4)
        mujoco.mju_mat2Quat(quaternion, np.ascontiguousarray(self.sensor_rotation).ravel())
        return quaternion
