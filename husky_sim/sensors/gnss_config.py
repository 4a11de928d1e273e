"""YAML section `gnss`: the TS100 receiver's settings, importable without the ray machinery.

Only the standard library and husky_sim.config / errors (no numba, mujoco or the ray engine), so
that loading a scenario stays fast; husky_sim.sensors.gnss re-exports `GnssConfig` and states
the error model the figures feed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from husky_sim.config import constrained
from husky_sim.errors import InputError


@dataclass(frozen=True)
class GnssConfig:
    """YAML section `gnss`. RMS figures are horizontal DRMS in metres."""

    enabled: bool = constrained(True)
    rate_hz: float = constrained(10.0, positive=True, max=10.0)
    latency_s: float = constrained(0.0, nonnegative=True)
    site: str = constrained("gnss_antenna")
    corrections: str = constrained("rtk", choices=("rtk", "dgps", "none"))
    base_position_m: tuple[float, float, float] = constrained((0.0, 0.0, 0.0))  # local ENU
    base_range_m: float = constrained(1500.0, positive=True)
    reference_altitude_m: float = constrained(0.0)  # altitude of local z = 0
    sps_rms_m: float = constrained(1.5, positive=True)
    dgps_rms_m: float = constrained(0.4, positive=True)
    rtk_float_rms_m: float = constrained(0.2, positive=True)
    rtk_fixed_rms_m: float = constrained(0.01, positive=True)
    rtk_ppm: float = constrained(1.0, nonnegative=True)  # of the distance to the base
    vertical_factor: float = constrained(1.7, positive=True)
    correlated_share: float = constrained(0.7, min=0.0, max=1.0)  # of the error variance
    correlation_time_s: float = constrained(30.0, positive=True)
    elevation_mask: float = constrained(math.radians(15.0), unit="deg", min=0.0, max=89.0)
    sky_azimuths: int = constrained(24, min=4)
    sky_elevations: int = constrained(4, min=1)
    sky_ray_length_m: float = constrained(300.0, positive=True)
    max_blocked_share: float = constrained(0.3, min=0.0, max=1.0)  # above: RTK fixed -> float
    no_fix_blocked_share: float = constrained(0.9, min=0.0, max=1.0)  # above: no fix
    reacquire_s: float = constrained(10.0, nonnegative=True)
    multipath_m: float = constrained(0.5, nonnegative=True)  # bias RMS with the sky all blocked
    multipath_time_s: float = constrained(60.0, positive=True)
    outages: tuple[tuple[float, float], ...] = constrained(())  # [[t0, t1], ...] s, NO_FIX

    def __post_init__(self) -> None:
        for index, (start, stop) in enumerate(self.outages):
            if not (math.isfinite(start) and math.isfinite(stop) and stop > start):
                raise InputError(
                    f"outages[{index}]: expected [t0, t1] with t1 > t0, got [{start:g}, {stop:g}]"
                )
        if self.no_fix_blocked_share < self.max_blocked_share:
            raise InputError(
                f"no_fix_blocked_share: expected >= max_blocked_share "
                f"({self.max_blocked_share:g}), got {self.no_fix_blocked_share:g}"
            )
