"""Ray casting against a compiled world: exact shapes and a ray-engine scene, with MuJoCo as the
exact check.

`Raycaster.from_model` takes every geom the robot does not own, once per world, at the geom
poses of the given `MjData`. Planes (ray_kernels.nearest_planes, one-sided and unbounded at
size 0 as in MuJoCo) and the primitives (spheres, capsules, ellipsoids, cylinders, boxes:
husky_sim.sensors.primitives) are intersected in closed form; heightfields and meshes become
one triangle scene on a ray engine (husky_sim.sensors.ray_engines: the direct Embree binding,
or Open3D's ray caster where that cannot load; `engine_name` says which), whose rays stop at
the exact hit. (A world-sized quad made the Embree cast ~15 % slower than the exact plane; the
obstacle course's trees tessellated at 3 mm were 510,724 triangles.) With exact_primitives
False the primitives are tessellated so that the surface lies within `tolerance_m` of MuJoCo's
(the scene the bench compares against). `cast` answers a batch of
rays; `cast_exact` answers the same rays with `mujoco.mj_multiRay` on live geom poses (slow on
heightfields, kept as the reference). Both skip the same geoms: the robot's (by semantic class)
and those MuJoCo's own ray caster ignores (fully transparent ones). The engine is chosen when
the scene is built ($HUSKY_SIM_RAY_ENGINE, or the `engine` argument; see ray_engines).

The scene is static: geoms of moving non-robot bodies stay where they were at construction.
All positions are metres in the world frame. `map` runs work on the raycaster's threads (one per
core): the compiled ray loops of the Embree engine release the GIL.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from typing import NamedTuple, TypeVar

import mujoco
import numpy as np

from husky_sim.sensors import primitives, ray_kernels
from husky_sim.sensors.embree import MISS
from husky_sim.sensors.ray_engines import RayEngine, build_engine
from husky_sim.sim.semantics import CLASS_IDS, GeomSemantics

# Classes whose geoms are volumes rays pass into, not surfaces (left out of the scene).
POROUS_CLASSES = ("tall_grass",)

Item = TypeVar("Item")
Result = TypeVar("Result")


class RayHits(NamedTuple):
    """Nearest hit of each ray.

    distance: float32 (N,), along the ray in units of the direction's length (metres for unit
        directions); +inf where the ray hits nothing.
    geom_id: int32 (N,), MuJoCo geom id of the hit, -1 for a miss.
    normal: float32 (N, 3), unit surface normal at the hit, world frame (sign as the surface
        defines it, not necessarily facing the ray); zero for a miss.
    """

    distance: np.ndarray
    geom_id: np.ndarray
    normal: np.ndarray


class Raycaster:
    """Nearest-hit ray queries against the world geoms of a compiled model."""

    def __init__(
        self,
        model: mujoco.MjModel,
        engine: RayEngine,
        geom_of_geometry: np.ndarray,
        included: np.ndarray,
        triangle_count: int,
        threads: int = 0,
        exact: ray_kernels.ExactShapes | None = None,
    ) -> None:
        self.model = model
        self.engine = engine  # the committed scene (ray_engines.EmbreeEngine or Open3dEngine)
        self.geom_of_geometry = geom_of_geometry  # int32, geometry id -> geom id
        self.included = included  # bool (ngeom,), geoms present in the scene
        self.triangle_count = triangle_count
        # Worker threads of `map` (0: one per core this process may use).
        if threads <= 0:  # a sweep worker runs one LiDAR thread per process (sweep_workers)
            threads = int(os.environ.get("HUSKY_SIM_RAY_THREADS", "0") or 0)
        self.threads = threads if threads > 0 else len(os.sched_getaffinity(0))
        self._pool: ThreadPoolExecutor | None = None
        # Shapes met in closed form (planes, primitives), geometry ids after the meshes'.
        self.exact = exact or ray_kernels.no_exact_shapes()
        # geom id -> geometry id; the extra last entry (reached by geom -1) is a miss.
        self.geometry_of_geom = np.full(model.ngeom + 1, MISS, dtype=np.uint32)
        self.geometry_of_geom[geom_of_geometry] = np.arange(geom_of_geometry.size)
        # geometry id -> geom id; misses (MISS) are clipped onto the last entry.
        self._geom_lookup = np.append(geom_of_geometry, -1).astype(np.int32)

    @classmethod
    def from_model(
        cls,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        semantics: GeomSemantics,
        exclude_robot: bool = True,
        geom_groups: tuple[int, ...] | None = None,
        tolerance_m: float = 0.003,
        threads: int = 0,
        engine: str | None = None,
        exact_primitives: bool = True,
    ) -> Raycaster:
        """Build the scene from the geoms of `model` at the poses of `data` (its qpos and mocap).

        geom_groups: only geoms of these MuJoCo groups (all groups when None).
        tolerance_m: largest gap between a tessellated curved surface and the exact primitive
            (with exact_primitives False).
        exact_primitives: spheres, capsules, ellipsoids, cylinders and boxes are met in closed
            form (husky_sim.sensors.primitives); False tessellates them into the triangle scene
            (the scene before exact primitives, kept as a reference for the bench).
        threads: worker threads of `map` (0: one per core).
        engine: "embree", "open3d" or "auto" (ray_engines.build_engine; None: the environment's
            $HUSKY_SIM_RAY_ENGINE, read now).
        """
        if semantics.class_id.shape[0] != model.ngeom:
            raise ValueError(
                f"semantics covers {semantics.class_id.shape[0]} geoms, model has {model.ngeom}"
            )
        included = _included_geoms(model, semantics, exclude_robot, geom_groups)
        # Geom poses from the state itself, so a `data` not yet through mj_forward works too.
        posed = mujoco.MjData(model)
        posed.qpos[:] = data.qpos
        posed.mocap_pos[:] = data.mocap_pos
        posed.mocap_quat[:] = data.mocap_quat
        mujoco.mj_kinematics(model, posed)
        meshes: list[tuple[np.ndarray, np.ndarray]] = []
        geom_of_geometry: list[int] = []
        planes: list[tuple[int, np.ndarray]] = []
        closed_form: list[int] = []
        triangle_count = 0
        for geom_id in np.flatnonzero(included):
            rotation = posed.geom_xmat[geom_id].reshape(3, 3)
            if model.geom_type[geom_id] == mujoco.mjtGeom.mjGEOM_PLANE:
                planes.append((int(geom_id), _plane_row(model, posed, int(geom_id))))
                continue
            if exact_primitives and int(model.geom_type[geom_id]) in primitives.KINDS:
                closed_form.append(int(geom_id))
                continue
            vertices, triangles = tessellate_geom(model, int(geom_id), tolerance_m, 0.0)
            if triangles.shape[0] == 0:
                included[geom_id] = False
                continue
            meshes.append((vertices @ rotation.T + posed.geom_xpos[geom_id], triangles))
            geom_of_geometry.append(int(geom_id))
            triangle_count += int(triangles.shape[0])
        scene = build_engine(meshes, engine)
        # Planes, then primitives, are intersected exactly, under the ids that follow the meshes'.
        plane_rows = np.zeros((len(planes), ray_kernels.PLANE_ROW))
        plane_ids = np.arange(len(geom_of_geometry), len(geom_of_geometry) + len(planes))
        for row, (geom_id, plane) in enumerate(planes):
            plane_rows[row] = plane
            geom_of_geometry.append(geom_id)
        primitive_ids = np.arange(len(closed_form)) + len(geom_of_geometry)
        geom_of_geometry.extend(closed_form)
        exact = ray_kernels.ExactShapes(
            plane_rows,
            plane_ids.astype(np.uint32),
            primitives.primitive_rows(model, posed, np.asarray(closed_form, dtype=np.int64)),
            primitive_ids.astype(np.uint32),
        )
        return cls(
            model,
            scene,
            np.asarray(geom_of_geometry, dtype=np.int32),
            included,
            triangle_count,
            threads,
            exact,
        )

    @property
    def engine_name(self) -> str:
        """The ray engine in use: "embree" (direct binding) or "open3d" (fallback)."""
        return self.engine.name

    def map(self, function: Callable[[Item], Result], items: Iterable[Item]) -> list[Result]:
        """function over items, results in order: the last item on the calling thread, the
        others on `threads - 1` worker threads (one item per thread is the fastest split)."""
        items = list(items)
        if self.threads == 1 or len(items) < 2 or not self.engine.releases_gil:
            return [function(item) for item in items]
        if self._pool is None:
            self._pool = ThreadPoolExecutor(self.threads - 1, thread_name_prefix="raycaster")
        others = [self._pool.submit(function, item) for item in items[:-1]]
        last = function(items[-1])
        return [future.result() for future in others] + [last]

    def cast_raw(
        self, rays: np.ndarray, distance: np.ndarray, geometry: np.ndarray, normal: np.ndarray
    ) -> None:
        """Nearest hits of rays float32 (N, 6) (origin, direction; world frame, contiguous), in
        place: distance float32 (N,) (+inf for a miss), geometry ids uint32 (N,) (map them
        through `geom_of_geometry`; MISS for a miss) and unit normals float32 (N, 3)."""
        self.engine.cast(rays, self.exact, distance, geometry, normal)

    def geom_ids(self, geometry_ids: np.ndarray) -> np.ndarray:
        """MuJoCo geom ids (int32, -1 for a miss) of raw geometry ids."""
        last = np.uint32(self._geom_lookup.shape[0] - 1)
        return self._geom_lookup[np.minimum(geometry_ids, last)]

    def cast(self, origins: np.ndarray, directions: np.ndarray) -> RayHits:
        """Nearest hits of rays origins (N, 3) + t * directions (N, 3), world frame, via the
        ray engine."""
        origins, directions = _check_rays(origins, directions)
        count = origins.shape[0]
        rays = np.empty((count, 6), dtype=np.float32)
        rays[:, :3] = origins
        rays[:, 3:] = directions
        distance = np.empty(count, dtype=np.float32)
        geometry = np.empty(count, dtype=np.uint32)
        normal = np.empty((count, 3), dtype=np.float32)
        self.cast_raw(rays, distance, geometry, normal)
        return RayHits(distance, self.geom_ids(geometry), normal)

    def cast_exact(
        self, data: mujoco.MjData, origins: np.ndarray, directions: np.ndarray
    ) -> RayHits:
        """The same query through `mujoco.mj_multiRay` on the live geom poses of `data`.

        Rays sharing an origin (consecutive equal rows) go in one mj_multiRay call. A ray that
        hits a geom outside the scene (the robot) is continued past it with mj_ray.
        """
        origins, directions = _check_rays(origins, directions)
        count = origins.shape[0]
        origins64 = origins.astype(np.float64)
        directions64 = np.ascontiguousarray(directions, dtype=np.float64)
        distance = np.full(count, -1.0)
        geom_id = np.full(count, -1, dtype=np.int32)
        normal = np.zeros((count, 3))
        changes = np.flatnonzero(np.any(origins64[1:] != origins64[:-1], axis=1)) + 1
        starts = np.concatenate(([0], changes, [count]))
        # Groups holding no geom of the scene (tall grass's own group) are not cast at all: a
        # ray continued past a static geom could not exclude its body, the world's.
        groups = np.zeros(mujoco.mjNGROUP, dtype=np.uint8)
        groups[np.unique(self.model.geom_group[self.included])] = 1
        for start, stop in zip(starts[:-1], starts[1:], strict=True):
            mujoco.mj_multiRay(
                self.model,
                data,
                origins64[start],
                directions64[start:stop].ravel(),
                groups,
                1,
                -1,
                geom_id[start:stop],
                distance[start:stop],
                normal[start:stop].reshape(-1),
                int(stop - start),
                mujoco.mjMAXVAL,
            )
        self._continue_past_excluded(
            data, origins64, directions64, distance, geom_id, normal, groups
        )
        hit = geom_id >= 0
        distance = np.where(hit, distance, np.inf).astype(np.float32)
        normal[~hit] = 0.0
        return RayHits(distance, geom_id, normal.astype(np.float32))

    def _continue_past_excluded(
        self,
        data: mujoco.MjData,
        origins: np.ndarray,
        directions: np.ndarray,
        distance: np.ndarray,
        geom_id: np.ndarray,
        normal: np.ndarray,
        groups: np.ndarray,
        max_passes: int = 16,
    ) -> None:
        hit_geom = np.zeros(1, dtype=np.int32)
        hit_normal = np.zeros(3)
        for ray in np.flatnonzero((geom_id >= 0) & ~self.included[np.maximum(geom_id, 0)]):
            travelled = 0.0
            for _ in range(max_passes):
                if geom_id[ray] < 0 or self.included[geom_id[ray]]:
                    break
                # Restart a hair past the excluded surface, ignoring that geom's body.
                travelled += distance[ray] + 1e-6
                start = origins[ray] + travelled * directions[ray]
                body = int(self.model.geom_bodyid[geom_id[ray]])
                step = mujoco.mj_ray(
                    self.model, data, start, directions[ray], groups, 1, body, hit_geom, hit_normal
                )
                geom_id[ray] = hit_geom[0] if step >= 0 else -1
                distance[ray] = step
                normal[ray] = hit_normal
            if geom_id[ray] >= 0:
                distance[ray] += travelled


def _plane_row(model: mujoco.MjModel, posed: mujoco.MjData, geom_id: int) -> np.ndarray:
    """A plane geom as a ray_kernels.nearest_plane row: centre, x, y and normal axes, half sizes."""
    axes = posed.geom_xmat[geom_id].reshape(3, 3)
    size = model.geom_size[geom_id]
    return np.concatenate(
        [posed.geom_xpos[geom_id], axes[:, 0], axes[:, 1], axes[:, 2], np.maximum(size[:2], 0.0)]
    )


def _included_geoms(
    model: mujoco.MjModel,
    semantics: GeomSemantics,
    exclude_robot: bool,
    geom_groups: tuple[int, ...] | None,
) -> np.ndarray:
    included = np.ones(model.ngeom, dtype=bool)
    if exclude_robot:
        included &= ~semantics.is_robot
    if geom_groups is not None:
        included &= np.isin(model.geom_group, geom_groups)
    # Porous volumes (tall grass) are no surfaces: the LiDAR re-draws the returns through them
    # (husky_sim.sensors.tall_grass).
    for name in POROUS_CLASSES:
        if name in CLASS_IDS:
            included &= semantics.class_id != CLASS_IDS[name]
    # mj_ray ignores fully transparent geoms; the scene does the same so both agree.
    alpha = model.geom_rgba[:, 3].copy()
    material = model.geom_matid
    has_material = material >= 0
    alpha[has_material] = model.mat_rgba[material[has_material], 3]
    included &= alpha > 0
    return included


def _check_rays(origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    origins = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
    directions = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    if origins.shape != directions.shape:
        raise ValueError(f"origins {origins.shape} and directions {directions.shape} differ")
    if not (np.all(np.isfinite(origins)) and np.all(np.isfinite(directions))):
        raise ValueError("ray origins and directions must be finite")
    return origins, directions


# --- tessellation: geom-local vertices (V, 3) and triangles (T, 3) of one geom -----------------


def tessellate_geom(
    model: mujoco.MjModel, geom_id: int, tolerance_m: float, plane_half_extent_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Triangle mesh of one geom in its own frame (metres); empty for unsupported types."""
    kind = int(model.geom_type[geom_id])
    size = model.geom_size[geom_id]
    if kind == mujoco.mjtGeom.mjGEOM_PLANE:
        half_x = size[0] if size[0] > 0 else plane_half_extent_m
        half_y = size[1] if size[1] > 0 else plane_half_extent_m
        return _box(np.array([half_x, half_y, 0.0]))[0][:4], np.array([[0, 1, 2], [0, 2, 3]])
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return _box(size)
    if kind in (mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_CAPSULE):
        sides = _sides(size[0], tolerance_m)
        half_length = size[1] if kind == mujoco.mjtGeom.mjGEOM_CAPSULE else 0.0
        radii, heights = _sphere_profile(size[0] * _sphere_scale(sides), half_length, sides)
        return _lathe(radii, heights, sides)
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        sides = _sides(size[0], tolerance_m)
        radius = size[0] * 2.0 / (1.0 + math.cos(math.pi / sides))  # chords straddle the circle
        radii = np.array([0.0, radius, radius, 0.0])
        heights = np.array([-size[1], -size[1], size[1], size[1]])
        return _lathe(radii, heights, sides)
    if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        sides = _sides(float(np.max(size)), tolerance_m)
        vertices, triangles = _lathe(*_sphere_profile(_sphere_scale(sides), 0.0, sides), sides)
        return vertices * size, triangles
    if kind == mujoco.mjtGeom.mjGEOM_HFIELD:
        return _heightfield(model, int(model.geom_dataid[geom_id]))
    if kind == mujoco.mjtGeom.mjGEOM_MESH:
        mesh = int(model.geom_dataid[geom_id])
        first, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        face_first, face_count = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
        vertices = model.mesh_vert[first : first + count].astype(np.float64)
        return vertices, model.mesh_face[face_first : face_first + face_count].astype(np.int64)
    return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)


def _sides(radius: float, tolerance_m: float, minimum: int = 12, maximum: int = 512) -> int:
    """Polygon sides so that a circle of `radius` lies within `tolerance_m` of its chords."""
    if radius <= tolerance_m:
        return minimum
    sides = math.ceil(math.pi / math.acos(1.0 - tolerance_m / radius))
    return int(min(max(sides, minimum), maximum))


def _box(half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    signs = np.array(
        [[-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1], [-1, -1, -1], [1, -1, -1], [1, 1, -1],
         [-1, 1, -1]],
        dtype=np.float64,
    )  # fmt: skip
    triangles = np.array(
        [[0, 1, 2], [0, 2, 3], [4, 6, 5], [4, 7, 6], [0, 4, 5], [0, 5, 1], [1, 5, 6], [1, 6, 2],
         [2, 6, 7], [2, 7, 3], [3, 7, 4], [3, 4, 0]],
    )  # fmt: skip
    return signs * np.asarray(half, dtype=np.float64), triangles


def _sphere_scale(sides: int) -> float:
    """Radius factor putting a UV sphere's vertices as far outside as its face centres are in."""
    return 2.0 - math.cos(math.pi / sides)


def _sphere_profile(radius: float, half_length: float, sides: int) -> tuple[np.ndarray, np.ndarray]:
    """Ring radii and heights of a sphere (half_length 0) or a capsule, south pole to north."""
    quarter = max(3, math.ceil(sides / 4))
    latitude = np.linspace(-math.pi / 2, 0.0, quarter + 1)
    south = (radius * np.cos(latitude), radius * np.sin(latitude) - half_length)
    north = (radius * np.cos(-latitude[::-1]), radius * np.sin(-latitude[::-1]) + half_length)
    if half_length == 0.0:  # one equator ring
        north = (north[0][1:], north[1][1:])
    return np.concatenate((south[0], north[0])), np.concatenate((south[1], north[1]))


def _lathe(radii: np.ndarray, heights: np.ndarray, sides: int) -> tuple[np.ndarray, np.ndarray]:
    """Surface of revolution about z of the profile (radii, heights); poles are radius-0 rings."""
    angle = 2.0 * math.pi * np.arange(sides) / sides
    vertices = np.stack(
        (
            np.outer(radii, np.cos(angle)).ravel(),
            np.outer(radii, np.sin(angle)).ravel(),
            np.repeat(heights, sides),
        ),
        axis=1,
    )
    ring = np.arange(len(radii) - 1)[:, None] * sides
    step = np.arange(sides)[None, :]
    a = ring + step
    b = ring + (step + 1) % sides
    c, d = a + sides, b + sides
    triangles = np.concatenate(
        (np.stack((a, b, d), -1).reshape(-1, 3), np.stack((a, d, c), -1).reshape(-1, 3))
    )
    # Triangles with two vertices on a pole have no area: drop them.
    pole = np.repeat(radii == 0.0, sides)[triangles]
    return vertices, triangles[pole.sum(axis=1) < 2]


class LevelHeightfield(NamedTuple):
    """An axis-aligned heightfield geom as posed: heights (rows, columns) m above the geom's
    origin (hfield_heights), the geom's world position (3,) and the field's half sizes (m)."""

    geom_id: int
    heights: np.ndarray
    centre: np.ndarray
    half: tuple[float, float]

    @property
    def step(self) -> tuple[float, float]:
        """Grid spacing (dx, dy), m."""
        rows, columns = self.heights.shape
        return 2.0 * self.half[0] / (columns - 1), 2.0 * self.half[1] / (rows - 1)

    @property
    def origin(self) -> tuple[float, float]:
        """World (x, y) of heights[0, 0], m."""
        return float(self.centre[0] - self.half[0]), float(self.centre[1] - self.half[1])


def level_heightfields(model: mujoco.MjModel, data: mujoco.MjData) -> Iterable[LevelHeightfield]:
    """The heightfield geoms of `model` that are not turned (at the poses of `data`), in geom
    order: the terrain, for the LiDAR's slope labels and tall grass's ground."""
    for geom_id in np.flatnonzero(model.geom_type == mujoco.mjtGeom.mjGEOM_HFIELD):
        if not np.allclose(data.geom_xmat[geom_id].reshape(3, 3), np.eye(3)):
            continue
        field = int(model.geom_dataid[geom_id])
        half_x, half_y = (float(half) for half in model.hfield_size[field][:2])
        yield LevelHeightfield(
            int(geom_id),
            hfield_heights(model, field),
            data.geom_xpos[geom_id].copy(),
            (half_x, half_y),
        )


def hfield_heights(model: mujoco.MjModel, field: int) -> np.ndarray:
    """Heights (rows, columns) of heightfield `field` in metres above the geom's origin; row
    r lies at y = -half_y + r dy, column c at x = -half_x + c dx (hfield_size half sizes)."""
    rows, columns = int(model.hfield_nrow[field]), int(model.hfield_ncol[field])
    first = model.hfield_adr[field]
    top = model.hfield_size[field][2]
    return model.hfield_data[first : first + rows * columns].reshape(rows, columns) * top


def _heightfield(model: mujoco.MjModel, field: int) -> tuple[np.ndarray, np.ndarray]:
    """Top surface, sides and bottom of a MuJoCo heightfield, split into cells as MuJoCo does."""
    rows, columns = int(model.hfield_nrow[field]), int(model.hfield_ncol[field])
    half_x, half_y, _, base = model.hfield_size[field]
    elevation = hfield_heights(model, field)
    x = np.linspace(-half_x, half_x, columns)
    y = np.linspace(-half_y, half_y, rows)
    grid_x, grid_y = np.meshgrid(x, y)
    surface = np.stack((grid_x.ravel(), grid_y.ravel(), elevation.ravel()), axis=1)
    index = np.arange(rows * columns).reshape(rows, columns)
    a, b = index[:-1, :-1].ravel(), index[:-1, 1:].ravel()  # (r, c), (r, c + 1)
    c, d = index[1:, :-1].ravel(), index[1:, 1:].ravel()  # (r + 1, c), (r + 1, c + 1)
    triangles = [np.stack((a, d, b), 1), np.stack((a, c, d), 1)]
    # Walls down to the base, around the border (counter-clockwise), and the bottom.
    border = np.concatenate((index[0, :-1], index[:-1, -1], index[-1, :0:-1], index[:0:-1, 0]))
    bottom = surface[border].copy()
    bottom[:, 2] = -base
    below = rows * columns + np.arange(border.size)
    after = np.roll(border, -1)
    below_after = np.roll(below, -1)
    triangles += [
        np.stack((border, after, below_after), 1),
        np.stack((border, below_after, below), 1),
    ]
    corners = below[[0, columns - 1, columns + rows - 2, 2 * columns + rows - 3]]
    triangles.append(
        np.array([[corners[0], corners[2], corners[1]], [corners[0], corners[3], corners[2]]])
    )
    return np.concatenate((surface, bottom)), np.concatenate(triangles)
