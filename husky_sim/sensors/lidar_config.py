"""YAML section `lidar`: the ray-cast LiDAR's settings, importable without the ray machinery.

This module imports only the standard library, numpy and husky_sim.config / errors /
sensors.lidar_models (no numba, scipy, mujoco or open3d), so that loading and checking a
scenario stays fast; husky_sim.sensors.lidar re-exports `LidarConfig`.

model: a named sensor (husky_sim.sensors.lidar_models: OS1-64, OS1-128 (default), OS0-128,
VLP-16, HDL-32E, HDL-64E). The model fills each of MODEL_FIELDS (beams, beam_altitudes,
vertical_fov, columns, rate_hz, min_range_m, max_range_m, range_noise_m, range_resolution_m)
that the YAML or the constructor leaves out; a value given explicitly wins
(`{model: VLP-16, max_range_m: 80}`). The rate and the columns are checked against the model's
modes (Ouster: 10 or 20 Hz, 512/1024/2048 columns, 2048 only at 10 Hz; Velodyne: 5-20 Hz, any
columns, by default 360 deg / the azimuth step at that rate).

How: those fields default to None ("the model's"); `__post_init__` replaces each None by the
model's value, so after construction no field is None and readers see plain numbers. The
names and values it filled in are kept in a hidden init-only variable (`_filled_by_model`, no
YAML key, not compared, not shown) that `dataclasses.replace` carries to the new instance: there
a field still equal to what the model filled in is the model's again, so
`replace(config, model="HDL-64E")` takes all of the HDL-64E's values but keeps what was given
explicitly, and `replace(config, columns=512)` makes the columns explicit. (A replaced value
equal to the one the old model filled in reads as the model's; pass it to the constructor to
pin it.) When beams or vertical_fov is explicit and beam_altitudes is not, the beams are spread
uniformly over vertical_fov rather than taken from the model's table.

mount_position / mount_rpy: the sensor's pose in the frame of the site's body (the Husky's
base: origin on the ground between the wheels at rest); empty keeps the MJCF `lidar` site
(0.2, 0, 0.70) and its orientation. lidar_models.apply_mount writes them into the model.

backend: how a sweep is cast.
- `scene` (default; `embree`, its former name, is accepted and read as `scene`): the world
  tessellated once into a triangle scene with exact planes (husky_sim.sensors.raycast), cast by
  the ray engine in use: the direct Embree binding, one part of the sweep per core, or Open3D's
  ray caster where the binding cannot load ($HUSKY_SIM_RAY_ENGINE, ray_engines).
- `mujoco`: every ray through `mujoco.mj_multiRay` on the live geom poses: exact primitives,
  moving bodies included, one thread, orders of magnitude slower: the reference.
"""

from __future__ import annotations

import math
from dataclasses import InitVar, dataclass
from typing import Any

import numpy as np

from husky_sim.config import constrained
from husky_sim.errors import InputError
from husky_sim.sensors.lidar_models import MODEL_NAMES, LidarModel, lidar_model

BACKENDS = ("scene", "embree", "mujoco")
# The fields a model fills in when they are not given (see the module docstring).
MODEL_FIELDS = (
    "rate_hz",
    "columns",
    "beams",
    "vertical_fov",
    "beam_altitudes",
    "min_range_m",
    "max_range_m",
    "range_noise_m",
    "range_resolution_m",
)
# The MJCF `lidar` site of assets/husky/husky.xml, in the base frame (m).
DEFAULT_MOUNT_POSITION = (0.2, 0.0, 0.70)
MOUNT_HEIGHT_RANGE_M = (0.2, 3.0)


@dataclass(frozen=True)
class LidarConfig:
    """YAML section `lidar`. Angles are degrees in YAML, radians here.

    None in the constructor means "the model's" (module docstring); no field is None after it.
    """

    enabled: bool = constrained(True)
    model: str = constrained("OS1-128", choices=MODEL_NAMES)  # lidar_models
    rate_hz: float | None = constrained(None, positive=True)  # Hz; the model's modes
    latency_s: float = constrained(0.0, nonnegative=True)
    site: str = constrained("lidar")
    columns: int | None = constrained(None, positive=True)  # per revolution
    beams: int | None = constrained(None, min=1, max=512)
    vertical_fov: tuple[float, float] | None = constrained(None, unit="deg", min=-90.0, max=90.0)
    # Beam altitude table (one per beam, any order); empty: uniform over vertical_fov.
    beam_altitudes: tuple[float, ...] | None = constrained(None, unit="deg", min=-90.0, max=90.0)
    min_range_m: float | None = constrained(None, nonnegative=True)
    max_range_m: float | None = constrained(None, positive=True)
    range_noise_m: float | None = constrained(None, nonnegative=True)  # 1 sigma
    range_resolution_m: float | None = constrained(None, nonnegative=True)  # 0: no quantisation
    # Fraction of the returns lost at random (absorbed, specular, below the detection threshold).
    dropout: float = constrained(0.0, min=0.0, max=0.9)
    # Tall grass's porosity: Beer-Lambert extinction coefficient (1/m) of a ray inside it.
    grass_extinction_per_m: float = constrained(3.0, positive=True)
    # Sensor pose in the site's body frame: [x, y, z] m and [roll, pitch, yaw] (deg in YAML,
    # extrinsic XYZ, lidar_models.apply_mount); empty: the MJCF site's.
    mount_position: tuple[float, ...] = constrained(())
    mount_rpy: tuple[float, ...] = constrained((), unit="deg")
    max_slope: float = constrained(math.radians(20.0), unit="deg", min=0.0, max=90.0)
    # Terrain slope of the `traversable` label at robot scale: the heightfield smoothed with a
    # Gaussian of this sigma (m) before its slope is taken; 0 takes each triangle's own slope.
    slope_scale_m: float = constrained(0.3, nonnegative=True)
    motion_distortion: bool = constrained(True)
    backend: str = constrained("scene", choices=BACKENDS)  # see the module docstring
    # What the model filled in last time, carried by dataclasses.replace (module docstring).
    _filled_by_model: InitVar[tuple[tuple[str, Any], ...]] = ()

    def __post_init__(self, _filled_by_model: tuple[tuple[str, Any], ...]) -> None:
        if self.backend not in BACKENDS:
            raise InputError(
                f"backend: expected one of {', '.join(BACKENDS)}, got {self.backend!r}"
            )
        if self.backend == "embree":  # the former name of `scene`
            object.__setattr__(self, "backend", "scene")
        sensor = lidar_model(self.model)
        self._fill_from(sensor, _filled_by_model)
        sensor.check_rate(self.rate_hz)
        sensor.check_columns(self.columns, self.rate_hz)
        if self.vertical_fov[0] >= self.vertical_fov[1]:
            low, high = (math.degrees(angle) for angle in self.vertical_fov)
            raise InputError(f"vertical_fov: expected [lower, upper], got [{low:g}, {high:g}]")
        if self.beam_altitudes and len(self.beam_altitudes) != self.beams:
            raise InputError(
                f"beam_altitudes: expected {self.beams} angles (beams), "
                f"got {len(self.beam_altitudes)}"
            )
        if self.max_range_m <= self.min_range_m:
            raise InputError(
                f"max_range_m: expected more than min_range_m ({self.min_range_m:g}), "
                f"got {self.max_range_m:g}"
            )
        if not 0.0 <= self.dropout <= 0.9:
            raise InputError(f"dropout: expected a fraction in [0, 0.9], got {self.dropout:g}")
        if not self.grass_extinction_per_m > 0.0:
            raise InputError(
                f"grass_extinction_per_m: expected a positive number, "
                f"got {self.grass_extinction_per_m:g}"
            )
        _check_mount(self.mount_position, self.mount_rpy)

    def _fill_from(self, sensor: LidarModel, previous: tuple[tuple[str, Any], ...]) -> None:
        """Replace every None of MODEL_FIELDS by the model's value; remember what was filled."""
        for name, value in previous:  # carried over by dataclasses.replace, unchanged
            if getattr(self, name) == value:
                object.__setattr__(self, name, None)
        given = {name for name in MODEL_FIELDS if getattr(self, name) is not None}
        uniform = bool({"beams", "vertical_fov"} & given) and "beam_altitudes" not in given
        low, high = sensor.vertical_fov_deg
        rate_hz = self.rate_hz if self.rate_hz is not None else sensor.default_rate_hz
        values = {
            "rate_hz": sensor.default_rate_hz,
            "columns": sensor.default_columns(rate_hz),
            "beams": sensor.beams,
            "vertical_fov": (math.radians(low), math.radians(high)),
            "beam_altitudes": ()
            if uniform
            else tuple(math.radians(angle) for angle in sensor.beam_altitudes_deg),
            "min_range_m": sensor.min_range_m,
            "max_range_m": sensor.max_range_m,
            "range_noise_m": sensor.range_noise_m,
            "range_resolution_m": sensor.range_resolution_m,
        }
        filled = tuple((name, values[name]) for name in MODEL_FIELDS if name not in given)
        for name, value in filled:
            object.__setattr__(self, name, value)
        object.__setattr__(self, "_filled_by_model", filled)

    @property
    def mount_height_m(self) -> float:
        """The sensor's z (m) in the base frame: its height above flat ground at rest."""
        return (self.mount_position or DEFAULT_MOUNT_POSITION)[2]

    def altitudes(self) -> np.ndarray:
        """Beam altitude angles (rad), ring 0 first (highest)."""
        if self.beam_altitudes:
            return np.sort(np.asarray(self.beam_altitudes, dtype=np.float64))[::-1].copy()
        return np.linspace(self.vertical_fov[1], self.vertical_fov[0], self.beams)


def _check_mount(position: tuple[float, ...], rpy: tuple[float, ...]) -> None:
    """InputError naming mount_position / mount_rpy: 3 finite values, z within the mast range."""
    for name, values in (("mount_position", position), ("mount_rpy", rpy)):
        if values and (len(values) != 3 or not all(math.isfinite(v) for v in values)):
            shown = ", ".join(f"{value:g}" for value in values)
            raise InputError(f"{name}: expected [] or 3 finite numbers, got [{shown}]")
    low, high = MOUNT_HEIGHT_RANGE_M
    if position and not low <= position[2] <= high:
        raise InputError(
            f"mount_position: expected z in [{low:g}, {high:g}] m, got {position[2]:g}"
        )
