"""Routes: recorded GNSS tracks (CSV) or inline waypoints, turned into local waypoints.

A route CSV is the thesis' rosbag export: one row per fix with latitude and longitude in WGS84
degrees; other columns are ignored. Headers are matched case-insensitively (a leading `%` is
dropped): `latitude`/`longitude`, or a dotted rosbag name ending in them (`field.latitude`,
`field.longitude`, as written by `rostopic echo -p`); a plain name wins over a dotted one.

Processing follows the thesis' field node (7.2), in this order: convert to local ENU metres about
the scenario reference, resample to a minimum spacing (`sampling_distance`), reverse
(`follow_reverse`), and resume from the route point nearest the robot (`recover_route`).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from husky_sim.config import constrained
from husky_sim.errors import InputError
from husky_sim.geo import LocalFrame

MAX_DISTANCE_FROM_REFERENCE = 50_000.0  # m: beyond this the local flat frame is not meant to go


@dataclass(frozen=True)
class RouteConfig:
    """The `route` section: one source (csv, waypoints_xy in m, or waypoints_latlon in deg)."""

    csv: str = ""
    waypoints_xy: tuple[tuple[float, float], ...] = ()
    waypoints_latlon: tuple[tuple[float, float], ...] = ()
    sampling_distance: float = constrained(0.0, nonnegative=True)
    follow_reverse: bool = False
    recover_route: bool = False

    def __post_init__(self) -> None:
        given = [name for name in self._sources() if getattr(self, name)]
        if len(given) > 1:
            raise InputError(
                f"{given[1]}: expected only one of csv, waypoints_xy, waypoints_latlon, "
                f"got {' and '.join(given)}"
            )

    @staticmethod
    def _sources() -> tuple[str, ...]:
        return ("csv", "waypoints_xy", "waypoints_latlon")


@dataclass(frozen=True)
class Route:
    """Waypoints in local ENU metres ((N, 2)) and the same points in WGS84 degrees."""

    waypoints: np.ndarray
    latitudes: np.ndarray
    longitudes: np.ndarray

    @property
    def length(self) -> float:
        """Polyline length through the waypoints (m)."""
        return float(np.linalg.norm(np.diff(self.waypoints, axis=0), axis=1).sum())


def _find_column(names: list[str], wanted: str, source: str) -> int:
    normalized = [name.strip().lstrip("%").strip().lower() for name in names]
    if wanted in normalized:
        return normalized.index(wanted)
    dotted = [index for index, name in enumerate(normalized) if name.endswith("." + wanted)]
    if len(dotted) == 1:
        return dotted[0]
    if len(dotted) > 1:
        found = ", ".join(names[index].strip() for index in dotted)
        raise InputError(f"{source}: several {wanted} columns ({found}); keep one")
    raise InputError(
        f"{source}: no {wanted} column (expected '{wanted}' or 'field.{wanted}', "
        f"got {', '.join(name.strip() for name in names) or 'no header'})"
    )


def _parse_number(text: str, source: str, row: int, column: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InputError(
            f"{source}: row {row}, {column}: expected a number, got {text!r}"
        ) from None
    if not math.isfinite(value):
        raise InputError(f"{source}: row {row}, {column}: expected a finite number, got {text!r}")
    return value


def read_route_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Latitudes and longitudes (deg) of every row of a route CSV, in file order."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: route file not found")
    with path.open(newline="", encoding="utf-8") as handle:
        rows = [row for row in csv.reader(handle) if any(cell.strip() for cell in row)]
    if not rows:
        raise InputError(f"{path}: empty route file")
    header, body = rows[0], rows[1:]
    latitude_column = _find_column(header, "latitude", str(path))
    longitude_column = _find_column(header, "longitude", str(path))
    latitudes, longitudes = [], []
    for number, row in enumerate(body, start=2):
        if len(row) <= max(latitude_column, longitude_column):
            raise InputError(
                f"{path}: row {number}: expected {len(header)} columns, got {len(row)}"
            )
        latitudes.append(_parse_number(row[latitude_column], str(path), number, "latitude"))
        longitudes.append(_parse_number(row[longitude_column], str(path), number, "longitude"))
    if len(latitudes) < 2:
        raise InputError(f"{path}: expected at least 2 route points, got {len(latitudes)}")
    return np.asarray(latitudes), np.asarray(longitudes)


def latlon_to_local(
    latitudes: np.ndarray, longitudes: np.ndarray, frame: LocalFrame, source: str
) -> np.ndarray:
    """(N, 2) local metres of WGS84 points; each must lie within 50 km of the frame reference."""
    for index, (latitude, longitude) in enumerate(zip(latitudes, longitudes, strict=True)):
        if not (-80.0 <= latitude <= 84.0 and -180.0 <= longitude <= 180.0):
            raise InputError(
                f"{source}: point {index}: ({latitude}, {longitude}) is not a valid UTM latitude "
                "(-80..84) and longitude (-180..180)"
            )
    x, y = frame.to_local(latitudes, longitudes)
    points = np.column_stack([np.atleast_1d(x), np.atleast_1d(y)])
    check_within_reach(points, frame, source)
    return points


def check_within_reach(points: np.ndarray, frame: LocalFrame, source: str) -> None:
    """InputError naming the first point farther than 50 km from the reference."""
    distances = np.hypot(points[:, 0], points[:, 1])
    far = np.flatnonzero(~(distances <= MAX_DISTANCE_FROM_REFERENCE))
    if len(far):
        index = int(far[0])
        raise InputError(
            f"{source}: point {index} is {distances[index] / 1000.0:.1f} km from the reference "
            f"({frame.latitude}, {frame.longitude}); expected within 50 km"
        )


def resample_route(points: np.ndarray, sampling_distance: float) -> np.ndarray:
    """Keep the first point, then each point at least `sampling_distance` (m) from the last kept.

    The route still ends at its last point: it is appended, or replaces the last kept point
    when closer than half the spacing to it. 0 keeps every point.
    """
    points = np.asarray(points, dtype=float)
    if sampling_distance <= 0.0 or len(points) < 2:
        return points.copy()
    kept = [points[0]]
    for point in points[1:]:
        if math.dist(point, kept[-1]) >= sampling_distance:
            kept.append(point)
    last = points[-1]
    if not np.array_equal(kept[-1], last):
        if len(kept) > 1 and math.dist(last, kept[-1]) < 0.5 * sampling_distance:
            kept[-1] = last
        else:
            kept.append(last)
    return np.asarray(kept)


def reverse_route(points: np.ndarray) -> np.ndarray:
    """The route driven backwards (`follow_reverse`)."""
    return np.asarray(points)[::-1].copy()


def recover_route(
    points: np.ndarray, position: tuple[float, float], tie_tolerance: float = 0.5
) -> np.ndarray:
    """The route from the point nearest `position` (m) on (`recover_route`).

    Among points within `tie_tolerance` (m) of the nearest distance the earliest wins, so a robot
    at the start of a closed loop keeps the whole loop rather than only its end. When the robot
    is already past that point (towards the next one), the route resumes at the next one.
    """
    points = np.asarray(points, dtype=float)
    here = np.asarray(position, dtype=float)
    distances = np.hypot(*(points - here).T)
    index = int(np.flatnonzero(distances <= distances.min() + tie_tolerance)[0])
    if (
        index + 1 < len(points)
        and np.dot(here - points[index], points[index + 1] - points[index]) > 0
    ):
        index += 1
    return points[index:].copy()


def load_route(
    config: RouteConfig,
    frame: LocalFrame,
    position: tuple[float, float] | None = None,
    base_dir: str | Path | None = None,
) -> Route:
    """Build the route of `config` in `frame`; `position` (m) is needed for recover_route.

    A relative csv path is resolved against `base_dir` (the scenario file's folder) when given.
    """
    if config.csv:
        path = Path(config.csv)
        if base_dir is not None and not path.is_absolute():
            path = Path(base_dir) / path
        latitudes, longitudes = read_route_csv(path)
        points = latlon_to_local(latitudes, longitudes, frame, str(path))
    elif config.waypoints_latlon:
        pairs = np.asarray(config.waypoints_latlon, dtype=float)
        points = latlon_to_local(pairs[:, 0], pairs[:, 1], frame, "route.waypoints_latlon")
    elif config.waypoints_xy:
        points = np.asarray(config.waypoints_xy, dtype=float)
        check_within_reach(points, frame, "route.waypoints_xy")
    else:
        raise InputError("route: expected one of csv, waypoints_xy or waypoints_latlon, got none")
    points = resample_route(points, config.sampling_distance)
    if config.csv and len(points) < 2:
        raise InputError(f"{config.csv}: expected at least 2 distinct route points, got 1")
    if config.follow_reverse:
        points = reverse_route(points)
    if config.recover_route:
        if position is None:
            raise InputError("route.recover_route: needs the robot's position, got none")
        points = recover_route(points, position)
    latitudes, longitudes = frame.to_latlon(points[:, 0], points[:, 1])
    return Route(points, np.atleast_1d(latitudes), np.atleast_1d(longitudes))


def interpolate_route(points: np.ndarray, spacing: float) -> np.ndarray:
    """Points every `spacing` m along the polyline (first and last kept): for planned paths,
    whose vertices can be tens of metres apart, unlike a 10 Hz recording."""
    points = np.asarray(points, dtype=float)
    if spacing <= 0 or len(points) < 2:
        return points.copy()
    along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    if along[-1] == 0.0:
        return points[:1].copy()
    count = max(1, int(np.ceil(along[-1] / spacing)))
    stations = np.linspace(0.0, along[-1], count + 1)
    return np.column_stack(
        [np.interp(stations, along, points[:, 0]), np.interp(stations, along, points[:, 1])]
    )
