"""LocalFrame: WGS84 latitude/longitude <-> local ENU metres about a reference, via `utm`."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import utm

from husky_sim.errors import InputError

# The thesis' RTK base station on the UMH Elche campus.
DEFAULT_REFERENCE_LAT = 38.274883
DEFAULT_REFERENCE_LON = -0.685636


@dataclass(frozen=True)
class LocalFrame:
    """A local ENU frame: x = easting - easting_ref, y = northing - northing_ref (metres).

    All conversions use the reference's UTM zone, so a world that straddles a zone boundary stays
    continuous (UTM is accurate to well under a millimetre per kilometre this close to a zone).
    """

    latitude: float = DEFAULT_REFERENCE_LAT
    longitude: float = DEFAULT_REFERENCE_LON
    easting: float = field(init=False)
    northing: float = field(init=False)
    zone_number: int = field(init=False)
    zone_letter: str = field(init=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.latitude) and -80.0 <= self.latitude <= 84.0):
            raise InputError(
                f"reference latitude: expected a number in [-80, 84], got {self.latitude}"
            )
        if not (math.isfinite(self.longitude) and -180.0 <= self.longitude <= 180.0):
            raise InputError(
                f"reference longitude: expected a number in [-180, 180], got {self.longitude}"
            )
        easting, northing, zone_number, zone_letter = utm.from_latlon(self.latitude, self.longitude)
        object.__setattr__(self, "easting", float(easting))
        object.__setattr__(self, "northing", float(northing))
        object.__setattr__(self, "zone_number", int(zone_number))
        object.__setattr__(self, "zone_letter", str(zone_letter))

    def to_local(self, latitude, longitude) -> tuple[np.ndarray, np.ndarray]:
        """Local (x, y) metres, ENU, of WGS84 degrees (scalars or arrays)."""
        lat = np.asarray(latitude, dtype=float)
        lon = np.asarray(longitude, dtype=float)
        easting, northing, _, _ = utm.from_latlon(
            lat, lon, force_zone_number=self.zone_number, force_zone_letter=self.zone_letter
        )
        return np.asarray(easting) - self.easting, np.asarray(northing) - self.northing

    def to_latlon(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """WGS84 (latitude, longitude) degrees of local ENU metres (scalars or arrays)."""
        easting = np.asarray(x, dtype=float) + self.easting
        northing = np.asarray(y, dtype=float) + self.northing
        lat, lon = utm.to_latlon(
            easting, northing, self.zone_number, zone_letter=self.zone_letter, strict=False
        )
        return np.asarray(lat), np.asarray(lon)
