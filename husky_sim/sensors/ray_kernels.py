"""Compiled (numba) per-ray loops of the ray caster and the LiDAR: one pass where numpy needs ten.

Each kernel is a plain loop over rays, compiled once per machine (`cache=True`), releasing the
GIL so that the LiDAR runs one per core on parts of a sweep. Results are bit-for-bit those of
the same arithmetic in numpy, in float32 where the LiDAR works in float32, whatever the split.

The Embree kernels cast packets of 8 consecutive rays (rtcIntersect8, husky_sim.sensors.embree):
within a column the rays share an origin and fan out by 0.35 deg, so a packet walks one path
through the BVH. Planes are met exactly, before Embree, whose rays then stop at the plane; an
engine that casts triangles only (the Open3D fallback, husky_sim.sensors.ray_engines) meets
them after, with merge_planes, for the same hits.
"""

from __future__ import annotations

import numba
import numpy as np

from husky_sim.sensors import embree

# Planes packed as rows: centre (3), x axis (3), y axis (3), normal (3), half sizes (2; 0 is
# unbounded, as in MuJoCo), all world frame.
PLANE_ROW = 14

# Rays per block of trace_sweep (a multiple of the packet size).
_BLOCK = 1024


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
    normal), inside its half sizes (0: unbounded)."""
    for i in range(first, last):
        best, row = np.inf, -1
        for p in range(planes.shape[0]):
            cx, cy, cz = planes[p, 0], planes[p, 1], planes[p, 2]
            nx, ny, nz = planes[p, 9], planes[p, 10], planes[p, 11]
            half_x, half_y = planes[p, 12], planes[p, 13]
            facing = rays[i, 3] * nx + rays[i, 4] * ny + rays[i, 5] * nz
            if facing > -1e-12:
                continue
            ox, oy, oz = rays[i, 0] - cx, rays[i, 1] - cy, rays[i, 2] - cz
            t = -(ox * nx + oy * ny + oz * nz) / facing
            if t < 0.0 or t >= best:
                continue
            hx = ox + t * rays[i, 3]
            hy = oy + t * rays[i, 4]
            hz = oz + t * rays[i, 5]
            across = hx * planes[p, 3] + hy * planes[p, 4] + hz * planes[p, 5]
            if half_x > 0.0 and abs(across) > half_x:
                continue
            along = hx * planes[p, 6] + hy * planes[p, 7] + hz * planes[p, 8]
            if half_y > 0.0 and abs(along) > half_y:
                continue
            best, row = t, p
        plane_distance[i - first], plane_row[i - first] = best, row


@numba.njit(cache=True, nogil=True)
def cast_with_planes(
    function: int,
    scene: int,
    rays: np.ndarray,
    first: int,
    last: int,
    planes: np.ndarray,
    plane_geometry: np.ndarray,
    distance: np.ndarray,
    geometry: np.ndarray,
    normal: np.ndarray,
) -> None:
    """Nearest hits of rays first .. last - 1 of rays float32 (N, 6) (origin, direction;
    distances in units of its length) on an Embree scene (function: rtcIntersect8's address,
    scene: its handle) and planes (rows of PLANE_ROW, ids plane_geometry): distance float32
    (inf: none), geometry id uint32 (embree.MISS: none), unit normal float32 (zero: none).

    Packet by packet, Embree's rays stop at the nearest plane; a ray Embree misses meets that
    plane. (The packet loop stays inside this function: a call per packet that passes arrays
    cost 5 ms a sweep in reference counting.)"""
    packet, words, valid = embree.aligned_packet()
    plane_distance = np.empty(last - first, dtype=np.float64)
    plane_row = np.empty(last - first, dtype=np.int64)
    nearest_planes(rays, first, last, planes, plane_distance, plane_row)
    hit_normal = np.empty(3, dtype=np.float32)
    for start in range(first, last, embree.PACKET):
        lanes = min(embree.PACKET, last - start)
        for lane in range(embree.PACKET):
            if lane < lanes:
                valid[lane] = -1
                far = np.float32(plane_distance[start + lane - first])
                embree.load_ray(packet, words, lane, rays[start + lane], far)
            else:
                valid[lane] = 0
        embree.intersect8_call(
            np.uintp(function), valid.ctypes.data, np.uintp(scene), packet.ctypes.data
        )
        for lane in range(lanes):
            i = start + lane
            distance[i], geometry[i] = embree.read_hit(packet, words, lane, hit_normal)
            row = plane_row[i - first]
            if geometry[i] == embree.MISS and row >= 0:
                distance[i] = plane_distance[i - first]
                geometry[i] = plane_geometry[row]
                hit_normal[0] = planes[row, 9]
                hit_normal[1] = planes[row, 10]
                hit_normal[2] = planes[row, 11]
            normal[i, 0], normal[i, 1], normal[i, 2] = hit_normal[0], hit_normal[1], hit_normal[2]


@numba.njit(cache=True, nogil=True)
def merge_planes(
    rays: np.ndarray,
    first: int,
    last: int,
    planes: np.ndarray,
    plane_geometry: np.ndarray,
    distance: np.ndarray,
    geometry: np.ndarray,
    normal: np.ndarray,
) -> None:
    """Rays first .. last - 1 whose nearest plane lies before their triangle hit (distance,
    geometry, normal as a triangle-only engine filled them; misses inf) take the plane's hit:
    the answer of cast_with_planes (a triangle at or before the plane keeps the hit), for
    engines that cannot stop a ray at a per-ray far limit."""
    if planes.shape[0] == 0:
        return
    plane_distance = np.empty(last - first, dtype=np.float64)
    plane_row = np.empty(last - first, dtype=np.int64)
    nearest_planes(rays, first, last, planes, plane_distance, plane_row)
    for i in range(first, last):
        row = plane_row[i - first]
        if row < 0 or distance[i] <= np.float32(plane_distance[i - first]):
            continue
        distance[i] = plane_distance[i - first]
        geometry[i] = plane_geometry[row]
        normal[i, 0], normal[i, 1], normal[i, 2] = planes[row, 9], planes[row, 10], planes[row, 11]


@numba.njit(cache=True, nogil=True)
def fill_rays(
    rays: np.ndarray,
    first: int,
    last: int,
    origins: np.ndarray,
    horizontal: np.ndarray,
    up: np.ndarray,
    ring: np.ndarray,
    column: np.ndarray,
    cos_altitude: np.ndarray,
    sin_altitude: np.ndarray,
) -> None:
    """Rays first .. last - 1 into rays (K, 6): ray k (of ring b = ring[k], column
    j = column[k]) from origins[j] (or origins[0] when one) along
    cos(alt_b) horizontal[j] + sin(alt_b) up[j] (or up[0])."""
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


@numba.njit(cache=True, nogil=True)
def measure_ranges(
    distance: np.ndarray,
    first: int,
    last: int,
    draws: np.ndarray,
    ray_id: np.ndarray,
    noise: np.ndarray,
    resolution: np.float32,
    min_range: np.float32,
    max_range: np.float32,
    measured: np.ndarray,
) -> int:
    """Measured range of rays first .. last - 1 into `measured` (NaN: no return); return how
    many are returns.

    Range: distance + noise[draws[ray_id]] (when draws is not empty; ray_id is each ray's index
    in the full sweep, which picks its draw), quantised to `resolution` (0: none, half to even),
    kept inside [min_range, max_range]."""
    noisy = draws.shape[0] > 0
    inverse = np.float32(1.0) / resolution if resolution > 0 else np.float32(0.0)
    count = 0
    for k in range(first, last):
        d = distance[k]
        if noisy:
            d = d + noise[draws[ray_id[k]]]
        if resolution > 0:
            d = np.float32(np.rint(d * inverse)) * resolution
        if d >= min_range and d <= max_range:  # also drops misses (inf, nan)
            measured[k] = d
            count += 1
        else:
            measured[k] = np.nan
    return count


@numba.njit(cache=True, nogil=True)
def trace_sweep(
    function: int,
    scene: int,
    first: int,
    last: int,
    rays: np.ndarray,
    origins: np.ndarray,
    horizontal: np.ndarray,
    up: np.ndarray,
    ring: np.ndarray,
    column: np.ndarray,
    cos_altitude: np.ndarray,
    sin_altitude: np.ndarray,
    planes: np.ndarray,
    plane_geometry: np.ndarray,
    draws: np.ndarray,
    ray_id: np.ndarray,
    noise: np.ndarray,
    resolution: np.float32,
    min_range: np.float32,
    max_range: np.float32,
    distance: np.ndarray,
    geometry: np.ndarray,
    normal: np.ndarray,
    measured: np.ndarray,
) -> int:
    """fill_rays, cast_with_planes and measure_ranges on rays first .. last - 1 of a sweep,
    block by block; return how many are returns. One call per part of a sweep; parts may run on
    separate threads."""
    count = 0
    for start in range(first, last, _BLOCK):  # blocks that stay in cache from pass to pass
        stop = min(start + _BLOCK, last)
        fill_rays(
            rays, start, stop, origins, horizontal, up, ring, column, cos_altitude, sin_altitude
        )
        cast_with_planes(
            function, scene, rays, start, stop, planes, plane_geometry, distance, geometry, normal
        )
        count += measure_ranges(
            distance, start, stop, draws, ray_id, noise, resolution, min_range, max_range, measured
        )
    return count


@numba.njit(cache=True, nogil=True)
def write_points(
    out: np.ndarray,
    first: int,
    last: int,
    measured: np.ndarray,
    distance: np.ndarray,
    geometry: np.ndarray,
    normal: np.ndarray,
    rays: np.ndarray,
    local: np.ndarray,
    ring: np.ndarray,
    column: np.ndarray,
    offset: np.ndarray,
    class_of: np.ndarray,
    traversable_of: np.ndarray,
    geom_of: np.ndarray,
    reflectivity: np.ndarray,
    min_slope_cosine: np.float32,
    terrain_geometry: np.uint32,
    terrain_flat: np.ndarray,
    terrain_grid: np.ndarray,
) -> int:
    """Write the returns among rays first .. last - 1 (measured range not NaN) into `out`
    (POINT_DTYPE, in ray order from row 0); return their count.

    Intensity is the class reflectivity times |cos(incidence)|; a point is traversable when its
    geom is and the normal, turned toward the sensor, is within the slope limit.
    """
    count = 0
    for i in range(first, last):
        d = measured[i]
        if np.isnan(d):
            continue
        g = geometry[i]
        along = normal[i, 0] * rays[i, 3] + normal[i, 1] * rays[i, 4] + normal[i, 2] * rays[i, 5]
        upward = normal[i, 2] if along <= 0 else -normal[i, 2]
        label = class_of[g]
        point = out[count]
        point.x = d * local[0, i]
        point.y = d * local[1, i]
        point.z = d * local[2, i]
        point.range = d
        point.ring = ring[i]
        point.column = column[i]
        point.t = offset[i]
        point.intensity = reflectivity[label] * abs(along)
        point.label = label
        if g == terrain_geometry and upward > 0.17:  # the top surface (sides: within 80 deg)
            column_f = (rays[i, 0] + distance[i] * rays[i, 3] - terrain_grid[0]) * terrain_grid[2]
            row_f = (rays[i, 1] + distance[i] * rays[i, 4] - terrain_grid[1]) * terrain_grid[3]
            node_row = min(max(int(np.rint(row_f)), 0), terrain_flat.shape[0] - 1)
            node_column = min(max(int(np.rint(column_f)), 0), terrain_flat.shape[1] - 1)
            flat = terrain_flat[node_row, node_column] != 0
        else:
            flat = g != terrain_geometry and upward >= min_slope_cosine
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
