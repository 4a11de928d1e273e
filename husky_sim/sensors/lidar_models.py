"""Named spinning-LiDAR models (beam tables from the datasheets) and the sensor's mount pose.

`lidar_model(name)` gives a frozen `LidarModel`: the published beam layout, the rates and
columns per revolution the sensor can run, its range window and range noise. `LidarConfig`
(husky_sim.sensors.lidar_config, YAML section `lidar`, key `model`) takes every such value
from the model unless the scenario gives it explicitly.

Columns per revolution: an Ouster fires a fixed number of columns (512, 1024 or 2048) at 10 or
20 Hz (2048 only at 10 Hz). A Velodyne fires one column per firing cycle, so its azimuth step
grows with the spin rate (5-20 Hz): step = rate * `azimuth_step_deg_per_hz`, columns = 360 /
step (VLP-16 at 10 Hz: 0.2 deg, 1800 columns).

Range noise: the datasheet's range accuracy (a +-figure) taken as the 1-sigma of a Gaussian.

`apply_mount(model, config)` moves the config's MJCF site (the sensor frame, x forward, z up)
to `mount_position` / `mount_rpy`, given in the frame of the site's body (for the Husky's
`lidar` site: the base, origin on the ground between the wheels at rest, x forward, z up).
Angles: roll, pitch, yaw applied about the fixed body axes x, then y, then z (extrinsic XYZ),
so R = Rz(yaw) Ry(pitch) Rx(roll).

This module imports only the standard library and numpy; mujoco is imported by `apply_mount`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from husky_sim.errors import InputError

if TYPE_CHECKING:
    import mujoco

    from husky_sim.sensors.lidar_config import LidarConfig


@dataclass(frozen=True)
class LidarModel:
    """One spinning LiDAR as its datasheet describes it. Angles in degrees, ranges in metres."""

    name: str
    beams: int
    # Beam elevations as published (any order, e.g. a Velodyne's laser-id order); empty: uniform
    # over vertical_fov_deg (Ouster's uniform beam spacing).
    beam_altitudes_deg: tuple[float, ...]
    vertical_fov_deg: tuple[float, float]  # [lowest, highest] beam elevation
    rate_range_hz: tuple[float, float]  # spin rates the sensor accepts, inclusive
    rate_modes_hz: tuple[float, ...]  # the discrete rates allowed within it; empty: any
    default_rate_hz: float
    columns_allowed: tuple[int, ...]  # columns per revolution; empty: any >= 1
    standard_columns: int  # default columns per revolution where they do not follow the rate
    # (columns, highest rate in Hz) pairs: modes that run only up to that rate (OS1 2048 x 10)
    columns_rate_limits: tuple[tuple[int, float], ...]
    azimuth_step_deg_per_hz: float  # > 0: columns follow the rate (Velodyne), see module doc
    min_range_m: float
    max_range_m: float
    range_noise_m: float  # 1 sigma
    range_resolution_m: float
    source: str  # where the numbers come from

    def altitudes_deg(self) -> np.ndarray:
        """Beam elevations (deg), sorted so that ring 0 is the highest."""
        if self.beam_altitudes_deg:
            return np.sort(np.asarray(self.beam_altitudes_deg, dtype=np.float64))[::-1].copy()
        return np.linspace(self.vertical_fov_deg[1], self.vertical_fov_deg[0], self.beams)

    def default_columns(self, rate_hz: float | None = None) -> int:
        """Columns per revolution at `rate_hz` (Hz; None: the default rate) when the scenario
        does not name them."""
        rate_hz = self.default_rate_hz if rate_hz is None else rate_hz
        if self.azimuth_step_deg_per_hz > 0.0:
            return round(360.0 / (self.azimuth_step_deg_per_hz * rate_hz))
        return self.standard_columns

    def check_rate(self, rate_hz: float) -> None:
        """InputError naming `rate_hz` when the sensor cannot spin at `rate_hz` (Hz)."""
        low, high = self.rate_range_hz
        if self.rate_modes_hz:
            if rate_hz not in self.rate_modes_hz:
                modes = " or ".join(f"{mode:g}" for mode in self.rate_modes_hz)
                raise InputError(f"rate_hz: expected {modes} ({self.name} modes), got {rate_hz:g}")
        elif not low <= rate_hz <= high:
            raise InputError(
                f"rate_hz: expected {low:g} to {high:g} Hz ({self.name}), got {rate_hz:g}"
            )

    def check_columns(self, columns: int, rate_hz: float) -> None:
        """InputError naming `columns` when the sensor has no such mode at `rate_hz` (Hz)."""
        if self.columns_allowed and columns not in self.columns_allowed:
            allowed = ", ".join(str(count) for count in self.columns_allowed)
            raise InputError(f"columns: expected one of {allowed} ({self.name}), got {columns}")
        for limited, highest_hz in self.columns_rate_limits:
            if columns == limited and rate_hz > highest_hz:
                raise InputError(
                    f"columns: {columns} runs only up to {highest_hz:g} Hz ({self.name}), "
                    f"got {columns} at {rate_hz:g} Hz"
                )
        if columns < 1:
            raise InputError(f"columns: expected at least 1, got {columns}")


def _ouster(name: str, beams: int, half_fov_deg: float, **ranges: float) -> LidarModel:
    return LidarModel(
        name=name,
        beams=beams,
        beam_altitudes_deg=(),
        vertical_fov_deg=(-half_fov_deg, half_fov_deg),
        rate_range_hz=(10.0, 20.0),
        rate_modes_hz=(10.0, 20.0),
        default_rate_hz=10.0,
        columns_allowed=(512, 1024, 2048),
        standard_columns=1024,
        columns_rate_limits=((2048, 10.0),),
        azimuth_step_deg_per_hz=0.0,
        **ranges,  # type: ignore[arg-type]
    )


def _velodyne(name: str, altitudes: tuple[float, ...], **values: float | str) -> LidarModel:
    return LidarModel(
        name=name,
        beams=len(altitudes),
        beam_altitudes_deg=altitudes,
        vertical_fov_deg=(min(altitudes), max(altitudes)),
        rate_range_hz=(5.0, 20.0),
        rate_modes_hz=(),
        default_rate_hz=10.0,
        columns_allowed=(),
        standard_columns=0,
        columns_rate_limits=(),
        **values,  # type: ignore[arg-type]
    )


_OUSTER_SOURCE = (
    "Ouster OS1 datasheet: 0.8-120 m (80 % target), range resolution 1.2 cm, repeatability "
    "1.5 cm 1 sigma, 512/1024/2048 x 10 Hz, 512/1024 x 20 Hz; OS1 Rev 6+: 45 deg uniform"
)
# fmt: off
_MODELS: tuple[LidarModel, ...] = (
    # Ouster OS1-64 (Rev 6+): 64 beams uniform over +-22.5 deg (older revisions: +-16.6 deg).
    _ouster(
        "OS1-64", 64, 22.5, min_range_m=0.8, max_range_m=120.0, range_noise_m=0.015,
        range_resolution_m=0.012, source=_OUSTER_SOURCE,
    ),
    # Ouster OS1-128: the project's original sensor, equal to LidarConfig's former defaults.
    _ouster(
        "OS1-128", 128, 22.5, min_range_m=0.8, max_range_m=120.0, range_noise_m=0.015,
        range_resolution_m=0.012, source=_OUSTER_SOURCE,
    ),
    # Ouster OS0-128: 90 deg (+-45) uniform, 50 m (80 % target), 0.3 m minimum range,
    # 1.5 cm 1 sigma, 0.1 cm resolution (OS0 Rev 6 datasheet figures).
    _ouster(
        "OS0-128", 128, 45.0, min_range_m=0.3, max_range_m=50.0, range_noise_m=0.015,
        range_resolution_m=0.001,
        source="Ouster OS0 datasheet: 90 deg uniform, 0.3-50 m, 1.5 cm 1 sigma, 0.1 cm steps",
    ),
    # Velodyne VLP-16 user manual 63-9243: lasers -15..+15 deg in 2 deg steps (laser-id order
    # below), 100 m, +-3 cm, 300-1200 RPM (5-20 Hz) with 0.1-0.4 deg azimuth steps (0.2 deg
    # at 10 Hz), distances in 2 mm units; 0.4 m: the velodyne_pointcloud driver's min_range.
    _velodyne(
        "VLP-16",
        (-15.0, 1.0, -13.0, 3.0, -11.0, 5.0, -9.0, 7.0, -7.0, 9.0, -5.0, 11.0, -3.0, 13.0,
         -1.0, 15.0),
        azimuth_step_deg_per_hz=0.02, min_range_m=0.4, max_range_m=100.0, range_noise_m=0.03,
        range_resolution_m=0.002,
        source="Velodyne VLP-16 manual 63-9243: +-15 deg / 2 deg, 100 m, +-3 cm, 5-20 Hz",
    ),
    # Velodyne HDL-32E user manual (firing-order table): -30.67..+10.67 deg, 1.33 deg apart
    # (DSR order below); 80-100 m, +-2 cm, 5-20 Hz; one firing cycle per 46.08 us, so the
    # azimuth step is 360 * 46.08e-6 deg per Hz (0.08-0.33 deg); returns under ~1 m ignored;
    # distances to the nearest 0.2 cm.
    _velodyne(
        "HDL-32E",
        (-30.67, -9.33, -29.33, -8.00, -28.00, -6.66, -26.66, -5.33, -25.33, -4.00, -24.00,
         -2.67, -22.67, -1.33, -21.33, 0.00, -20.00, 1.33, -18.67, 2.67, -17.33, 4.00, -16.00,
         5.33, -14.67, 6.67, -13.33, 8.00, -12.00, 9.33, -10.67, 10.67),
        azimuth_step_deg_per_hz=360.0 * 46.08e-6, min_range_m=1.0, max_range_m=100.0,
        range_noise_m=0.02, range_resolution_m=0.002,
        source="Velodyne HDL-32E manual: -30.67..+10.67 deg / 1.33 deg, 100 m, +-2 cm, 5-20 Hz",
    ),
    # Velodyne HDL-64E S2/S3 manuals: upper block 32 lasers +2..-8.33 deg at 1/3 deg, lower
    # block 32 lasers -8.83..-24.33 deg at 1/2 deg (nominal; the datasheet quotes +2..-24.9,
    # 26.9 deg, over calibrated units); 120 m, < 2 cm, 5-20 Hz with 0.1728 deg at 10 Hz
    # (~2083 columns); 0.9 m: the velodyne_pointcloud driver's min_range.
    _velodyne(
        "HDL-64E",
        tuple(round(2.0 - index / 3.0, 2) for index in range(32))
        + tuple(round(-8.83 - 0.5 * index, 2) for index in range(32)),
        azimuth_step_deg_per_hz=0.01728, min_range_m=0.9, max_range_m=120.0,
        range_noise_m=0.02, range_resolution_m=0.002,
        source="Velodyne HDL-64E S2/S3 manuals: +2..-24.33 deg in two blocks, 120 m, <2 cm",
    ),
)
# fmt: on

MODEL_NAMES: tuple[str, ...] = tuple(model.name for model in _MODELS)


def lidar_model(name: str) -> LidarModel:
    """The model called `name` (one of MODEL_NAMES); InputError naming `model` otherwise."""
    for model in _MODELS:
        if model.name == name:
            return model
    raise InputError(f"model: unknown LiDAR model {name!r} (known: {', '.join(MODEL_NAMES)})")


def rpy_to_quaternion(rpy: tuple[float, ...]) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of roll, pitch, yaw (rad) about fixed x, y, z (extrinsic)."""
    roll, pitch, yaw = (0.5 * angle for angle in rpy)
    about_x = np.array([math.cos(roll), math.sin(roll), 0.0, 0.0])
    about_y = np.array([math.cos(pitch), 0.0, math.sin(pitch), 0.0])
    about_z = np.array([math.cos(yaw), 0.0, 0.0, math.sin(yaw)])
    return _multiply(about_z, _multiply(about_y, about_x))


def _multiply(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Hamilton product of two (w, x, y, z) quaternions."""
    w1, x1, y1, z1 = left
    w2, x2, y2, z2 = right
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def apply_mount(model: mujoco.MjModel, config: LidarConfig) -> None:
    """Put the config's site at mount_position (m) / mount_rpy (rad) in its body's frame.

    Sets `model.site_pos` / `model.site_quat` in place; an empty mount field keeps the MJCF
    value, so both empty change nothing. Idempotent: calling it twice gives the same pose.
    The robot's geoms (the visual housing included) stay where they are.
    """
    if not config.mount_position and not config.mount_rpy:
        return
    import mujoco

    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, config.site)
    if site < 0:
        raise InputError(f"site: no site named {config.site!r} in the model")
    if config.mount_position:
        model.site_pos[site] = config.mount_position
    if config.mount_rpy:
        model.site_quat[site] = rpy_to_quaternion(config.mount_rpy)
    # The compiler marks a site that shares its body's rotation (or pose) so that kinematics
    # skips site_quat (site_pos); the moved site has a frame of its own.
    model.site_sameframe[site] = mujoco.mjtSameFrame.mjSAMEFRAME_NONE
