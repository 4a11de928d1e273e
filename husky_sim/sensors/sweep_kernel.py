"""The LiDAR sweep on the Embree engine, column by column: one compiled pass per part of a sweep.

A column's rays share an origin and lie in the plane of its horizontal and up axes, so the ray
of ring b is cos(alt_b) h + sin(alt_b) u. Each column is met whole, in a few small loops over
its rings that the compiler turns into vector code (no branches, only selects): every plane
(its distance along the ring's ray from two dot products per column), then each primitive whose
bounding sphere crosses the column's fan (primitives.fan_candidates, as for the unfused path)
over the band of rings that can meet it: spheres and ellipsoids (a quadratic in the unit form),
boxes (slabs) and cylinders (a quadratic cut by a slab) vectorised, capsules one ray at a time
(primitives.unit_hit's arithmetic). Only the nearest hit of a ring keeps a normal, found from
the hit point at the end (the unit form's gradient; for a box, the face whose slab the point
lies on; for a cylinder, its cap or its side). The rays then
meet the Embree scene (meshes, heightfields) within those hits, in packets of 8
(husky_sim.sensors.embree), and the returns are measured and written as points. The helpers
called per candidate or per point are inlined (numba's inline="always"): a compiled call that
takes arrays passes each as nine arguments and counts references to it, 14 % of the sweep.

Against nearest_exact on the same rays (tests/test_lidar.py): the same geoms but where two
surfaces coincide, distances within 1e-6 m (the rays here are exact in float64; there they are
rounded to float32 first). A part's points do not depend on how the sweep is split into parts.
All positions are metres in the world frame; the column's axes float32 as Lidar._sweep_axes
makes them.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from husky_sim.sensors import embree, primitives
from husky_sim.sensors.ray_kernels import (
    _FAN_GROUP,
    Beams,
    ExactShapes,
    PointModel,
    RangeModel,
    SweepPose,
    TriangleScene,
    _group_subset,
    noise_draw,
    slope_flat,
)

# Who a ring's nearest hit is (ColumnScratch.who): a plane p is p, a primitive q is
# planes + q; NONE for no hit, TRIANGLE for the Embree scene (its geometry id in `triangle`).
NONE = -1
TRIANGLE = -2
BOX = primitives.BOX


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _planes(
    planes: np.ndarray,
    origin: tuple,
    h: tuple,
    u: tuple,
    cosines: np.ndarray,
    sines: np.ndarray,
    best: np.ndarray,
    who: np.ndarray,
) -> None:
    """Every ring's nearest plane (ray_kernels.nearest_planes' rules: from the front only,
    within the half sizes, 0 unbounded) into best / who (from inf / NONE)."""
    for p in range(planes.shape[0]):
        nx, ny, nz = planes[p, 9], planes[p, 10], planes[p, 11]
        wx, wy, wz = origin[0] - planes[p, 0], origin[1] - planes[p, 1], origin[2] - planes[p, 2]
        across_h = h[0] * nx + h[1] * ny + h[2] * nz
        across_u = u[0] * nx + u[1] * ny + u[2] * nz
        height = -(wx * nx + wy * ny + wz * nz)
        half_x, half_y = planes[p, 12], planes[p, 13]
        ax_h = h[0] * planes[p, 3] + h[1] * planes[p, 4] + h[2] * planes[p, 5]
        ax_u = u[0] * planes[p, 3] + u[1] * planes[p, 4] + u[2] * planes[p, 5]
        ax_w = wx * planes[p, 3] + wy * planes[p, 4] + wz * planes[p, 5]
        ay_h = h[0] * planes[p, 6] + h[1] * planes[p, 7] + h[2] * planes[p, 8]
        ay_u = u[0] * planes[p, 6] + u[1] * planes[p, 7] + u[2] * planes[p, 8]
        ay_w = wx * planes[p, 6] + wy * planes[p, 7] + wz * planes[p, 8]
        unbounded_x, unbounded_y = half_x <= 0.0, half_y <= 0.0
        for i in range(best.shape[0]):
            b = np.uint64(i)
            c, s = np.float64(cosines[b]), np.float64(sines[b])
            facing = c * across_h + s * across_u
            t = height / facing
            inside_x = unbounded_x | (abs(ax_w + t * (c * ax_h + s * ax_u)) <= half_x)
            inside_y = unbounded_y | (abs(ay_w + t * (c * ay_h + s * ay_u)) <= half_y)
            old, previous = best[b], who[b]
            hit = (facing < -1e-12) & (t >= 0.0) & (t < old) & inside_x & inside_y
            best[b] = t if hit else old
            who[b] = p if hit else previous


@numba.njit(cache=True, nogil=True, inline="always")
def _ring_ray(c: float, s: float, h: tuple, u: tuple) -> tuple[float, float, float]:
    """The direction cos(alt) h + sin(alt) u of a column's ring (c, s: its cosine and sine)."""
    return c * h[0] + s * u[0], c * h[1] + s * u[1], c * h[2] + s * u[2]


@numba.njit(cache=True, nogil=True, inline="always")
def _nearer(t: float, old: float, previous: int, code: int) -> tuple[float, int]:
    """(best, who) of a ring after a hit at t by `code`, from (old, previous): a select, no
    branch, so that the band loops compile to vector code."""
    nearer = t < old
    return (t if nearer else old), (code if nearer else previous)


@numba.njit(cache=True, nogil=True, inline="always")
def _interval_hit(near: float, far: float) -> float:
    """The hit of a ray inside a convex shape over [near, far] of its length: where it enters,
    or where it leaves when it starts inside; inf when the interval is empty or behind it."""
    t = near if near >= 0.0 else far
    return t if (near <= far) & (t >= 0.0) else np.inf


@numba.njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _quadric_band(
    first: int, last: int, cosines: np.ndarray, sines: np.ndarray, h: tuple, u: tuple,
    o: tuple, best: np.ndarray, who: np.ndarray, code: int,
) -> None:  # fmt: skip
    """Rings first .. last - 1 against the unit sphere (a sphere or an ellipsoid in its unit
    form): h, u the column's axes and o its origin in that form. The nearest t >= 0, so that a
    ray from inside meets the surface on its way out."""
    constant = o[0] * o[0] + o[1] * o[1] + o[2] * o[2] - 1.0
    for i in range(last - first):
        b = np.uint64(first + i)  # unsigned: no wraparound test, so the loop vectorises
        dx, dy, dz = _ring_ray(np.float64(cosines[b]), np.float64(sines[b]), h, u)
        a = dx * dx + dy * dy + dz * dz
        half_b = o[0] * dx + o[1] * dy + o[2] * dz
        root = math.sqrt(half_b * half_b - a * constant)  # NaN: a miss, never nearer
        inverse = 1.0 / a  # one division: the divider is the loops' scarcest unit
        near = (-half_b - root) * inverse
        t = near if near >= 0.0 else (-half_b + root) * inverse
        t = t if t >= 0.0 else np.inf
        best[b], who[b] = _nearer(t, best[b], who[b], code)


@numba.njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _box_band(
    first: int, last: int, cosines: np.ndarray, sines: np.ndarray, h: tuple, u: tuple,
    o: tuple, best: np.ndarray, who: np.ndarray, code: int,
) -> None:  # fmt: skip
    """Rings first .. last - 1 against the unit cube |x|, |y|, |z| <= 1 (slabs; a zero
    direction component gives infinite slab bounds, which leave the ray in or out as its
    origin is)."""
    for i in range(last - first):
        b = np.uint64(first + i)
        dx, dy, dz = _ring_ray(np.float64(cosines[b]), np.float64(sines[b]), h, u)
        ix, iy, iz = 1.0 / dx, 1.0 / dy, 1.0 / dz
        x0, x1 = (-1.0 - o[0]) * ix, (1.0 - o[0]) * ix
        y0, y1 = (-1.0 - o[1]) * iy, (1.0 - o[1]) * iy
        z0, z1 = (-1.0 - o[2]) * iz, (1.0 - o[2]) * iz
        near = max(max(min(x0, x1), min(y0, y1)), min(z0, z1))
        far = min(min(max(x0, x1), max(y0, y1)), max(z0, z1))
        best[b], who[b] = _nearer(_interval_hit(near, far), best[b], who[b], code)


@numba.njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _cylinder_band(
    first: int, last: int, cosines: np.ndarray, sines: np.ndarray, h: tuple, u: tuple,
    o: tuple, best: np.ndarray, who: np.ndarray, code: int,
) -> None:  # fmt: skip
    """Rings first .. last - 1 against the unit cylinder x^2 + y^2 <= 1, |z| <= 1: the ray's
    interval inside the infinite cylinder (a quadratic; a ray along the axis is inside it
    everywhere or nowhere) cut by the slab |z| <= 1, as for a box."""
    constant = o[0] * o[0] + o[1] * o[1] - 1.0
    for i in range(last - first):
        b = np.uint64(first + i)
        dx, dy, dz = _ring_ray(np.float64(cosines[b]), np.float64(sines[b]), h, u)
        a = dx * dx + dy * dy
        half_b = o[0] * dx + o[1] * dy
        root = math.sqrt(half_b * half_b - a * constant)  # NaN: a miss
        along_axis = a == 0.0
        inverse = 1.0 / a
        side_near = -np.inf if along_axis else (-half_b - root) * inverse
        side_far = np.inf if along_axis else (-half_b + root) * inverse
        outside = along_axis & (constant > 0.0)
        iz = 1.0 / dz
        z0, z1 = (-1.0 - o[2]) * iz, (1.0 - o[2]) * iz
        near = max(side_near, min(z0, z1))
        far = min(side_far, max(z0, z1))
        t = np.inf if outside else _interval_hit(near, far)
        best[b], who[b] = _nearer(t, best[b], who[b], code)


@numba.njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _ring_band(sines: np.ndarray, low: float, high: float) -> tuple[int, int]:
    """The rings (sines descending with the ring) whose sine lies in [low, high]."""
    lo, hi = 0, sines.shape[0]
    while lo < hi:
        middle = (lo + hi) // 2
        if sines[middle] > high:
            lo = middle + 1
        else:
            hi = middle
    first = lo
    hi = sines.shape[0]
    while lo < hi:
        middle = (lo + hi) // 2
        if sines[middle] >= low:
            lo = middle + 1
        else:
            hi = middle
    return first, lo


@numba.njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _primitive_normal(rows: np.ndarray, q: int, hit: tuple) -> tuple[float, float, float]:
    """Outward unit normal (world) of sphere, ellipsoid, cylinder or box q at the world point
    `hit` on its surface: the gradient of its unit form (a box: the face of the largest
    unit-form coordinate; a cylinder: its cap or its side, whichever the point is nearer in
    unit form), through the transpose of the world-to-unit map."""
    cx, cy, cz = hit[0] - rows[q, 1], hit[1] - rows[q, 2], hit[2] - rows[q, 3]
    gx = rows[q, 4] * cx + rows[q, 5] * cy + rows[q, 6] * cz
    gy = rows[q, 7] * cx + rows[q, 8] * cy + rows[q, 9] * cz
    gz = rows[q, 10] * cx + rows[q, 11] * cy + rows[q, 12] * cz
    kind = int(rows[q, 0])
    if kind == primitives.CYLINDER:  # a cap where |z| is the larger, else the side
        if abs(gz) >= math.sqrt(gx * gx + gy * gy):
            gx, gy, gz = 0.0, 0.0, math.copysign(1.0, gz)
        else:
            gz = 0.0
    elif kind == primitives.BOX:
        if abs(gx) >= abs(gy) and abs(gx) >= abs(gz):
            gx, gy, gz = math.copysign(1.0, gx), 0.0, 0.0
        elif abs(gy) >= abs(gz):
            gx, gy, gz = 0.0, math.copysign(1.0, gy), 0.0
        else:
            gx, gy, gz = 0.0, 0.0, math.copysign(1.0, gz)
    wx = rows[q, 4] * gx + rows[q, 7] * gy + rows[q, 10] * gz
    wy = rows[q, 5] * gx + rows[q, 8] * gy + rows[q, 11] * gz
    wz = rows[q, 6] * gx + rows[q, 9] * gy + rows[q, 12] * gz
    inverse = 1.0 / math.sqrt(wx * wx + wy * wy + wz * wz)
    return wx * inverse, wy * inverse, wz * inverse


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _primitives(
    rows: np.ndarray,
    plane_count: int,
    count: int,
    candidates: np.ndarray,
    sine_low: np.ndarray,
    sine_high: np.ndarray,
    origin: tuple,
    h: tuple,
    u: tuple,
    cosines: np.ndarray,
    sines: np.ndarray,
    best: np.ndarray,
    who: np.ndarray,
    normal: np.ndarray,
) -> None:
    """The column's candidate primitives (candidates[:count], with their bands of sines) over
    their bands of rings: nearer hits into best / who; capsules also write their
    normal (the others' are found from the hit point, _primitive_normal)."""
    for c in range(count):
        q = candidates[c]
        first, last = _ring_band(sines, sine_low[c], sine_high[c])
        if first >= last:
            continue
        row = primitives.row_values(rows, q)
        o = primitives.unit_origin(row, origin[0], origin[1], origin[2])
        unit_h = (
            row[4] * h[0] + row[5] * h[1] + row[6] * h[2],
            row[7] * h[0] + row[8] * h[1] + row[9] * h[2],
            row[10] * h[0] + row[11] * h[1] + row[12] * h[2],
        )
        unit_u = (
            row[4] * u[0] + row[5] * u[1] + row[6] * u[2],
            row[7] * u[0] + row[8] * u[1] + row[9] * u[2],
            row[10] * u[0] + row[11] * u[1] + row[12] * u[2],
        )
        kind, code = int(row[0]), plane_count + q
        if kind == primitives.SPHERE or kind == primitives.ELLIPSOID:
            _quadric_band(first, last, cosines, sines, unit_h, unit_u, o, best, who, code)
        elif kind == primitives.BOX:
            _box_band(first, last, cosines, sines, unit_h, unit_u, o, best, who, code)
        elif kind == primitives.CYLINDER:
            _cylinder_band(first, last, cosines, sines, unit_h, unit_u, o, best, who, code)
        else:  # capsules: one ray at a time, world directions
            for b in range(first, last):
                qx, qy, qz = _ring_ray(np.float64(cosines[b]), np.float64(sines[b]), h, u)
                t, nx, ny, nz = primitives.unit_hit(row, o[0], o[1], o[2], qx, qy, qz, best[b])
                if t < best[b]:
                    best[b], who[b] = t, code
                    normal[b, 0], normal[b, 1], normal[b, 2] = nx, ny, nz


@numba.njit(cache=True, nogil=True)
def _triangles(
    scene: TriangleScene,
    rings: np.ndarray,
    origin: tuple,
    h: tuple,
    u: tuple,
    cosines: np.ndarray,
    sines: np.ndarray,
    best: np.ndarray,
    who: np.ndarray,
    triangle: np.ndarray,
    normal: np.ndarray,
    ray: np.ndarray,
    packet: np.ndarray,
    words: np.ndarray,
    valid: np.ndarray,
) -> None:
    """The column's cast rings (`rings`) meet the Embree scene within their nearest hits, in
    packets of 8: a triangle at or before a hit takes its place (who TRIANGLE, its geometry id
    into triangle, its normal into normal). Rays as float32, as Embree takes them."""
    hit_normal = np.empty(3, dtype=np.float32)
    function, handle = np.uintp(scene.intersect8), np.uintp(scene.handle)
    ray[0], ray[1], ray[2] = origin[0], origin[1], origin[2]
    for start in range(0, rings.shape[0], embree.PACKET):
        lanes = min(embree.PACKET, rings.shape[0] - start)
        for lane in range(embree.PACKET):
            if lane < lanes:
                b = rings[start + lane]
                ray[3], ray[4], ray[5] = _ring_ray(
                    np.float64(cosines[b]), np.float64(sines[b]), h, u
                )
                valid[lane] = -1
                embree.load_ray(packet, words, lane, ray, np.float32(best[b]))
            else:
                valid[lane] = 0
        embree.intersect8_call(function, valid.ctypes.data, handle, packet.ctypes.data)
        for lane in range(lanes):
            far, geometry = embree.read_hit(packet, words, lane, hit_normal)
            if geometry != embree.MISS:
                b = rings[start + lane]
                best[b], who[b], triangle[b] = far, TRIANGLE, geometry
                normal[b, 0], normal[b, 1], normal[b, 2] = (
                    hit_normal[0], hit_normal[1], hit_normal[2],
                )  # fmt: skip


@numba.njit(cache=True, nogil=True, error_model="numpy")
def trace_columns(
    scene: TriangleScene,
    exact: ExactShapes,
    first_column: int,
    last_column: int,
    sweep: SweepPose,
    beams: Beams,
    noise_key: np.int64,
    ranges: RangeModel,
    model: PointModel,
    out: np.ndarray,
) -> int:
    """Cast columns first_column .. last_column - 1 of a sweep and write the points of their
    cast rays into `out` (POINT_DTYPE, from row 0, in cast order); return their count.

    A ring's range is its distance plus noise[noise_draw(noise_key, ray_id)] (noise_key < 0:
    none), quantised and kept within [min_range, max_range] (ray_kernels.measure_ranges); its
    point as ray_kernels.write_points writes it (labels, intensity, the slope label)."""
    planes, plane_geometry = exact.planes, exact.plane_geometry
    rows, rows_geometry = exact.primitives, exact.primitive_geometry
    plane_count = planes.shape[0]
    cosines, sines = beams.cos_altitude, beams.sin_altitude
    column_start, cast_ring = beams.column_start, beams.ring
    origins, horizontal, up = sweep.origins, sweep.horizontal, sweep.up
    moving_origin, moving_up = origins.shape[0] > 1, up.shape[0] > 1
    noise, resolution = ranges.noise, ranges.resolution
    min_range, max_range = ranges.min_range, ranges.max_range
    noisy = noise_key >= 0
    inverse = np.float32(1.0) / resolution if resolution > 0 else np.float32(0.0)
    axes, offset, class_of = model.column_axes, model.column_offset, model.class_of
    column_count = axes.shape[0]
    reflectivity, traversable_of, geom_of = model.reflectivity, model.traversable_of, model.geom_of
    min_slope_cosine, terrain_geometry = model.min_slope_cosine, model.terrain_geometry
    terrain_flat, terrain_grid = model.terrain_flat, model.terrain_grid
    # Per column scratch, per ring.
    ring_count = cosines.shape[0]
    best = np.empty(ring_count)
    who = np.empty(ring_count, dtype=np.int64)
    triangle = np.empty(ring_count, dtype=np.uint32)
    normal = np.empty((ring_count, 3))
    jitter = np.zeros(ring_count, dtype=np.float32)
    ray = np.empty(6, dtype=np.float32)
    packet, words, valid = embree.aligned_packet()
    primitive_count = rows.shape[0]
    candidates, subset = np.empty(primitive_count, np.int64), np.empty(primitive_count, np.int64)
    sine_low, sine_high = np.empty(primitive_count), np.empty(primitive_count)
    table = np.empty((primitives.FAN_FIELDS, primitive_count))
    spheres, clearance = primitives.sphere_table(rows), np.empty(primitive_count)
    fan_origin, fan_forward, fan_up = np.empty(3), np.empty(3), np.empty(3)
    group_origin, group_normal = np.empty(3), np.empty(3)
    group, subset_count, count = -1, 0, 0
    for j in range(first_column, last_column):
        first, last = column_start[j], column_start[j + 1]
        if first == last:
            continue
        o, v = (j if moving_origin else 0), (j if moving_up else 0)
        origin = (np.float64(origins[o, 0]), np.float64(origins[o, 1]), np.float64(origins[o, 2]))
        h = (
            np.float64(horizontal[j, 0]),
            np.float64(horizontal[j, 1]),
            np.float64(horizontal[j, 2]),
        )
        u = (np.float64(up[v, 0]), np.float64(up[v, 1]), np.float64(up[v, 2]))
        best[:] = np.inf
        who[:] = NONE
        _planes(planes, origin, h, u, cosines, sines, best, who)
        if primitive_count > 0:
            if j // _FAN_GROUP != group:  # a new group of columns: the primitives near its fans
                group = j // _FAN_GROUP
                subset_count = _group_subset(
                    spheres, sweep, group * _FAN_GROUP, group_origin, group_normal, subset,
                    clearance,
                )  # fmt: skip
                primitives.fan_table(rows, subset, subset_count, table)
            for axis in range(3):
                fan_origin[axis], fan_forward[axis], fan_up[axis] = origin[axis], h[axis], u[axis]
            candidate_count = primitives.fan_candidates(
                table, subset, subset_count, fan_origin, fan_forward, fan_up,
                candidates, sine_low, sine_high,
            )  # fmt: skip
            _primitives(
                rows, plane_count, candidate_count, candidates, sine_low, sine_high,
                origin, h, u, cosines, sines, best, who, normal,
            )  # fmt: skip
        if scene.meshes > 0:
            _triangles(
                scene, cast_ring[first:last], origin, h, u, cosines, sines, best, who,
                triangle, normal, ray, packet, words, valid,
            )  # fmt: skip
        if noisy:  # the column's draws first, in a loop of independent table loads
            for i in range(last - first):
                ray_id = np.int64(cast_ring[first + i]) * column_count + j  # ring-major
                jitter[i] = noise[noise_draw(noise_key, ray_id)]
        column_time = offset[j]
        for k in range(first, last):  # the column's cast rays: measure, write
            b = cast_ring[k]
            hit = who[b]
            if hit == NONE:
                continue
            d = np.float32(best[b])
            if noisy:
                d = d + jitter[k - first]
            if resolution > 0:
                d = np.float32(np.rint(d * inverse)) * resolution
            if not (d >= min_range and d <= max_range):
                continue
            c = np.float64(cosines[b])
            dx, dy, dz = _ring_ray(c, np.float64(sines[b]), h, u)
            if hit == TRIANGLE:
                g = triangle[b]
                nx, ny, nz = normal[b, 0], normal[b, 1], normal[b, 2]
            elif hit < plane_count:
                g = plane_geometry[hit]
                nx, ny, nz = planes[hit, 9], planes[hit, 10], planes[hit, 11]
            else:
                q = hit - plane_count
                g = rows_geometry[q]
                kind = int(rows[q, 0])
                if kind != primitives.CAPSULE:  # capsules wrote their normal
                    t = best[b]
                    point_at = (origin[0] + t * dx, origin[1] + t * dy, origin[2] + t * dz)
                    nx, ny, nz = _primitive_normal(rows, q, point_at)
                else:
                    nx, ny, nz = normal[b, 0], normal[b, 1], normal[b, 2]
            along = nx * dx + ny * dy + nz * dz
            upward = nz if along <= 0 else -nz
            label = class_of[g]
            point = out[count]
            point.x = d * np.float32(c * axes[j, 0])
            point.y = d * np.float32(c * axes[j, 1])
            point.z = d * sines[b]
            point.range = d
            point.ring = b
            point.column = j
            point.t = column_time
            point.intensity = reflectivity[label] * abs(along)
            point.label = label
            t = best[b]
            flat = slope_flat(
                g, upward, origin[0] + t * dx, origin[1] + t * dy,
                terrain_geometry, terrain_flat, terrain_grid, min_slope_cosine,
            )  # fmt: skip
            point.traversable = traversable_of[g] and flat
            point.geom = geom_of[g]
            count += 1
    return count
