"""Harxon TS100 GNSS receiver with RTK corrections from a base station -> `NavSatFix`.

Error model (local ENU, metres): per fix mode a horizontal RMS (DRMS, i.e. sqrt(E[de^2+dn^2]))
from the TS100 sheet, vertical RMS = vertical_factor x horizontal RMS, split into white noise and
a first-order Gauss-Markov part (correlation time `correlation_time_s`) so consecutive fixes
wander like a receiver's instead of jittering independently. RTK fixed adds 1 ppm of the distance
to the base station.

Mode logic, per fix: scheduled outages give NO_FIX; RTK needs `corrections: rtk` and the base
within `base_range_m` (beyond: DGPS, or SPS without corrections). Sky blockage is the share of
a fixed fan of rays from the antenna (above the elevation mask) that hit a world geom: above
`max_blocked_share` RTK fixed drops to float and a multipath bias grows with the blocked share;
above `no_fix_blocked_share` there is no fix. RTK fixed returns only after the sky (and the
signal) has been clear for `reacquire_s`.

The sky rays are cast only against the shapes that one of them can reach within
`sky_ray_length_m` (`SkyScene`): the same first hits within that length, so the same shares.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from enum import IntEnum

import mujoco
import numpy as np

from husky_sim.errors import InputError
from husky_sim.geo import LocalFrame
from husky_sim.sensors import primitives
from husky_sim.sensors.gnss_config import GnssConfig  # re-exported
from husky_sim.sensors.raycast import Raycaster
from husky_sim.sim.semantics import GeomSemantics


class FixStatus(IntEnum):
    """Fix quality, ordered worst to best (compare with <, >=)."""

    NO_FIX = 0
    SPS = 1
    DGPS = 2
    RTK_FLOAT = 3
    RTK_FIXED = 4


@dataclass(frozen=True)
class NavSatFix:
    """One fix (like sensor_msgs/NavSatFix), plus the same noisy position in the local frame.

    latitude/longitude in degrees (WGS84), altitude and x, y, z in metres (x, y, z: local ENU
    about the scenario reference); all NaN when status is NO_FIX. position_covariance: 3x3 ENU,
    m^2, the receiver's own error estimate. sky_blocked_share: share of sky rays blocked.
    """

    stamp: float
    latitude: float
    longitude: float
    altitude: float
    status: FixStatus
    position_covariance: np.ndarray
    x: float
    y: float
    z: float
    sky_blocked_share: float
    frame_id: str = "gnss_antenna"


class Gnss:
    """GNSS receiver at the `gnss_antenna` site; `sample(data)` returns the fix at data.time."""

    def __init__(
        self,
        config: GnssConfig,
        model: mujoco.MjModel,
        semantics: GeomSemantics,
        frame: LocalFrame,
        rng: np.random.Generator,
        raycaster: Raycaster | None,
    ) -> None:
        """raycaster: the world's scene for sky blockage (None: open sky everywhere)."""
        self.config = config
        self.model = model
        self.frame = frame
        self.rng = rng
        self.raycaster = raycaster
        self._sky: SkyScene | None = None
        self.site_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, config.site)
        if self.site_id < 0:
            raise InputError(f"gnss.site: no site named {config.site!r} in the model")
        # The robot never shades its own antenna, even in a scene built with the robot in it.
        self._robot_geom = np.append(semantics.is_robot, False)
        self.sky_directions = _sky_directions(
            config.elevation_mask, config.sky_elevations, config.sky_azimuths
        )
        if raycaster is not None:
            self._sky = SkyScene(raycaster, config.elevation_mask, config.sky_ray_length_m)
        self._base = np.asarray(config.base_position_m, dtype=np.float64)
        self._correlated = np.zeros(3)  # unit-variance Gauss-Markov states, ENU
        self._multipath = np.zeros(3)
        self._last_time: float | None = None
        self._clear_since = -math.inf  # start as a converged receiver

    def sample(self, data: mujoco.MjData) -> NavSatFix:
        """The fix at data.time from the antenna's true position (kinematics must be current)."""
        config = self.config
        time = float(data.time)
        antenna = data.site_xpos[self.site_id].copy()
        self._advance(time)
        blocked = self.sky_blocked_share(antenna)
        status = self._status(time, antenna, blocked)
        if status == FixStatus.NO_FIX:
            nan = math.nan
            covariance = np.full((3, 3), nan)
            return NavSatFix(time, nan, nan, nan, status, covariance, nan, nan, nan, blocked)
        sigma = self._sigma(status, antenna)
        white = self.rng.standard_normal(3)
        share = config.correlated_share
        error = sigma * (math.sqrt(share) * self._correlated + math.sqrt(1.0 - share) * white)
        variance = sigma**2
        if status <= FixStatus.RTK_FLOAT:
            multipath = config.multipath_m * blocked / math.sqrt(2.0)
            multipath_sigma = np.array([multipath, multipath, multipath * config.vertical_factor])
            error += multipath_sigma * self._multipath
            variance = variance + multipath_sigma**2
        position = antenna + error
        latitude, longitude = self.frame.to_latlon(position[0], position[1])
        return NavSatFix(
            stamp=time,
            latitude=float(latitude),
            longitude=float(longitude),
            altitude=config.reference_altitude_m + float(position[2]),
            status=status,
            position_covariance=np.diag(variance),
            x=float(position[0]),
            y=float(position[1]),
            z=float(position[2]),
            sky_blocked_share=blocked,
        )

    def sky_blocked_share(self, antenna: np.ndarray) -> float:
        """Share (0..1) of the sky rays from `antenna` (world, m) that hit a non-robot geom."""
        if self._sky is None:
            return 0.0
        origins = np.broadcast_to(antenna, self.sky_directions.shape)
        hits = self._sky.around(antenna).cast(origins, self.sky_directions)
        blocked = (hits.distance <= self.config.sky_ray_length_m) & ~self._robot_geom[hits.geom_id]
        return float(np.mean(blocked))

    def _advance(self, time: float) -> None:
        """Step the Gauss-Markov states to `time` (drawn stationary, and the receiver converged,
        on the first fix and when time runs backwards after a simulation reset)."""
        config = self.config
        if self._last_time is None or time < self._last_time:  # first fix, or a reset
            self._correlated = self.rng.standard_normal(3)
            self._multipath = self.rng.standard_normal(3)
            self._clear_since = -math.inf
        else:
            elapsed = time - self._last_time
            states = (
                (self._correlated, config.correlation_time_s),
                (self._multipath, config.multipath_time_s),
            )
            for state, tau in states:
                decay = math.exp(-elapsed / tau)
                state *= decay
                state += math.sqrt(1.0 - decay * decay) * self.rng.standard_normal(3)
        self._last_time = time

    def _status(self, time: float, antenna: np.ndarray, blocked: float) -> FixStatus:
        config = self.config
        in_outage = any(start <= time < stop for start, stop in config.outages)
        if in_outage or blocked > config.no_fix_blocked_share:
            self._clear_since = math.inf
            return FixStatus.NO_FIX
        if config.corrections == "none":
            return FixStatus.SPS
        in_range = math.dist(antenna, self._base) <= config.base_range_m
        if config.corrections == "dgps" or not in_range:
            self._clear_since = math.inf
            return FixStatus.DGPS
        if blocked > config.max_blocked_share:
            self._clear_since = math.inf
            return FixStatus.RTK_FLOAT
        if self._clear_since > time:
            self._clear_since = time
        if time - self._clear_since >= config.reacquire_s:
            return FixStatus.RTK_FIXED
        return FixStatus.RTK_FLOAT

    def _sigma(self, status: FixStatus, antenna: np.ndarray) -> np.ndarray:
        """Per-axis error standard deviations (east, north, up), m, of a fix mode."""
        config = self.config
        horizontal = {
            FixStatus.SPS: config.sps_rms_m,
            FixStatus.DGPS: config.dgps_rms_m,
            FixStatus.RTK_FLOAT: config.rtk_float_rms_m,
            FixStatus.RTK_FIXED: config.rtk_fixed_rms_m
            + 1e-6 * config.rtk_ppm * float(math.dist(antenna, self._base)),
        }[status]
        per_axis = horizontal / math.sqrt(2.0)
        return np.array([per_axis, per_axis, horizontal * config.vertical_factor])


class SkyScene:
    """The part of a raycaster's scene that sky rays from near one antenna position can reach.

    A sky ray leaves the antenna at an elevation of at least `elevation_mask` and counts up to
    `length_m`; a closed-form primitive (husky_sim.sensors.primitives) whose bounding sphere
    lies below that cone or beyond that length cannot be its first hit within the length, so
    leaving it out changes no hit that counts (planes and triangles stay). The kept primitives
    hold for every antenna within `reach_m` of where they were chosen (the spheres are grown by
    it), so they are chosen again only after the antenna has moved that far.
    """

    def __init__(
        self, raycaster: Raycaster, elevation_mask: float, length_m: float, reach_m: float = 0.5
    ) -> None:
        self.raycaster = raycaster
        self.reach_m = reach_m
        exact = getattr(raycaster, "exact", None)
        self._exact = exact if exact is not None and len(exact.primitives) else None
        if self._exact is not None:
            rows = self._exact.primitives
            self._centres = rows[:, primitives.CENTRE : primitives.CENTRE + 3]
            # Margins (1 mm, and a relative one for float32 rays and distances) keep every
            # primitive a ray could reach within the length after rounding.
            self._radii = rows[:, primitives.BOUND] + reach_m + 1e-3
            self._slope = math.tan(elevation_mask)
            self._length = length_m * (1.0 + 1e-6) + 1e-3
        self._chosen_at: np.ndarray | None = None
        self._scene = raycaster

    def around(self, antenna: np.ndarray) -> Raycaster:
        """A raycaster that gives the first hits within the length of sky rays from `antenna`
        (world, m): the full one, or a shallow copy of it holding only the reachable
        primitives."""
        if self._exact is None:
            return self.raycaster
        if self._chosen_at is None or math.dist(antenna, self._chosen_at) > self.reach_m:
            self._chosen_at = np.array(antenna, dtype=np.float64)
            offset = self._centres - self._chosen_at
            horizontal = np.hypot(offset[:, 0], offset[:, 1])
            radii = self._radii
            above = offset[:, 2] + radii >= self._slope * np.maximum(horizontal - radii, 0.0)
            near = np.sqrt(horizontal**2 + offset[:, 2] ** 2) - radii <= self._length
            keep = np.flatnonzero(above & near)
            exact = self._exact
            self._scene = copy.copy(self.raycaster)
            self._scene.exact = exact._replace(
                primitives=np.ascontiguousarray(exact.primitives[keep]),
                primitive_geometry=np.ascontiguousarray(exact.primitive_geometry[keep]),
            )
        return self._scene


def _sky_directions(mask: float, elevations: int, azimuths: int) -> np.ndarray:
    """Unit rays (elevations x azimuths, 3), world ENU: rings from the mask up, staggered."""
    directions = []
    for ring in range(elevations):
        elevation = mask + (0.5 * math.pi - mask) * ring / elevations
        offset = 0.5 * (ring % 2)
        for step in range(azimuths):
            azimuth = 2.0 * math.pi * (step + offset) / azimuths
            directions.append(
                (
                    math.cos(elevation) * math.cos(azimuth),
                    math.cos(elevation) * math.sin(azimuth),
                    math.sin(elevation),
                )
            )
    return np.asarray(directions)
