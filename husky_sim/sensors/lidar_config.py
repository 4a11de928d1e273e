"""YAML section `lidar`: the ray-cast OS1-128's settings, importable without the ray machinery.

This module imports only the standard library, numpy and husky_sim.config / errors (no numba,
scipy, mujoco or open3d), so that loading and checking a scenario stays fast;
husky_sim.sensors.lidar re-exports `LidarConfig`.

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
from dataclasses import dataclass

import numpy as np

from husky_sim.config import constrained
from husky_sim.errors import InputError

BACKENDS = ("scene", "embree", "mujoco")


@dataclass(frozen=True)
class LidarConfig:
    """YAML section `lidar`. Angles are degrees in YAML, radians here."""

    enabled: bool = constrained(True)
    rate_hz: float = constrained(10.0, positive=True)  # 10 or 20 (OS1 modes)
    latency_s: float = constrained(0.0, nonnegative=True)
    site: str = constrained("lidar")
    columns: int = constrained(1024, positive=True)  # 512, 1024 or 2048
    beams: int = constrained(128, min=1, max=512)
    vertical_fov: tuple[float, float] = constrained(
        (math.radians(-22.5), math.radians(22.5)), unit="deg", min=-90.0, max=90.0
    )
    # Explicit beam altitude table (one per beam, any order); empty: uniform over vertical_fov.
    beam_altitudes: tuple[float, ...] = constrained((), unit="deg", min=-90.0, max=90.0)
    min_range_m: float = constrained(0.8, nonnegative=True)
    max_range_m: float = constrained(120.0, positive=True)
    range_noise_m: float = constrained(0.015, nonnegative=True)  # 1 sigma
    range_resolution_m: float = constrained(0.012, nonnegative=True)  # 0: no quantisation
    max_slope: float = constrained(math.radians(20.0), unit="deg", min=0.0, max=90.0)
    # Terrain slope of the `traversable` label at robot scale: the heightfield smoothed with a
    # Gaussian of this sigma (m) before its slope is taken; 0 takes each triangle's own slope.
    slope_scale_m: float = constrained(0.3, nonnegative=True)
    motion_distortion: bool = constrained(True)
    backend: str = constrained("scene", choices=BACKENDS)  # see the module docstring

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise InputError(
                f"backend: expected one of {', '.join(BACKENDS)}, got {self.backend!r}"
            )
        if self.backend == "embree":  # the former name of `scene`
            object.__setattr__(self, "backend", "scene")
        if self.rate_hz not in (10.0, 20.0):
            raise InputError(f"rate_hz: expected 10 or 20 (OS1 modes), got {self.rate_hz:g}")
        if self.columns not in (512, 1024, 2048):
            raise InputError(f"columns: expected 512, 1024 or 2048, got {self.columns}")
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

    def altitudes(self) -> np.ndarray:
        """Beam altitude angles (rad), ring 0 first (highest)."""
        if self.beam_altitudes:
            return np.sort(np.asarray(self.beam_altitudes, dtype=np.float64))[::-1].copy()
        return np.linspace(self.vertical_fov[1], self.vertical_fov[0], self.beams)
