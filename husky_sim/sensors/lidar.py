"""Spinning LiDAR by ray casting: one sweep per sample, with labels and motion distortion.

The beam table, ranges and noise are those of a named model (`LidarConfig.model`, default the
Ouster OS1-128; husky_sim.sensors.lidar_models), mounted where `LidarConfig.mount_position` /
`mount_rpy` put the `lidar` site (lidar_models.apply_mount, applied when the Lidar is built).

Frames: the sensor frame is the `lidar` site (x forward, z up). Column 0 fires along +x and the
head spins clockwise seen from above, as the OS1 does: column j points at azimuth -2*pi*j/W.
Ring 0 is the highest beam. A sample at time `stamp` returns the sweep that fired over
[stamp - T, stamp), T = 1 / rate_hz; column j fired at stamp - T + j*T/W, stored per point as
`t` = j*T/W (seconds from the start of the sweep).

Motion distortion: each column is cast from the sensor pose at its own firing time, obtained by
extrapolating the pose at `stamp` backwards with the site's current twist (constant over one
sweep). Points are expressed in the sensor frame *at their firing time*, as a real spinning LiDAR
reports them, so a cloud moved to the world frame with the single pose at `stamp` shows the
smear of a moving robot. `motion_distortion: false` casts every column from the pose at `stamp`.

Self-occlusion: the robot never returns points, but its body still blocks the rays that meet
it (the near blind zone around a real robot). The body is rigid about the sensor, so the set
of blocked rays is computed once, from the robot geoms posed in the sensor frame, on the
raycaster's own ray engine; the geom that encloses the sensor (its own housing, found by the
parity of surface crossings along the sensor axes) is left out.

Backends (`LidarConfig.backend`, husky_sim.sensors.lidar_config): `scene` casts on the
raycaster's exact shapes (planes, primitives: each column's fan meets only the primitives near
it) and its ray engine's triangles (the direct Embree binding: sweep_kernel.trace_columns, a
column at a time, several parts per core; the Open3D fallback: fill, exact shapes
(ray_kernels.nearest_exact_fans), Open3D, measure in one part), `mujoco` through mj_multiRay
(the reference).

Tall grass (class `tall_grass`) is porous: the scene leaves it out and each sweep's returns
through it are re-drawn (husky_sim.sensors.tall_grass). `dropout` then drops that fraction of
the returns at random. Both draw from the LiDAR's stream only when they act (a world without
grass, at dropout 0, draws exactly what it drew before).

The kernels' fixed inputs (ray_kernels.Beams, RangeModel, RayBuffers, PointModel) are built in
one place, `Lidar._kernel_inputs`.
"""

from __future__ import annotations

import ctypes
import itertools
import math
import threading
from collections.abc import Callable

import mujoco
import numba
import numpy as np
from scipy import ndimage, special

from husky_sim.errors import InputError
from husky_sim.sensors import ray_kernels, sweep_kernel
from husky_sim.sensors.lidar_config import LidarConfig
from husky_sim.sensors.lidar_models import apply_mount
from husky_sim.sensors.point_cloud import POINT_DTYPE, PointCloud  # re-exported
from husky_sim.sensors.ray_engines import RayEngine, count_crossings, same_engine
from husky_sim.sensors.raycast import Raycaster, level_heightfields, tessellate_geom
from husky_sim.sensors.tall_grass import TallGrass
from husky_sim.sim.semantics import CLASS_NAMES, GeomSemantics
from husky_sim.sim.terrain import inside_rectangle
from husky_sim.sim.vegetation import MarkerBox, ditch_markers

__all__ = ["POINT_DTYPE", "Lidar", "LidarConfig", "PointCloud", "to_world"]

# Parts of a sweep per raycaster thread (Lidar.__init__).
_PARTS_PER_THREAD = 4

# Near-infrared reflectivity per class (0..1), a rough stand-in for the OS1 reflectivity channel.
_REFLECTIVITY: dict[str, float] = {
    "unknown": 0.3,
    "ground": 0.25,
    "road": 0.15,
    "grass": 0.45,
    "wall": 0.6,
    "building": 0.5,
    "tree": 0.4,
    "car": 0.7,
    "rock": 0.3,
    "box": 0.5,
    "robot": 0.5,
    "bush": 0.45,
    "hedge": 0.45,
    "tall_grass": 0.4,
    "curb": 0.35,
    "ditch": 0.0,  # a marker no ray meets
}


def to_world(cloud: PointCloud) -> np.ndarray:
    """Points (N, 3) in the world frame through the single sensor pose at the cloud's stamp.

    With motion distortion on, a moving robot's cloud keeps its smear, as with a real OS1.
    """
    return cloud.xyz() @ cloud.sensor_rotation.T + cloud.sensor_position


class Lidar:
    """Ray-cast OS1 at the `lidar` site; `sample(data)` returns the sweep ending at data.time.

    Ray ids are ring-major (id = ring * columns + column): the directions of a sweep come out
    of two outer products, without per-ray 3x3 products. The rays are cast, and the points
    listed, column by column (the firing order, so `t` never decreases along the cloud); the
    rays the robot's own body blocks (`self_occluded`, fixed by the mount) are never cast.
    A ray's range noise is a hash of the sweep's noise key (one draw of the stream) and its ray
    id (ray_kernels.noise_draw), so both backends put the same noise on the same ray, and the
    thread that casts a ray draws its noise. The sweep is cast in parts of whole columns,
    taken in turn by the raycaster's threads (sweep_kernel.trace_columns: exact shapes, Embree,
    range and points of one column at a time), each part's points written where its rays
    start and closed up afterwards: the cloud is the same bytes for any thread count.
    """

    def __init__(
        self,
        config: LidarConfig,
        model: mujoco.MjModel,
        semantics: GeomSemantics,
        rng: np.random.Generator,
        raycaster: Raycaster,
    ) -> None:
        self.config = config
        self.model = model
        self.semantics = semantics
        self.rng = rng
        self.raycaster = raycaster
        self.site_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, config.site)
        if self.site_id < 0:
            raise InputError(f"lidar.site: no site named {config.site!r} in the model")
        # The mount moves the site in `model` itself: the data's site pose follows at the next
        # kinematics pass (mj_step / mj_forward / mj_kinematics).
        apply_mount(model, config)
        self.period_s = 1.0 / config.rate_hz
        columns = config.columns
        self.altitudes = config.altitudes()  # (beams,) rad, ring 0 highest
        self.azimuths = -2.0 * np.pi * np.arange(columns) / columns  # (columns,) rad
        self._cos_altitude = np.cos(self.altitudes).astype(np.float32)
        self._sin_altitude = np.sin(self.altitudes).astype(np.float32)
        self._column_axes = np.stack((np.cos(self.azimuths), np.sin(self.azimuths)), axis=1)
        # Sensor-frame unit direction of every ray, (3, beams * columns), ring-major.
        self.local_directions = np.stack(
            (
                np.outer(self._cos_altitude, np.cos(self.azimuths)).ravel(),
                np.outer(self._cos_altitude, np.sin(self.azimuths)).ravel(),
                np.repeat(self._sin_altitude, columns),
            )
        ).astype(np.float32)
        self.column_offsets_s = (np.arange(columns) * self.period_s / columns).astype(np.float32)
        self._elapsed = self.column_offsets_s.astype(np.float64) - self.period_s  # (columns,) s
        self.reflectivity = np.array([_REFLECTIVITY[name] for name in CLASS_NAMES], np.float32)
        self._min_slope_cosine = np.float32(math.cos(config.max_slope))
        # Inverse-CDF table: a 16-bit uniform draw picks a standard normal quantile (to 4.3
        # sigma), twice as fast as Generator.standard_normal and far finer than the 1.2 cm
        # range resolution.
        quantiles = special.ndtri((np.arange(65536) + 0.5) / 65536) * config.range_noise_m
        self._noise_table = quantiles.astype(np.float32)
        self._velocity = np.zeros(6)
        geoms = raycaster.geom_of_geometry
        self._class_of_geometry = semantics.class_id[geoms].astype(np.int16)
        self._traversable_of_geometry = semantics.traversable[geoms].astype(bool)
        self._terrain = _terrain_slope_table(
            model, raycaster, config, ditch_markers(model, semantics)
        )
        self.self_occluded = _self_occluded_rays(
            model, semantics, self.site_id, self.local_directions, raycaster.engine
        )
        self.tall_grass = TallGrass(
            model, semantics, config.grass_extinction_per_m, _REFLECTIVITY["tall_grass"]
        )
        # The rays cast: not blocked by the robot, column by column (firing order; Embree is
        # 5 % faster on it than ring by ring). Ray ids stay ring-major.
        ray = np.flatnonzero(~self.self_occluded)
        ray = ray[np.lexsort((ray // columns, ray % columns))]
        self._cast = ray
        # Parts of a sweep, runs of whole columns, _PARTS_PER_THREAD per raycaster thread,
        # taken in turn by whichever thread is free (sample): a thread another process slows
        # down takes fewer (with one fixed part per thread the sweep waited for it). An engine
        # that holds the GIL (Open3D) casts the sweep in one part, on its own threads.
        self._column_start = np.searchsorted(ray % columns, np.arange(columns + 1))
        parts = raycaster.threads * _PARTS_PER_THREAD if raycaster.engine.releases_gil else 1
        bounds = np.unique(np.round(np.linspace(0, columns, parts + 1)).astype(np.int64))
        bounds = np.unique(self._column_start[bounds])
        self._parts = [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
        self._beams, self._range_model, self._buffers, self._point_model = self._kernel_inputs()
        self._kernels: dict[tuple, Callable[..., int]] = {}  # _kernel

    def _kernel_inputs(
        self,
    ) -> tuple[
        ray_kernels.Beams, ray_kernels.RangeModel, ray_kernels.RayBuffers, ray_kernels.PointModel
    ]:
        """The kernels' fixed inputs (ray_kernels): fill_rays' beam layout, measure_ranges'
        range model, the per cast ray buffers, and write_points' per-column fields, labels and
        slope table."""
        config, ray, columns = self.config, self._cast, self.config.columns
        beams = ray_kernels.Beams(
            ring=(ray // columns).astype(np.uint16),
            column=(ray % columns).astype(np.uint16),
            column_start=self._column_start.astype(np.int64),
            ray_id=ray,
            cos_altitude=self._cos_altitude,
            sin_altitude=self._sin_altitude,
        )
        range_model = ray_kernels.RangeModel(
            noise=self._noise_table,
            resolution=np.float32(config.range_resolution_m),
            min_range=np.float32(config.min_range_m),
            max_range=np.float32(config.max_range_m),
        )
        buffers = ray_kernels.RayBuffers(
            rays=np.empty((len(ray), 6), dtype=np.float32),
            distance=np.empty(len(ray), dtype=np.float32),
            geometry=np.empty(len(ray), dtype=np.uint32),
            normal=np.empty((len(ray), 3), dtype=np.float32),
            measured=np.empty(len(ray), dtype=np.float32),
        )
        terrain_geometry, terrain_flat, terrain_grid = self._terrain
        point_model = ray_kernels.PointModel(
            column_axes=np.ascontiguousarray(self._column_axes),
            column_offset=self.column_offsets_s,
            class_of=self._class_of_geometry,
            traversable_of=self._traversable_of_geometry,
            geom_of=self.raycaster.geom_of_geometry,
            reflectivity=self.reflectivity,
            min_slope_cosine=self._min_slope_cosine,
            terrain_geometry=terrain_geometry,
            terrain_flat=terrain_flat,
            terrain_grid=terrain_grid,
        )
        return beams, range_model, buffers, point_model

    def sample(self, data: mujoco.MjData) -> PointCloud:
        """Cast one sweep at data.time (kinematics of `data` must be current). Not reentrant:
        one sweep at a time per Lidar (its parts run on the raycaster's threads)."""
        config = self.config
        position = data.site_xpos[self.site_id].copy()
        rotation = data.site_xmat[self.site_id].reshape(3, 3).copy()
        sweep = self._sweep_axes(data, position, rotation)
        noise_key = self._noise_key()
        # Each part's points go to the rows of its own rays, then close up (_CloseUp).
        rows = np.empty(len(self._cast), dtype=POINT_DTYPE)
        if config.backend == "mujoco":
            close_up = _CloseUp(rows, [(0, len(self._cast))])
            close_up.done(0, self._cast_exact(data, sweep, noise_key, rows))
        else:
            parts = self._parts
            close_up = _CloseUp(rows, parts)
            turns = itertools.count()  # next() is atomic under the GIL

            def work(_: int) -> None:
                for index in iter(lambda: next(turns), None):
                    if index >= len(parts):
                        return
                    close_up.done(index, self._trace(parts[index], sweep, noise_key, rows))

            self.raycaster.map(work, range(self.raycaster.threads))
        points = rows[: close_up.total()]
        if self.tall_grass:
            points = self.tall_grass.redraw(
                points, position, rotation, self.rng, config.min_range_m
            )
        if config.dropout > 0.0:
            points = points[self.rng.random(points.size) >= config.dropout]
        return PointCloud(
            stamp=float(data.time),
            points=points,
            sensor_position=position,
            sensor_rotation=rotation,
            beams=config.beams,
            columns=config.columns,
            sweep_period_s=self.period_s,
        )

    def sweep_rays(self, data: mujoco.MjData) -> np.ndarray:
        """The rays `sample(data)` casts: float32 (K, 6) world-frame origin and unit direction
        of each cast ray, in cast order (a copy; draws no noise)."""
        position = data.site_xpos[self.site_id].copy()
        rotation = data.site_xmat[self.site_id].reshape(3, 3).copy()
        rays = np.empty((len(self._cast), 6), dtype=np.float32)
        sweep = self._sweep_axes(data, position, rotation)
        ray_kernels.fill_rays(rays, 0, len(rays), sweep, self._beams)
        return rays

    def skip(self, data: mujoco.MjData) -> None:
        """A sweep not cast (Simulation.set_demand): draw its noise, as sample would."""
        self._noise_key()

    def _noise_key(self) -> int:
        """The sweep's noise key (ray_kernels.noise_draw: each ray's draw is a hash of it and
        the ray id, computed where the ray is cast), one draw of the stream; -1 without range
        noise (no draw)."""
        if self.config.range_noise_m <= 0.0:
            return -1
        return int(self.rng.integers(0, 1 << 32))

    def _sweep_axes(
        self, data: mujoco.MjData, position: np.ndarray, rotation: np.ndarray
    ) -> ray_kernels.SweepPose:
        """Per column (or one for a still sensor): origins, horizontal axes, up axes, float32."""
        twist = self._velocity
        twist[:] = 0.0
        if self.config.motion_distortion:
            mujoco.mj_objectVelocity(
                self.model, data, mujoco.mjtObj.mjOBJ_SITE, self.site_id, twist, 0
            )
        if np.any(twist):
            # Constant twist over the sweep: column j fired T - t_j seconds before `stamp`.
            return ray_kernels.SweepPose(
                *ray_kernels.sweep_axes(
                    position, rotation, twist[:3], twist[3:], self._elapsed, self._column_axes
                )
            )
        # World direction of ring b, column j: cos(alt_b) h_j + sin(alt_b) u, h_j being the
        # column's horizontal axis and u the sensor's up axis.
        horizontal = (
            rotation[:, 0] * self._column_axes[:, :1] + rotation[:, 1] * self._column_axes[:, 1:]
        )
        return ray_kernels.SweepPose(
            position[None].astype(np.float32),
            horizontal.astype(np.float32),
            rotation[None, :, 2].astype(np.float32),
        )

    def _trace(
        self,
        part: tuple[int, int],
        sweep: ray_kernels.SweepPose,
        noise_key: int,
        rows: np.ndarray,
    ) -> int:
        """Cast and measure the cast rays part[0] .. part[1] - 1 (whole columns), and write their
        points from rows[part[0]] on (sweep_kernel.trace_columns); the count of points."""
        engine = self.raycaster.engine
        if not engine.fused:
            return self._trace_unfused(part, sweep, noise_key, rows)
        first, last = part
        columns = self._beams.column
        return self._kernel(sweep)(
            engine.triangles,
            self.raycaster.exact,
            int(columns[first]),
            int(columns[last - 1]) + 1,
            sweep,
            self._beams,
            noise_key,
            self._range_model,
            self._point_model,
            rows[first:last],
        )

    def _kernel(self, sweep: ray_kernels.SweepPose) -> Callable[..., int]:
        """sweep_kernel.trace_columns compiled for this Lidar's argument types, called without
        numba's dispatcher: its type check of ten arguments (six named tuples of arrays) takes
        ~20 us a call, under the GIL, on each part of every sweep. The types are fixed but for
        the sweep's arrays' dtype and layout, which key the compiled function."""
        layout = tuple((axes.dtype.str, axes.ndim, axes.flags.c_contiguous) for axes in sweep)
        kernel = self._kernels.get(layout)
        if kernel is None:
            arguments = (
                self.raycaster.engine.triangles, self.raycaster.exact, 0, 1, sweep,
                self._beams, 0, self._range_model, self._point_model,
                np.empty(0, dtype=POINT_DTYPE),
            )  # fmt: skip
            compiled = sweep_kernel.trace_columns.compile(
                tuple(numba.typeof(argument) for argument in arguments)
            )
            kernel = compiled if callable(compiled) else sweep_kernel.trace_columns
            self._kernels[layout] = kernel
        return kernel

    def _trace_unfused(
        self,
        part: tuple[int, int],
        sweep: ray_kernels.SweepPose,
        noise_key: int,
        rows: np.ndarray,
    ) -> int:
        """_trace on an engine without compiled sweep kernels: fill, the exact shapes
        (ray_kernels.nearest_exact_fans), the engine's triangles within those hits, and measure
        the rays of the part, then write their points."""
        first, last = part
        buffers = self._buffers
        ray_kernels.fill_rays(buffers.rays, first, last, sweep, self._beams)
        ray_kernels.nearest_exact_fans(
            self.raycaster.exact,
            buffers.rays,
            first,
            last,
            sweep,
            self._beams,
            buffers.distance,
            buffers.geometry,
            buffers.normal,
        )
        self.raycaster.engine.cast_triangles(
            buffers.rays[first:last],
            buffers.distance[first:last],
            buffers.geometry[first:last],
            buffers.normal[first:last],
        )
        measured = ray_kernels.measure_ranges(
            buffers, first, last, noise_key, self._beams.ray_id, self._range_model
        )
        return self._write(part, rows, measured)

    def _cast_exact(
        self,
        data: mujoco.MjData,
        sweep: ray_kernels.SweepPose,
        noise_key: int,
        rows: np.ndarray,
    ) -> int:
        """The sweep through mj_multiRay (one call per column's origin), its points written
        into rows; the count of points."""
        count, buffers = len(self._cast), self._buffers
        ray_kernels.fill_rays(buffers.rays, 0, count, sweep, self._beams)
        hits = self.raycaster.cast_exact(data, buffers.rays[:, :3], buffers.rays[:, 3:])
        buffers.distance[:] = hits.distance
        buffers.geometry[:] = self.raycaster.geometry_of_geom[hits.geom_id]
        buffers.normal[:] = hits.normal
        measured = ray_kernels.measure_ranges(
            buffers, 0, count, noise_key, self._beams.ray_id, self._range_model
        )
        return self._write((0, count), rows, measured)

    def _write(self, part: tuple[int, int], rows: np.ndarray, measured: int) -> int:
        """Points of the measured rays part[0] .. part[1] - 1 (ray_kernels.write_points) from
        rows[part[0]] on; their count (`measured`, checked)."""
        first, last = part
        written = ray_kernels.write_points(
            rows[first:last], first, last, self._buffers, self._beams, self._point_model
        )
        if written != measured:
            raise RuntimeError(f"LiDAR: {written} points written, {measured} measured")
        return written


class _CloseUp:
    """The points of a sweep's parts closed up behind each other in `rows` as the parts are
    done: part i's counts[i] rows, written from parts[i][0], move down behind those of the
    parts before it as soon as all of these are done (by the thread that finished the last of
    them; memmove, the GIL released), so that little is left to move when the sweep is cast.
    A part's rows never move onto those of a part not yet closed up (they lie below its
    first row)."""

    def __init__(self, rows: np.ndarray, parts: list[tuple[int, int]]) -> None:
        self._rows, self._parts = rows, parts
        self._counts: list[int | None] = [None] * len(parts)
        self._closed = 0  # parts closed up
        self._end = 0  # rows closed up
        self._lock = threading.Lock()

    def done(self, index: int, count: int) -> None:
        """Part `index` wrote `count` rows; close up what can be."""
        with self._lock:
            self._counts[index] = count
            size, base = self._rows.itemsize, self._rows.ctypes.data
            while self._closed < len(self._parts):
                written = self._counts[self._closed]
                if written is None:
                    return
                first = self._parts[self._closed][0]
                if first != self._end and written:
                    ctypes.memmove(base + self._end * size, base + first * size, written * size)
                self._end += written
                self._closed += 1

    def total(self) -> int:
        """The rows closed up (all of them, once every part is done)."""
        if self._closed != len(self._parts):
            raise RuntimeError(f"{len(self._parts) - self._closed} parts of the sweep not done")
        return self._end


def _terrain_slope_table(
    model: mujoco.MjModel,
    raycaster: Raycaster,
    config: LidarConfig,
    ditches: tuple[MarkerBox, ...] = (),
) -> tuple[np.uint32, np.ndarray, np.ndarray]:
    """(geometry id, flat flags (rows, columns) uint8, grid) of the first axis-aligned
    heightfield in the scene, for ray_kernels.write_points; a table that matches no geometry when
    there is none or slope_scale_m is 0.

    The heights are smoothed with a Gaussian of sigma slope_scale_m and the slope of the smoothed
    surface compared with max_slope: what the robot's wheels feel, not each 0.25 m triangle.
    Grid points inside a ditch's footprint (`ditches`, vegetation.ditch_markers) are never
    flat: the trench's floor is a drop the robot must not take, not ground.
    """
    none = (np.uint32(0xFFFFFFFF), np.zeros((1, 1), np.uint8), np.zeros(4))
    if config.slope_scale_m <= 0.0:
        return none
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    for terrain in level_heightfields(model, data):
        geometry = raycaster.geometry_of_geom[terrain.geom_id]
        if geometry == np.uint32(0xFFFFFFFF):
            continue
        heights = terrain.heights
        rows, columns = heights.shape
        dx, dy = terrain.step
        smooth = ndimage.gaussian_filter(
            heights.astype(np.float64),
            (config.slope_scale_m / dy, config.slope_scale_m / dx),
            mode="nearest",
        )
        grad_y, grad_x = np.gradient(smooth, dy, dx)
        cosine = 1.0 / np.sqrt(1.0 + grad_x**2 + grad_y**2)
        flat = (cosine >= math.cos(config.max_slope)).astype(np.uint8)
        x0, y0 = terrain.origin
        grid_x = (x0 + dx * np.arange(columns))[None, :]
        grid_y = (y0 + dy * np.arange(rows))[:, None]
        for ditch in ditches:
            length, width = 2.0 * ditch.half_extents[:2]
            flat[inside_rectangle(grid_x, grid_y, ditch.centre[:2], ditch.yaw, length, width)] = 0
        grid = np.array([x0, y0, 1.0 / dx, 1.0 / dy])
        return np.uint32(geometry), flat, grid
    return none


def _self_occluded_rays(
    model: mujoco.MjModel,
    semantics: GeomSemantics,
    site_id: int,
    local_directions: np.ndarray,
    engine: RayEngine,
) -> np.ndarray:
    """Bool per ray: the robot's body, posed in the sensor frame at qpos0, blocks the ray.

    Cast on a scene of the robot geoms built on `engine`'s ray engine. A geom crossed an odd
    number of times along at least two of the sensor's +x, +y, +z axes encloses the sensor (its
    housing) and is left out."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    site_position = data.site_xpos[site_id]
    site_rotation = data.site_xmat[site_id].reshape(3, 3)
    axes = np.hstack((np.zeros((3, 3)), np.eye(3))).astype(np.float32)
    meshes = []
    for geom_id in np.flatnonzero(semantics.is_robot):
        vertices, triangles = tessellate_geom(model, int(geom_id), 0.003, 10.0)
        if triangles.shape[0] == 0:
            continue
        world = vertices @ data.geom_xmat[geom_id].reshape(3, 3).T + data.geom_xpos[geom_id]
        local = ((world - site_position) @ site_rotation).astype(np.float32)
        crossings = count_crossings(same_engine(engine, [(local, triangles)]), axes)
        if np.sum(crossings % 2) >= 2:
            continue
        meshes.append((local, triangles))
    if not meshes:
        return np.zeros(local_directions.shape[1], dtype=bool)
    rays = np.ascontiguousarray(
        np.hstack((np.zeros_like(local_directions.T), local_directions.T)), dtype=np.float32
    )
    distance = np.empty(len(rays), dtype=np.float32)
    geometry = np.empty(len(rays), dtype=np.uint32)
    normal = np.empty((len(rays), 3), dtype=np.float32)
    no_shapes = ray_kernels.no_exact_shapes()
    same_engine(engine, meshes).cast(rays, no_shapes, distance, geometry, normal)
    return np.isfinite(distance)
