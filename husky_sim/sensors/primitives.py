"""Rays against MuJoCo's primitives in closed form: spheres, capsules, ellipsoids, cylinders, boxes.

A ray costs the same whatever the curvature: the surface is MuJoCo's own, not a tessellation of
it (510,724 triangles at 3 mm for the obstacle course's 318 tree crowns, trunks and rocks).
Each primitive is one row of PRIMITIVE_ROW float64 (`primitive_rows`): its MuJoCo geom type,
centre (3), rotation (9, row-major, world-from-geom), size (3, geom_size as MuJoCo reads it)
and bounding radius. A ray (origin, direction; distances in units of the direction's length,
as everywhere in the ray caster) is moved into the geom frame and met there as MuJoCo's
mju_rayGeom meets it: the nearest t >= 0, so a ray from inside meets the surface on its way
out; the normal is the outward unit normal, world frame. Arithmetic in float64.

Which primitives a ray is tested against (ray_kernels.nearest_exact): all of them; a LiDAR
column first keeps only the primitives whose bounding sphere crosses the column's fan (the
half-plane its rays sweep) and, of each, only the rays within the band of altitudes that can
meet it (`fan_candidates`: 8 of 347 per column on the obstacle course, 1.5 rays in 128 per
candidate). The functions of one ray are inlined and take scalars (a call that passes arrays
costs reference counts per ray), with numpy's error model: a zero direction is a miss, not a
ZeroDivisionError.
"""

from __future__ import annotations

import math

import mujoco
import numba
import numpy as np

PRIMITIVE_ROW = 17
KIND, CENTRE, TO_UNIT, SIZE, BOUND = 0, 1, 4, 13, 16
SPHERE = int(mujoco.mjtGeom.mjGEOM_SPHERE)
CAPSULE = int(mujoco.mjtGeom.mjGEOM_CAPSULE)
ELLIPSOID = int(mujoco.mjtGeom.mjGEOM_ELLIPSOID)
CYLINDER = int(mujoco.mjtGeom.mjGEOM_CYLINDER)
BOX = int(mujoco.mjtGeom.mjGEOM_BOX)
KINDS = (SPHERE, CAPSULE, ELLIPSOID, CYLINDER, BOX)


def unit_scale(kind: int, size: np.ndarray) -> np.ndarray:
    """Per-axis scale (m) that maps the primitive onto its unit form: the unit sphere (sphere,
    ellipsoid), the unit cylinder (|z| <= 1), the unit-radius capsule, the unit cube."""
    if kind == SPHERE or kind == CAPSULE:
        return np.full(3, size[0])
    if kind == CYLINDER:
        return np.array([size[0], size[0], size[1]])
    return np.asarray(size[:3], dtype=np.float64)


def bounding_radius(kind: int, size: np.ndarray) -> float:
    """Radius (m) of a sphere about the geom centre that holds the primitive."""
    if kind == SPHERE:
        return float(size[0])
    if kind == CAPSULE:
        return float(size[0] + size[1])
    if kind == CYLINDER:
        return float(math.hypot(size[0], size[1]))
    if kind == ELLIPSOID:
        return float(np.max(size[:3]))
    if kind == BOX:
        return float(np.linalg.norm(size[:3]))
    raise ValueError(f"geom type {kind} is not a closed-form primitive")


def primitive_rows(model: mujoco.MjModel, posed: mujoco.MjData, geom_ids: np.ndarray) -> np.ndarray:
    """Rows (len(geom_ids), PRIMITIVE_ROW) of these primitive geoms at the poses of `posed`:
    kind, centre, the world-to-unit-form matrix diag(1 / unit_scale) R^T (row-major; R the
    geom's world-from-geom rotation), size, bounding radius."""
    rows = np.zeros((len(geom_ids), PRIMITIVE_ROW))
    for row, geom_id in enumerate(geom_ids):
        kind = int(model.geom_type[geom_id])
        size = model.geom_size[geom_id]
        rotation = posed.geom_xmat[geom_id].reshape(3, 3)
        rows[row, KIND] = kind
        rows[row, CENTRE : CENTRE + 3] = posed.geom_xpos[geom_id]
        rows[row, TO_UNIT : TO_UNIT + 9] = (rotation.T / unit_scale(kind, size)[:, None]).ravel()
        rows[row, SIZE : SIZE + 3] = size
        rows[row, BOUND] = bounding_radius(kind, size)
    return rows


@numba.njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _first_root(a: float, b: float, c: float) -> tuple[float, float]:
    """Roots of a t^2 + 2 b t + c = 0 (a > 0), smaller first; (inf, inf) for none."""
    discriminant = b * b - a * c
    if discriminant < 0.0:
        return np.inf, np.inf
    root = math.sqrt(discriminant)
    return (-b - root) / a, (-b + root) / a


@numba.njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _sphere(
    ox: float, oy: float, oz: float, dx: float, dy: float, dz: float, radius: float, best: float
) -> float:
    """Nearest t in [0, best) of the sphere of `radius` at the origin; best when none."""
    near, far = _first_root(
        dx * dx + dy * dy + dz * dz,
        ox * dx + oy * dy + oz * dz,
        ox * ox + oy * oy + oz * oz - radius * radius,
    )
    if 0.0 <= near < best:
        return near
    if near < 0.0 <= far < best:
        return far
    return best


@numba.njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _side(
    ox: float, oy: float, oz: float, dx: float, dy: float, dz: float, radius: float, half: float,
    best: float,
) -> float:  # fmt: skip
    """Nearest t in [0, best) on the side x^2 + y^2 = radius^2, |z| <= half; best when none."""
    a = dx * dx + dy * dy
    if a <= 0.0:
        return best
    near, far = _first_root(a, ox * dx + oy * dy, ox * ox + oy * oy - radius * radius)
    for t in (near, far):
        if 0.0 <= t < best and abs(oz + t * dz) <= half:
            return t
    return best


@numba.njit(cache=True, nogil=True, inline="always", error_model="numpy")
def row_values(rows: np.ndarray, p: int) -> tuple:
    """Row p of `rows` as a tuple of PRIMITIVE_ROW floats: values, which inlined functions take
    without the reference counts an array argument costs them on every call."""
    return (
        rows[p, 0], rows[p, 1], rows[p, 2], rows[p, 3], rows[p, 4], rows[p, 5], rows[p, 6],
        rows[p, 7], rows[p, 8], rows[p, 9], rows[p, 10], rows[p, 11], rows[p, 12], rows[p, 13],
        rows[p, 14], rows[p, 15], rows[p, 16],
    )  # fmt: skip


@numba.njit(cache=True, nogil=True, inline="always", error_model="numpy")
def unit_origin(row: tuple, px: float, py: float, pz: float) -> tuple[float, float, float]:
    """The point (px, py, pz) (world) in the unit frame of primitive `row` (row_values)."""
    cx, cy, cz = px - row[1], py - row[2], pz - row[3]
    return (
        row[4] * cx + row[5] * cy + row[6] * cz,
        row[7] * cx + row[8] * cy + row[9] * cz,
        row[10] * cx + row[11] * cy + row[12] * cz,
    )


@numba.njit(cache=True, nogil=True, inline="always", error_model="numpy")
def unit_hit(
    row: tuple,
    ox: float,
    oy: float,
    oz: float,
    qx: float,
    qy: float,
    qz: float,
    best: float,
) -> tuple[float, float, float, float]:
    """Nearest t in [0, best) of the ray from (ox, oy, oz) (unit_origin: the origin in the unit
    frame) along (qx, qy, qz) (world) on primitive `row` (row_values), with its outward unit
    normal (world); (best, 0, 0, 0) when none."""
    # Literal indices: a tuple is indexed at compile time (KIND 0, CENTRE 1, TO_UNIT 4, SIZE 13).
    dx = row[4] * qx + row[5] * qy + row[6] * qz
    dy = row[7] * qx + row[8] * qy + row[9] * qz
    dz = row[10] * qx + row[11] * qy + row[12] * qz
    kind = int(row[0])
    t = best
    gx = gy = gz = 0.0  # gradient of the unit form at the hit
    if kind == SPHERE or kind == ELLIPSOID:  # most primitives: the lean path, misses first
        a = dx * dx + dy * dy + dz * dz
        b = ox * dx + oy * dy + oz * dz
        discriminant = b * b - a * (ox * ox + oy * oy + oz * oz - 1.0)
        if not discriminant >= 0.0:
            return best, 0.0, 0.0, 0.0
        root = math.sqrt(discriminant)
        t = (-b - root) / a
        if t < 0.0:
            t = (-b + root) / a
        if not 0.0 <= t < best:
            return best, 0.0, 0.0, 0.0
        gx, gy, gz = ox + t * dx, oy + t * dy, oz + t * dz
    elif kind == CYLINDER or kind == CAPSULE:
        half = 1.0 if kind == CYLINDER else row[14] / row[13]
        t = _side(ox, oy, oz, dx, dy, dz, 1.0, half, best)
        gx, gy = ox + t * dx, oy + t * dy
        for end in (-1.0, 1.0):
            if kind == CYLINDER:
                if dz != 0.0:
                    cap = (end - oz) / dz
                    hx, hy = ox + cap * dx, oy + cap * dy
                    if 0.0 <= cap < t and hx * hx + hy * hy <= 1.0:
                        t, gx, gy, gz = cap, 0.0, 0.0, end
            else:
                cap = _sphere(ox, oy, oz - end * half, dx, dy, dz, 1.0, t)
                if cap < t and end * (oz + cap * dz) >= half:
                    t = cap
                    gx, gy, gz = ox + t * dx, oy + t * dy, oz + t * dz - end * half
    elif kind == BOX:
        near, far, near_axis, far_axis = -np.inf, np.inf, -1, -1
        for axis in range(3):
            o = ox if axis == 0 else (oy if axis == 1 else oz)
            d = dx if axis == 0 else (dy if axis == 1 else dz)
            if d == 0.0:
                if abs(o) > 1.0:
                    return best, 0.0, 0.0, 0.0
                continue
            low, high = (-1.0 - o) / d, (1.0 - o) / d
            if low > high:
                low, high = high, low
            if low > near:
                near, near_axis = low, axis
            if high < far:
                far, far_axis = high, axis
        if near > far:
            return best, 0.0, 0.0, 0.0
        axis, sign, t = near_axis, -1.0, near
        if near < 0.0:
            axis, sign, t = far_axis, 1.0, far
        if not 0.0 <= t < best:
            return best, 0.0, 0.0, 0.0
        d = dx if axis == 0 else (dy if axis == 1 else dz)
        component = sign * (1.0 if d > 0.0 else -1.0)
        if axis == 0:
            gx = component
        elif axis == 1:
            gy = component
        else:
            gz = component
    if not t < best:
        return best, 0.0, 0.0, 0.0
    # World normal: the unit form's gradient through the transpose of the world-to-unit map.
    wx = row[4] * gx + row[7] * gy + row[10] * gz
    wy = row[5] * gx + row[8] * gy + row[11] * gz
    wz = row[6] * gx + row[9] * gy + row[12] * gz
    inverse = 1.0 / math.sqrt(wx * wx + wy * wy + wz * wz)
    return t, wx * inverse, wy * inverse, wz * inverse


# The fan table (fan_table): per primitive of a group's subset, one column of FAN_FIELDS
# float64, so that a column's fan meets the whole subset in one loop that compiles to vector
# code. Its centre, bounding radius + 1 mm, and its support function as weights of a = A n
# (A: rows of the world-to-unit map, scaled per kind): extent(n) = EXTENT_L2 * |(a0, a1,
# EXTENT_Z2 * a2)| + EXTENT_L1 * (|a0| + |a1|) + EXTENT_Z1 * |a2| + EXTENT_CONSTANT.
FAN_CENTRE, FAN_REACH, FAN_A = 0, 3, 4
EXTENT_L2, EXTENT_Z2, EXTENT_L1, EXTENT_Z1, EXTENT_CONSTANT = 13, 14, 15, 16, 17
FAN_FIELDS = 18


@numba.njit(cache=True, nogil=True, error_model="numpy")
def fan_table(rows: np.ndarray, subset: np.ndarray, count: int, table: np.ndarray) -> None:
    """The fan table (FAN_FIELDS, >= count) of the primitives subset[:count] (rows), in
    subset order. Half a primitive's width along a unit world direction n is its support
    function: with m = M n (M the world-to-unit map diag(1 / scale) R^T) and s its size, an
    ellipsoid's |s^2 m|, a box's sum of s_i^2 |m_i|, a cylinder's r^2 |(m0, m1)| + h^2 |m2|,
    a capsule's r + h r |m2|, a sphere's r. Trunks and crowns are narrow across a vertical
    fan, far narrower than their bounding spheres (by 5x for a 0.3 m x 3 m trunk)."""
    table[:, :count] = 0.0
    for i in range(count):
        p = subset[i]
        kind = int(rows[p, KIND])
        sx, sy, sz = rows[p, SIZE], rows[p, SIZE + 1], rows[p, SIZE + 2]
        table[FAN_CENTRE, i] = rows[p, CENTRE]
        table[FAN_CENTRE + 1, i] = rows[p, CENTRE + 1]
        table[FAN_CENTRE + 2, i] = rows[p, CENTRE + 2]
        table[FAN_REACH, i] = rows[p, BOUND] + 1e-3
        w0, w1, w2 = 0.0, 0.0, 0.0
        if kind == ELLIPSOID:
            w0, w1, w2 = sx * sx, sy * sy, sz * sz
            table[EXTENT_L2, i], table[EXTENT_Z2, i] = 1.0, 1.0
        elif kind == BOX:
            w0, w1, w2 = sx * sx, sy * sy, sz * sz
            table[EXTENT_L1, i], table[EXTENT_Z1, i] = 1.0, 1.0
        elif kind == CYLINDER:
            w0, w1, w2 = sx * sx, sx * sx, sy * sy
            table[EXTENT_L2, i], table[EXTENT_Z1, i] = 1.0, 1.0
        elif kind == CAPSULE:
            w2 = sy * sx
            table[EXTENT_Z1, i], table[EXTENT_CONSTANT, i] = 1.0, sx
        else:  # sphere
            table[EXTENT_CONSTANT, i] = sx
        for axis in range(3):
            table[FAN_A + axis, i] = w0 * rows[p, TO_UNIT + axis]
            table[FAN_A + 3 + axis, i] = w1 * rows[p, TO_UNIT + 3 + axis]
            table[FAN_A + 6 + axis, i] = w2 * rows[p, TO_UNIT + 6 + axis]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def fan_candidates(
    table: np.ndarray,
    subset: np.ndarray,
    subset_count: int,
    origin: np.ndarray,
    forward: np.ndarray,
    up: np.ndarray,
    candidates: np.ndarray,
    sine_low: np.ndarray,
    sine_high: np.ndarray,
) -> int:
    """The primitives of subset[:subset_count] (group_candidates; `table` their fan_table) that
    cross the fan {origin + a forward + b up : a >= 0} (unit forward and up, world; the
    primitive's own extent across the fan's plane, and its bounding sphere in front): their
    indices into candidates (from 0), in subset order, with the sines of the lowest and highest
    altitude (angle from forward toward up) of a fan ray that can meet that sphere into
    sine_low, sine_high; their count. Conservative by 1 mm and 1e-4 rad, so that rays a
    float32 rounding off the fan are kept too.

    The whole subset in one branch-free loop first (sine_low / sine_high hold the band, or
    NaN: dropped, or +inf: the disc reaches behind the origin, left to the loop after)."""
    nx = forward[1] * up[2] - forward[2] * up[1]
    ny = forward[2] * up[0] - forward[0] * up[2]
    nz = forward[0] * up[1] - forward[1] * up[0]
    length = math.sqrt(nx * nx + ny * ny + nz * nz)
    nx, ny, nz = nx / length, ny / length, nz / length
    ox, oy, oz = origin[0], origin[1], origin[2]
    fx, fy, fz, ux, uy, uz = forward[0], forward[1], forward[2], up[0], up[1], up[2]
    for k in range(subset_count):
        i = np.uint64(k)  # unsigned: no wraparound test, so the loop vectorises
        wx = table[FAN_CENTRE, i] - ox
        wy = table[FAN_CENTRE + 1, i] - oy
        wz = table[FAN_CENTRE + 2, i] - oz
        reach = table[FAN_REACH, i]
        a0 = table[FAN_A, i] * nx + table[FAN_A + 1, i] * ny + table[FAN_A + 2, i] * nz
        a1 = table[FAN_A + 3, i] * nx + table[FAN_A + 4, i] * ny + table[FAN_A + 5, i] * nz
        a2 = table[FAN_A + 6, i] * nx + table[FAN_A + 7, i] * ny + table[FAN_A + 8, i] * nz
        z2 = table[EXTENT_Z2, i] * a2
        width = (
            table[EXTENT_L2, i] * math.sqrt(a0 * a0 + a1 * a1 + z2 * z2)
            + table[EXTENT_L1, i] * (abs(a0) + abs(a1))
            + table[EXTENT_Z1, i] * abs(a2)
            + table[EXTENT_CONSTANT, i]
        )
        across = abs(wx * nx + wy * ny + wz * nz)
        x = wx * fx + wy * fy + wz * fz
        y = wx * ux + wy * uy + wz * uz
        # The sphere cuts the fan's plane in a disc of radius `disc` about (x, y); in front
        # of the origin, its angular range in closed form: sin(heading +- half), heading =
        # atan2(y, x), sin(half) = disc / |(x, y)|; 1e-4 on the sine covers 1e-4 rad.
        disc = math.sqrt(max(reach * reach - across * across, 0.0)) + 1e-3
        squared = x * x + y * y
        leg = math.sqrt(max(squared - disc * disc, 0.0))
        low = (y * leg - x * disc) / squared - 1e-4
        high = (y * leg + x * disc) / squared + 1e-4
        kept = (across <= reach) & (across <= width + 1e-3) & (x >= -reach)
        front = x > disc
        sine_low[i] = (low if front else np.inf) if kept else np.nan
        sine_high[i] = high if front else disc
    count = 0
    for k in range(subset_count):
        low, high = sine_low[k], sine_high[k]
        if low != low:  # NaN: dropped
            continue
        if low == np.inf:  # the disc reaches behind the origin: its range with trigonometry
            wx = table[FAN_CENTRE, k] - ox
            wy = table[FAN_CENTRE + 1, k] - oy
            wz = table[FAN_CENTRE + 2, k] - oz
            x = wx * fx + wy * fy + wz * fz
            y = wx * ux + wy * uy + wz * uz
            disc, centre = high, math.hypot(x, y)
            low, high = -2.0, 2.0
            if centre > disc:
                heading, half = math.atan2(y, x), math.asin(disc / centre) + 1e-4
                if heading - half >= 0.5 * math.pi or heading + half <= -0.5 * math.pi:
                    continue
                if heading - half > -0.5 * math.pi:
                    low = math.sin(heading - half)
                if heading + half < 0.5 * math.pi:
                    high = math.sin(heading + half)
        candidates[count], sine_low[count], sine_high[count] = subset[k], low, high
        count += 1
    return count


@numba.njit(cache=True, nogil=True, error_model="numpy")
def sphere_table(rows: np.ndarray) -> np.ndarray:
    """The primitives' bounding spheres, float64 (4, Q): centre x, y, z and radius, a row each
    (group_candidates reads them in one vector loop)."""
    spheres = np.empty((4, rows.shape[0]))
    for p in range(rows.shape[0]):
        for axis in range(3):
            spheres[axis, p] = rows[p, CENTRE + axis]
        spheres[3, p] = rows[p, BOUND]
    return spheres


@numba.njit(cache=True, nogil=True, error_model="numpy")
def group_candidates(
    spheres: np.ndarray,
    origin: np.ndarray,
    plane_normal: np.ndarray,
    normal_spread: float,
    origin_spread: float,
    subset: np.ndarray,
    clearance: np.ndarray,
) -> int:
    """The primitives (indices into subset, ascending; their count) that fan_candidates may keep
    for any of a group of neighbouring fans: fans whose origins lie within origin_spread (m) of
    `origin` and whose plane normals within normal_spread (|n - plane_normal|) of the unit
    plane_normal, world. A primitive is dropped only when its bounding sphere (spheres:
    sphere_table) clears every such plane (|w . n| >= |w . plane_normal| - |w| normal_spread -
    origin_spread); clearance: scratch (>= Q,), filled in one vector loop first."""
    ox, oy, oz = origin[0], origin[1], origin[2]
    nx, ny, nz = plane_normal[0], plane_normal[1], plane_normal[2]
    for k in range(spheres.shape[1]):
        p = np.uint64(k)  # unsigned: no wraparound test, so the loop vectorises
        wx, wy, wz = spheres[0, p] - ox, spheres[1, p] - oy, spheres[2, p] - oz
        across = abs(wx * nx + wy * ny + wz * nz)
        clearance[p] = (
            across
            - math.sqrt(wx * wx + wy * wy + wz * wz) * normal_spread
            - origin_spread
            - spheres[3, p]
            - 2e-3
        )
    count = 0
    for p in range(spheres.shape[1]):
        if clearance[p] > 0.0:
            continue
        subset[count] = p
        count += 1
    return count
