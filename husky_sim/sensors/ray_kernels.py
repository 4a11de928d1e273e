"""Compiled (numba) per-ray loops of the ray caster and the LiDAR: one pass where numpy needs ten.

Each kernel is a plain loop over rays, compiled once per machine (`cache=True`), releasing the
GIL. Results are bit-for-bit those of the same arithmetic in numpy, in float32 where the LiDAR
works in float32, whatever the split. (The LiDAR sweep on the Embree engine has its own,
column-by-column kernel, husky_sim.sensors.sweep_kernel, on these inputs.)

The Embree kernels cast packets of 8 consecutive rays (rtcIntersect8, husky_sim.sensors.embree):
within a column the rays share an origin and fan out by 0.35 deg, so a packet walks one path
through the BVH. Planes and primitives (husky_sim.sensors.primitives) are met exactly, before
Embree, whose rays then stop at that hit; an engine that casts triangles only (the Open3D
fallback, husky_sim.sensors.ray_engines) meets them after (keep_nearer), for the same hits.

The kernels' inputs are typed named tuples, defined here at module level (so that
`cache=True` finds their types) and built once per scene or per LiDAR: `TriangleScene` (the
Embree scene), `ExactShapes` (what is intersected in closed form), `Beams`, `RangeModel` and
`PointModel` (fixed by the LiDAR's layout and config), `RayBuffers` (its per-ray scratch) and
`SweepPose` (per sweep). Numba reads their fields by name at the cost of positional arguments.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from husky_sim.sensors import embree, primitives

# Planes packed as rows: centre (3), x axis (3), y axis (3), normal (3), half sizes (2; 0 is
# unbounded, as in MuJoCo), all world frame.
PLANE_ROW = 14


class TriangleScene(NamedTuple):
    """A committed Embree scene as the kernels call it (ray_engines.EmbreeEngine.triangles)."""

    intersect8: int  # rtcIntersect8's address
    handle: int  # the RTCScene
    meshes: int  # how many meshes it holds (0: the kernels skip Embree)


class ExactShapes(NamedTuple):
    """Surfaces met in closed form rather than as triangles, world frame."""

    planes: np.ndarray  # float64 (P, PLANE_ROW) rows
    plane_geometry: np.ndarray  # uint32 (P,): each plane's geometry id
    primitives: np.ndarray  # float64 (Q, primitives.PRIMITIVE_ROW) rows
    primitive_geometry: np.ndarray  # uint32 (Q,): each primitive's geometry id


def no_exact_shapes() -> ExactShapes:
    """ExactShapes without any shape (a triangle-only query)."""
    return ExactShapes(
        np.zeros((0, PLANE_ROW)),
        np.zeros(0, np.uint32),
        np.zeros((0, primitives.PRIMITIVE_ROW)),
        np.zeros(0, np.uint32),
    )


class SweepPose(NamedTuple):
    """Where each column of a sweep fires from (Lidar._sweep_axes), float32, world frame:
    (columns, 3) each, or (1, 3) shared by every column."""

    origins: np.ndarray  # m
    horizontal: np.ndarray  # unit horizontal axis of each column
    up: np.ndarray  # unit up axis of the sensor


class Beams(NamedTuple):
    """The fixed layout of the rays a LiDAR casts (its cast rays, in cast order)."""

    ring: np.ndarray  # uint16 per cast ray
    column: np.ndarray  # uint16 per cast ray (ascending: the rays go column by column)
    column_start: np.ndarray  # int64 (columns + 1,): column j's cast rays start at [j]
    ray_id: np.ndarray  # int64 per cast ray: ring * columns + column, picks its noise draw
    cos_altitude: np.ndarray  # float32 per ring
    sin_altitude: np.ndarray  # float32 per ring


class RangeModel(NamedTuple):
    """How a hit distance becomes a measured range (measure_ranges)."""

    noise: np.ndarray  # float32 (65536,) m: the range noise of each 16-bit draw
    resolution: np.float32  # m, quantisation step (0: none)
    min_range: np.float32  # m
    max_range: np.float32  # m


class RayBuffers(NamedTuple):
    """Per cast ray scratch, rewritten every sweep."""

    rays: np.ndarray  # float32 (K, 6): origin, unit direction (world)
    distance: np.ndarray  # float32 (K,) m, inf: no hit
    geometry: np.ndarray  # uint32 (K,) geometry id, embree.MISS: none
    normal: np.ndarray  # float32 (K, 3) unit normal (world), zero: none
    measured: np.ndarray  # float32 (K,) m, NaN: no return


class PointModel(NamedTuple):
    """What write_points needs beyond the rays: per column fields, per geometry labels and
    the terrain slope table (lidar._terrain_slope_table)."""

    # A ray's sensor-frame unit direction is float32(cos(alt) * column_axes[column]) across
    # and sin(alt) up (Lidar.local_directions): per column and ring, not read per ray.
    column_axes: np.ndarray  # float64 (columns, 2): cos, sin of each column's azimuth
    column_offset: np.ndarray  # float32 (columns,) s: the column's firing time in the sweep
    class_of: np.ndarray  # int16 per geometry id: semantic class
    traversable_of: np.ndarray  # bool per geometry id
    geom_of: np.ndarray  # int32 per geometry id: MuJoCo geom id
    reflectivity: np.ndarray  # float32 per class
    min_slope_cosine: np.float32  # cos(max_slope)
    terrain_geometry: np.uint32  # geometry id of the heightfield (MISS-like: none)
    terrain_flat: np.ndarray  # uint8 (rows, columns): the smoothed slope is within the limit
    terrain_grid: np.ndarray  # float64 (4,): x0, y0 (m), 1/dx, 1/dy (1/m) of the table


# Columns whose fans share one prefilter of the primitives (nearest_exact_fans).
_FAN_GROUP = 8


@numba.njit(cache=True, nogil=True)
def nearest_planes(
    rays: np.ndarray,
    first: int,
    last: int,
    planes: np.ndarray,
    plane_distance: np.ndarray,
    plane_row: np.ndarray,
) -> None:
    """The first plane each of rays first .. last - 1 meets (rays float32 (N, 6): origin,
    direction): its distance and row into plane_distance, plane_row (from index 0); inf, -1 for
    none. As MuJoCo's ray_plane: a plane is hit only from its front side (direction against the
    normal), inside its half sizes (0: unbounded). Plane by plane, its row read once."""
    plane_distance[: last - first] = np.inf
    plane_row[: last - first] = -1
    for p in range(planes.shape[0]):
        cx, cy, cz = planes[p, 0], planes[p, 1], planes[p, 2]
        ax, ay, az = planes[p, 3], planes[p, 4], planes[p, 5]
        bx, by, bz = planes[p, 6], planes[p, 7], planes[p, 8]
        nx, ny, nz = planes[p, 9], planes[p, 10], planes[p, 11]
        half_x, half_y = planes[p, 12], planes[p, 13]
        for i in range(first, last):
            facing = rays[i, 3] * nx + rays[i, 4] * ny + rays[i, 5] * nz
            if facing > -1e-12:
                continue
            ox, oy, oz = rays[i, 0] - cx, rays[i, 1] - cy, rays[i, 2] - cz
            t = -(ox * nx + oy * ny + oz * nz) / facing
            if t < 0.0 or t >= plane_distance[i - first]:
                continue
            hx = ox + t * rays[i, 3]
            hy = oy + t * rays[i, 4]
            hz = oz + t * rays[i, 5]
            if half_x > 0.0 and abs(hx * ax + hy * ay + hz * az) > half_x:
                continue
            if half_y > 0.0 and abs(hx * bx + hy * by + hz * bz) > half_y:
                continue
            plane_distance[i - first], plane_row[i - first] = t, p


@numba.njit(cache=True, nogil=True)
def _planes_first(
    exact: ExactShapes,
    rays: np.ndarray,
    first: int,
    last: int,
    distance: np.ndarray,
    geometry: np.ndarray,
    normal: np.ndarray,
    plane_distance: np.ndarray,
) -> None:
    """The nearest plane hit of rays first .. last - 1 into distance, geometry, normal (inf,
    MISS, zero: none) and its float64 distance into plane_distance (from index 0)."""
    planes = exact.planes
    plane_row = np.empty(last - first, dtype=np.int64)
    nearest_planes(rays, first, last, planes, plane_distance, plane_row)
    for i in range(first, last):
        row = plane_row[i - first]
        if row < 0:
            distance[i], geometry[i] = np.inf, embree.MISS
            normal[i, 0] = normal[i, 1] = normal[i, 2] = 0.0
        else:
            distance[i], geometry[i] = plane_distance[i - first], exact.plane_geometry[row]
            normal[i, 0], normal[i, 1], normal[i, 2] = (
                planes[row, 9],
                planes[row, 10],
                planes[row, 11],
            )


@numba.njit(cache=True, nogil=True, error_model="numpy")
def nearest_exact(
    exact: ExactShapes,
    rays: np.ndarray,
    first: int,
    last: int,
    distance: np.ndarray,
    geometry: np.ndarray,
    normal: np.ndarray,
) -> None:
    """Nearest hits of rays first .. last - 1 of rays float32 (N, 6) (origin, direction;
    distances in units of its length) on the exact shapes: distance float32 (inf: none),
    geometry id uint32 (embree.MISS: none), unit normal float32 (zero: none). Every primitive
    is a candidate of every ray (its bounding sphere first): for any rays."""
    plane_distance = np.empty(last - first, dtype=np.float64)
    _planes_first(exact, rays, first, last, distance, geometry, normal, plane_distance)
    count = exact.primitives.shape[0]
    if count == 0:
        return
    rows, rows_geometry = exact.primitives, exact.primitive_geometry
    for i in range(first, last):
        px, py, pz = np.float64(rays[i, 0]), np.float64(rays[i, 1]), np.float64(rays[i, 2])
        qx, qy, qz = np.float64(rays[i, 3]), np.float64(rays[i, 4]), np.float64(rays[i, 5])
        best = plane_distance[i - first]
        for p in range(count):  # the same steps, in the same order, as nearest_exact_fans
            row = primitives.row_values(rows, p)
            ox, oy, oz = primitives.unit_origin(row, px, py, pz)
            t, nx, ny, nz = primitives.unit_hit(row, ox, oy, oz, qx, qy, qz, best)
            if t < best:
                best, distance[i], geometry[i] = t, t, rows_geometry[p]
                normal[i, 0], normal[i, 1], normal[i, 2] = nx, ny, nz


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _group_subset(
    spheres: np.ndarray,
    sweep: SweepPose,
    first_column: int,
    origin: np.ndarray,
    plane_normal: np.ndarray,
    subset: np.ndarray,
    clearance: np.ndarray,
) -> int:
    """primitives.group_candidates for the fans of columns first_column ..
    first_column + _FAN_GROUP - 1 of a sweep (spheres: primitives.sphere_table; origin,
    plane_normal: scratch (3,); clearance: scratch (Q,))."""
    origins, horizontal, up = sweep.origins, sweep.horizontal, sweep.up
    last_column = min(first_column + _FAN_GROUP, horizontal.shape[0])
    normal_spread, origin_spread = 0.0, 0.0
    for j in range(first_column, last_column):
        o = j if origins.shape[0] > 1 else 0
        u = j if up.shape[0] > 1 else 0
        nx = horizontal[j, 1] * up[u, 2] - horizontal[j, 2] * up[u, 1]
        ny = horizontal[j, 2] * up[u, 0] - horizontal[j, 0] * up[u, 2]
        nz = horizontal[j, 0] * up[u, 1] - horizontal[j, 1] * up[u, 0]
        length = math.sqrt(nx * nx + ny * ny + nz * nz)
        nx, ny, nz = nx / length, ny / length, nz / length
        if j == first_column:
            origin[0], origin[1], origin[2] = origins[o, 0], origins[o, 1], origins[o, 2]
            plane_normal[0], plane_normal[1], plane_normal[2] = nx, ny, nz
        # Either sign of the normal describes the plane: the nearer one.
        apart = min(
            math.sqrt(
                (nx - plane_normal[0]) ** 2
                + (ny - plane_normal[1]) ** 2
                + (nz - plane_normal[2]) ** 2
            ),
            math.sqrt(
                (nx + plane_normal[0]) ** 2
                + (ny + plane_normal[1]) ** 2
                + (nz + plane_normal[2]) ** 2
            ),
        )
        normal_spread = max(normal_spread, apart)
        moved = math.sqrt(
            (origins[o, 0] - origin[0]) ** 2
            + (origins[o, 1] - origin[1]) ** 2
            + (origins[o, 2] - origin[2]) ** 2
        )
        origin_spread = max(origin_spread, moved)
    return primitives.group_candidates(
        spheres,
        origin,
        plane_normal,
        normal_spread * (1.0 + 1e-6) + 1e-9,
        origin_spread + 1e-6,
        subset,
        clearance,
    )


@numba.njit(cache=True, nogil=True, error_model="numpy")
def nearest_exact_fans(
    exact: ExactShapes,
    rays: np.ndarray,
    first: int,
    last: int,
    sweep: SweepPose,
    beams: Beams,
    distance: np.ndarray,
    geometry: np.ndarray,
    normal: np.ndarray,
) -> None:
    """nearest_exact for rays filled by fill_rays (same sweep and beams): the rays of one
    column share an origin and lie in the plane of its horizontal and up axes, so each run of
    rays of one column is tested only against the primitives whose bounding sphere crosses that
    fan (primitives.fan_candidates). The same hits as nearest_exact."""
    plane_distance = np.empty(last - first, dtype=np.float64)
    _planes_first(exact, rays, first, last, distance, geometry, normal, plane_distance)
    rows, rows_geometry = exact.primitives, exact.primitive_geometry
    if rows.shape[0] == 0:
        return
    origins, horizontal, up = sweep.origins, sweep.horizontal, sweep.up
    column, ring, sin_altitude = beams.column, beams.ring, beams.sin_altitude
    moving_origin, moving_up = origins.shape[0] > 1, up.shape[0] > 1
    candidates, subset = np.empty(rows.shape[0], np.int64), np.empty(rows.shape[0], np.int64)
    sine_low, sine_high = np.empty(rows.shape[0]), np.empty(rows.shape[0])
    table = np.empty((primitives.FAN_FIELDS, rows.shape[0]))
    spheres, clearance = primitives.sphere_table(rows), np.empty(rows.shape[0])
    origin, forward, fan_up = np.empty(3), np.empty(3), np.empty(3)
    group_origin, group_normal = np.empty(3), np.empty(3)
    group, subset_count = -1, 0
    start = first
    while start < last:  # one run of rays of one column at a time
        j = column[start]
        stop = start + 1
        while stop < last and column[stop] == j:
            stop += 1
        if j // _FAN_GROUP != group:  # a new group of columns: the primitives near its fans
            group = j // _FAN_GROUP
            subset_count = _group_subset(
                spheres, sweep, group * _FAN_GROUP, group_origin, group_normal, subset, clearance
            )
            primitives.fan_table(rows, subset, subset_count, table)
        o = j if moving_origin else 0
        u = j if moving_up else 0
        for axis in range(3):
            origin[axis] = origins[o, axis]
            forward[axis] = horizontal[j, axis]
            fan_up[axis] = up[u, axis]
        count = primitives.fan_candidates(
            table, subset, subset_count, origin, forward, fan_up, candidates, sine_low, sine_high
        )
        px, py, pz = (
            np.float64(rays[start, 0]),
            np.float64(rays[start, 1]),
            np.float64(rays[start, 2]),
        )
        for c in range(count):  # in index order, as nearest_exact: the same bits
            p = candidates[c]
            row = primitives.row_values(rows, p)
            ox, oy, oz = primitives.unit_origin(row, px, py, pz)
            # No hit nearer than the bounding sphere (fan rays are unit within float32).
            centre = math.sqrt((row[1] - px) ** 2 + (row[2] - py) ** 2 + (row[3] - pz) ** 2)
            near = (centre - row[16]) * (1.0 - 1e-6) - 1e-6
            # The run goes ring by ring, altitudes descending: the rays within the band.
            low, high = start, stop
            while low < high:  # first ray with sine <= sine_high
                middle = (low + high) // 2
                if sin_altitude[ring[middle]] > sine_high[c]:
                    low = middle + 1
                else:
                    high = middle
            for i in range(low, stop):
                if sin_altitude[ring[i]] < sine_low[c]:
                    break
                best = plane_distance[i - first]
                if near >= best:
                    continue
                qx, qy, qz = np.float64(rays[i, 3]), np.float64(rays[i, 4]), np.float64(rays[i, 5])
                t, nx, ny, nz = primitives.unit_hit(row, ox, oy, oz, qx, qy, qz, best)
                if t < best:
                    plane_distance[i - first], distance[i], geometry[i] = t, t, rows_geometry[p]
                    normal[i, 0], normal[i, 1], normal[i, 2] = nx, ny, nz
        start = stop


@numba.njit(cache=True, nogil=True)
def triangles_within(
    scene: TriangleScene,
    rays: np.ndarray,
    first: int,
    last: int,
    distance: np.ndarray,
    geometry: np.ndarray,
    normal: np.ndarray,
) -> None:
    """Rays first .. last - 1 meet the Embree scene within their current hit (distance, inf for
    none): a triangle at or before it takes its place (distance, geometry id, unit normal).

    Packet by packet: Embree's rays stop at the current hit (its tfar). (The packet loop stays
    inside this function: a call per packet that passes arrays cost 5 ms a sweep in reference
    counting.)"""
    if scene.meshes == 0:
        return
    packet, words, valid = embree.aligned_packet()
    hit_normal = np.empty(3, dtype=np.float32)
    function, handle = np.uintp(scene.intersect8), np.uintp(scene.handle)
    for start in range(first, last, embree.PACKET):
        lanes = min(embree.PACKET, last - start)
        for lane in range(embree.PACKET):
            if lane < lanes:
                valid[lane] = -1
                embree.load_ray(packet, words, lane, rays[start + lane], distance[start + lane])
            else:
                valid[lane] = 0
        embree.intersect8_call(function, valid.ctypes.data, handle, packet.ctypes.data)
        for lane in range(lanes):
            i = start + lane
            far, hit = embree.read_hit(packet, words, lane, hit_normal)
            if hit != embree.MISS:
                distance[i], geometry[i] = far, hit
                normal[i, 0], normal[i, 1], normal[i, 2] = (
                    hit_normal[0],
                    hit_normal[1],
                    hit_normal[2],
                )


@numba.njit(cache=True, nogil=True)
def cast_exact_first(
    scene: TriangleScene,
    exact: ExactShapes,
    rays: np.ndarray,
    first: int,
    last: int,
    distance: np.ndarray,
    geometry: np.ndarray,
    normal: np.ndarray,
) -> None:
    """Nearest hits of rays first .. last - 1 on the exact shapes (nearest_exact) and then on
    the Embree scene within them (triangles_within): distance float32 (inf: none), geometry id
    uint32 (embree.MISS: none), unit normal float32 (zero: none)."""
    nearest_exact(exact, rays, first, last, distance, geometry, normal)
    triangles_within(scene, rays, first, last, distance, geometry, normal)


@numba.njit(cache=True, nogil=True)
def keep_nearer(
    distance: np.ndarray,
    geometry: np.ndarray,
    normal: np.ndarray,
    other_distance: np.ndarray,
    other_geometry: np.ndarray,
    other_normal: np.ndarray,
) -> None:
    """Where the other hit (a triangle-only engine's, misses inf) lies at or before the current
    one, it takes its place: the answer of triangles_within, for engines that cannot stop a ray
    at a per-ray far limit."""
    for i in range(distance.shape[0]):
        if other_distance[i] <= distance[i] and other_geometry[i] != embree.MISS:
            distance[i], geometry[i] = other_distance[i], other_geometry[i]
            normal[i, 0], normal[i, 1], normal[i, 2] = (
                other_normal[i, 0], other_normal[i, 1], other_normal[i, 2],
            )  # fmt: skip


@numba.njit(cache=True, nogil=True)
def fill_rays(rays: np.ndarray, first: int, last: int, sweep: SweepPose, beams: Beams) -> None:
    """Rays first .. last - 1 into rays (K, 6): ray k (of ring b = beams.ring[k], column
    j = beams.column[k]) from sweep.origins[j] (or [0] when one) along
    cos(alt_b) horizontal[j] + sin(alt_b) up[j] (or up[0])."""
    # Fields read once, outside the loops: each read of an array field is a reference count.
    origins, horizontal, up = sweep.origins, sweep.horizontal, sweep.up
    ring, column = beams.ring, beams.column
    cos_altitude, sin_altitude = beams.cos_altitude, beams.sin_altitude
    moving_origin = origins.shape[0] > 1
    moving_up = up.shape[0] > 1
    for k in range(first, last):
        b, j = ring[k], column[k]
        c, s = cos_altitude[b], sin_altitude[b]
        o = j if moving_origin else 0
        u = j if moving_up else 0
        rays[k, 0], rays[k, 1], rays[k, 2] = origins[o, 0], origins[o, 1], origins[o, 2]
        rays[k, 3] = c * horizontal[j, 0] + s * up[u, 0]
        rays[k, 4] = c * horizontal[j, 1] + s * up[u, 1]
        rays[k, 5] = c * horizontal[j, 2] + s * up[u, 2]


@numba.njit(cache=True, nogil=True, inline="always")
def noise_draw(key: np.int64, ray_id: np.int64) -> np.int64:
    """The 16-bit noise draw of ray `ray_id` in the sweep of noise key `key` (0 .. 2**32 - 1):
    the top bits of a 32-bit integer hash (Wellons' lowbias32) of key + ray_id golden-ratio
    steps, which any thread computes for any ray, in any order (32-bit products: half the
    latency of a 64-bit hash)."""
    x = np.uint32(np.uint32(key) + np.uint32(ray_id) * np.uint32(0x9E3779B9))
    x = np.uint32((x ^ (x >> np.uint32(16))) * np.uint32(0x7FEB352D))
    x = np.uint32((x ^ (x >> np.uint32(15))) * np.uint32(0x846CA68B))
    return np.int64((x ^ (x >> np.uint32(16))) >> np.uint32(16))


@numba.njit(cache=True, nogil=True)
def measure_ranges(
    buffers: RayBuffers,
    first: int,
    last: int,
    noise_key: np.int64,
    ray_id: np.ndarray,
    ranges: RangeModel,
) -> int:
    """Measured range of rays first .. last - 1 (buffers.distance) into buffers.measured (NaN:
    no return); return how many are returns.

    Range: distance + noise[noise_draw(noise_key, ray_id)] (noise_key < 0: no noise; ray_id
    is each ray's index in the full sweep, which picks its draw), quantised to `resolution`
    (0: none, half to even), kept inside [min_range, max_range]."""
    distance, measured = buffers.distance, buffers.measured
    noise, resolution = ranges.noise, ranges.resolution
    min_range, max_range = ranges.min_range, ranges.max_range
    noisy = noise_key >= 0
    inverse = np.float32(1.0) / resolution if resolution > 0 else np.float32(0.0)
    count = 0
    for k in range(first, last):
        d = distance[k]
        if noisy:
            d = d + noise[noise_draw(noise_key, ray_id[k])]
        if resolution > 0:
            d = np.float32(np.rint(d * inverse)) * resolution
        if d >= min_range and d <= max_range:  # also drops misses (inf, nan)
            measured[k] = d
            count += 1
        else:
            measured[k] = np.nan
    return count


@numba.njit(cache=True, nogil=True, inline="always")
def slope_flat(
    g: np.uint32,
    upward: float,
    hit_x: float,
    hit_y: float,
    terrain_geometry: np.uint32,
    terrain_flat: np.ndarray,
    terrain_grid: np.ndarray,
    min_slope_cosine: np.float32,
) -> bool:
    """Whether a hit on geometry g at world (hit_x, hit_y), whose normal turned toward the
    sensor has the vertical component `upward`, is level enough to drive on (PointModel's
    terrain fields): on the heightfield's top surface (its sides: within 80 deg of vertical)
    the smoothed slope table at the nearest node, elsewhere the normal within the limit."""
    if g == terrain_geometry and upward > 0.17:
        column_f = (hit_x - terrain_grid[0]) * terrain_grid[2]
        row_f = (hit_y - terrain_grid[1]) * terrain_grid[3]
        node_row = min(max(int(np.rint(row_f)), 0), terrain_flat.shape[0] - 1)
        node_column = min(max(int(np.rint(column_f)), 0), terrain_flat.shape[1] - 1)
        return terrain_flat[node_row, node_column] != 0
    return g != terrain_geometry and upward >= min_slope_cosine


@numba.njit(cache=True, nogil=True)
def write_points(
    out: np.ndarray,
    first: int,
    last: int,
    buffers: RayBuffers,
    beams: Beams,
    model: PointModel,
) -> int:
    """Write the returns among rays first .. last - 1 (measured range not NaN) into `out`
    (POINT_DTYPE, in ray order from row 0); return their count.

    Intensity is the class reflectivity times |cos(incidence)|; a point is traversable when its
    geom is and the normal, turned toward the sensor, is within the slope limit.
    """
    # Fields read once, outside the loop: each read of an array field is a reference count.
    measured, distance, geometry = buffers.measured, buffers.distance, buffers.geometry
    normal, rays, ring, column = buffers.normal, buffers.rays, beams.ring, beams.column
    axes, offset, class_of, reflectivity = (
        model.column_axes,
        model.column_offset,
        model.class_of,
        model.reflectivity,
    )
    cosines, sines = beams.cos_altitude, beams.sin_altitude
    traversable_of, geom_of = model.traversable_of, model.geom_of
    min_slope_cosine, terrain_geometry = model.min_slope_cosine, model.terrain_geometry
    terrain_flat, terrain_grid = model.terrain_flat, model.terrain_grid
    count = 0
    for i in range(first, last):
        d = measured[i]
        if np.isnan(d):
            continue
        g = geometry[i]
        along = normal[i, 0] * rays[i, 3] + normal[i, 1] * rays[i, 4] + normal[i, 2] * rays[i, 5]
        upward = normal[i, 2] if along <= 0 else -normal[i, 2]
        label = class_of[g]
        b, j = ring[i], column[i]
        across = np.float64(cosines[b])
        point = out[count]
        point.x = d * np.float32(across * axes[j, 0])
        point.y = d * np.float32(across * axes[j, 1])
        point.z = d * sines[b]
        point.range = d
        point.ring = b
        point.column = j
        point.t = offset[j]
        point.intensity = reflectivity[label] * abs(along)
        point.label = label
        hit_x, hit_y = rays[i, 0] + distance[i] * rays[i, 3], rays[i, 1] + distance[i] * rays[i, 4]
        flat = slope_flat(
            g, upward, hit_x, hit_y, terrain_geometry, terrain_flat, terrain_grid, min_slope_cosine
        )
        point.traversable = traversable_of[g] and flat
        point.geom = geom_of[g]
        count += 1
    return count


@numba.njit(cache=True, nogil=True)
def sweep_axes(
    position: np.ndarray,
    rotation: np.ndarray,
    angular: np.ndarray,
    linear: np.ndarray,
    elapsed: np.ndarray,
    column_axes: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-column sensor pose under a constant twist: origins, horizontal axes, up axes (float32).

    Column j fired elapsed[j] (<= 0) seconds from the pose (position, rotation) at the stamp;
    its rotation is exp([angular * elapsed_j]x) @ rotation (Rodrigues' formula), its origin
    position + linear * elapsed_j, its horizontal axis R_j (column_axes[j, 0], column_axes[j, 1],
    0) and its up axis R_j's third column. World frame throughout.
    """
    columns = elapsed.shape[0]
    origins = np.empty((columns, 3), dtype=np.float32)
    horizontal = np.empty((columns, 3), dtype=np.float32)
    up = np.empty((columns, 3), dtype=np.float32)
    step = np.empty((3, 3))
    for j in range(columns):
        vx, vy, vz = angular[0] * elapsed[j], angular[1] * elapsed[j], angular[2] * elapsed[j]
        angle = np.sqrt(vx * vx + vy * vy + vz * vz)
        if angle > 1e-12:
            ax, ay, az = vx / angle, vy / angle, vz / angle
        else:
            ax, ay, az = 0.0, 0.0, 0.0
        sine, versine = np.sin(angle), 1.0 - np.cos(angle)
        step[0, 0] = 1.0 - versine * (ay * ay + az * az)
        step[0, 1] = -sine * az + versine * ax * ay
        step[0, 2] = sine * ay + versine * ax * az
        step[1, 0] = sine * az + versine * ax * ay
        step[1, 1] = 1.0 - versine * (ax * ax + az * az)
        step[1, 2] = -sine * ax + versine * ay * az
        step[2, 0] = -sine * ay + versine * ax * az
        step[2, 1] = sine * ax + versine * ay * az
        step[2, 2] = 1.0 - versine * (ax * ax + ay * ay)
        cos_j, sin_j = column_axes[j, 0], column_axes[j, 1]
        for r in range(3):
            x_axis = (
                step[r, 0] * rotation[0, 0]
                + step[r, 1] * rotation[1, 0]
                + step[r, 2] * rotation[2, 0]
            )
            y_axis = (
                step[r, 0] * rotation[0, 1]
                + step[r, 1] * rotation[1, 1]
                + step[r, 2] * rotation[2, 1]
            )
            z_axis = (
                step[r, 0] * rotation[0, 2]
                + step[r, 1] * rotation[1, 2]
                + step[r, 2] * rotation[2, 2]
            )
            horizontal[j, r] = x_axis * cos_j + y_axis * sin_j
            up[j, r] = z_axis
            origins[j, r] = position[r] + linear[r] * elapsed[j]
    return origins, horizontal, up
