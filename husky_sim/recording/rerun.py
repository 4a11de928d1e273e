"""run.rrd: the world, the robot and its commands, logged with rerun.

Entity paths follow the transform tree (STYLE.md): `world` (static, right-handed Z-up),
`world/terrain`, `world/obstacles/<class>`, `world/husky` (pose each tick) with the robot's
visual geoms static below it (`world/husky/<body>/<geom>`, in the base frame), `world/path/driven`,
`world/plan/...`, `map/...` (geographic: route, roads, GNSS), `plots/xte`, `plots/v_cmd`,
`plots/w_cmd`, `plots/imu/...`, `events` (the navigator's text log). Timelines: `sim_time` (a
duration) and `tick` (a sequence). The file opens in the layout of `recording_blueprint`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from husky_sim.recording.robot_geometry import robot_shapes, shape_archetype
from husky_sim.sim.semantics import CLASS_COLORS, CLASS_NAMES, CLASS_PALETTE, GeomSemantics

GEOM = mujoco.mjtGeom
CLOUD_PERIOD_S = 5.0
CLOUD_STRIDE = 8
IMU_PERIOD_S = 0.05  # IMU series logged at 20 Hz: 7 channels at 100 Hz would dominate logging
# FixStatus order: NO_FIX grey, SPS red, DGPS orange, RTK float yellow, RTK fixed green
_FIX_COLORS = {
    0: (128, 128, 128),
    1: (220, 40, 40),
    2: (240, 140, 0),
    3: (230, 220, 0),
    4: (40, 200, 60),
}


def xyzw(quat_wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo's wxyz quaternion(s) in rerun's xyzw order."""
    quat = np.asarray(quat_wxyz, dtype=float)
    return np.concatenate([quat[..., 1:4], quat[..., 0:1]], axis=-1)


class RerunRecorder:
    """Writes one recording to an .rrd file; a disabled recorder logs nothing."""

    def __init__(self, path: Path | None, recording_id: str) -> None:
        self.enabled = path is not None
        self._stream = rr.RecordingStream(
            "husky-sim", recording_id=recording_id, send_properties=False
        )
        self._cameras: list[str] = []
        if path is not None:
            self._stream.save(str(path))
            rr.send_blueprint(recording_blueprint(), recording=self._stream)
        self._driven: list[tuple[float, float, float]] = []
        self._next_cloud = 0.0
        self._next_imu = 0.0
        self._time = 0.0
        self._series: dict[str, tuple[list[float], list[float]]] = {}
        self._lidar_mount = np.zeros(3)  # set_lidar_mount: the model's lidar site

    def set_time(self, t: float, tick: int) -> None:
        """Select the timelines for the next log calls."""
        if self.enabled:
            self._time = t
            self._stream.set_time("sim_time", duration=t)
            self._stream.set_time("tick", sequence=tick)

    def log_scalar(self, entity_path: str, value: float, t: float | None = None) -> None:
        """A time-series sample at `t` (default: the current sim_time). Series are buffered and
        sent as columns when the recording closes: one call instead of one per sample."""
        if not self.enabled:
            return
        times, values = self._series.setdefault(entity_path, ([], []))
        times.append(self._time if t is None else t)
        values.append(float(value))

    def log(self, entity_path: str, entity, static: bool = False) -> None:
        """Log any rerun archetype (other modules add their own streams through this)."""
        if self.enabled:
            self._stream.log(entity_path, entity, static=static)

    def log_world(
        self, model: mujoco.MjModel, data: mujoco.MjData, semantics: GeomSemantics
    ) -> None:
        """Static world geometry: terrain and obstacles coloured by class."""
        if not self.enabled:
            return
        self.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        world_geoms = np.flatnonzero(~semantics.is_robot)
        boxes, cylinders, ellipsoids = [], [], []
        for geom_id in world_geoms:
            geom_type = model.geom_type[geom_id]
            color = CLASS_COLORS[CLASS_NAMES[semantics.class_id[geom_id]]]
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, data.geom_xmat[geom_id])
            entry = (
                data.geom_xpos[geom_id].copy(),
                model.geom_size[geom_id].copy(),
                xyzw(quat),
                color,
            )
            if geom_type == GEOM.mjGEOM_BOX:
                boxes.append(entry)
            elif geom_type == GEOM.mjGEOM_CYLINDER:
                cylinders.append(entry)
            elif geom_type in (GEOM.mjGEOM_ELLIPSOID, GEOM.mjGEOM_SPHERE):
                ellipsoids.append(entry)
            elif geom_type in (GEOM.mjGEOM_PLANE, GEOM.mjGEOM_HFIELD, GEOM.mjGEOM_MESH):
                self._log_surface(model, data, geom_id, color)
        if boxes:
            centers, sizes, quats, colors = zip(*boxes, strict=True)
            self.log(
                "world/obstacles/boxes",
                rr.Boxes3D(
                    centers=centers,
                    half_sizes=sizes,
                    quaternions=quats,
                    colors=colors,
                    fill_mode="solid",
                ),
                static=True,
            )
        if cylinders:
            centers, sizes, quats, colors = zip(*cylinders, strict=True)
            self.log(
                "world/obstacles/cylinders",
                rr.Cylinders3D(
                    centers=centers,
                    radii=[s[0] for s in sizes],
                    lengths=[2 * s[1] for s in sizes],
                    quaternions=quats,
                    colors=colors,
                    fill_mode="solid",
                ),
                static=True,
            )
        if ellipsoids:
            centers, sizes, quats, colors = zip(*ellipsoids, strict=True)
            # a sphere stores only its radius
            half = [np.array([s[0], s[0], s[0]]) if s[1] == 0 else s for s in sizes]
            self.log(
                "world/obstacles/ellipsoids",
                rr.Ellipsoids3D(
                    centers=centers,
                    half_sizes=half,
                    quaternions=quats,
                    colors=colors,
                    fill_mode="solid",
                ),
                static=True,
            )
        self.log_robot(model, semantics)

    def log_robot(self, model: mujoco.MjModel, semantics: GeomSemantics) -> None:
        """The robot's visual geoms, static under world/husky/<body>/<geom> in the base frame
        (the wheels fixed at their mount: a spinning tyre cylinder looks the same)."""
        for shape in robot_shapes(model, semantics):
            self.log(f"world/husky/{shape.entity_path}", shape_archetype(shape), static=True)

    def _log_surface(self, model: mujoco.MjModel, data: mujoco.MjData, geom_id: int, color) -> None:
        vertices, faces = surface_mesh(model, data, geom_id)
        name = model.geom(geom_id).name or f"geom_{geom_id}"
        self.log(
            f"world/terrain/{name}",
            rr.Mesh3D(
                vertex_positions=vertices,
                triangle_indices=faces,
                albedo_factor=[c / 255 for c in color] + [1.0],
            ),
            static=True,
        )

    def log_pose(self, x: float, y: float, z: float, quat_wxyz: np.ndarray) -> None:
        """The robot pose now, and the driven path so far."""
        if not self.enabled:
            return
        self.log("world/husky", rr.Transform3D(translation=[x, y, z], quaternion=xyzw(quat_wxyz)))
        self._driven.append((x, y, z + 0.05))
        if len(self._driven) % 10 == 1:
            self.log("world/path/driven", rr.LineStrips3D([self._driven], colors=[[30, 120, 255]]))

    def log_route(
        self, waypoints: np.ndarray, latitudes: np.ndarray, longitudes: np.ndarray
    ) -> None:
        """The global route: 3D line + waypoints over the world, and a GeoLineString (map view)."""
        if not self.enabled:
            return
        points = np.column_stack([waypoints, np.full(len(waypoints), 0.05)])
        self.log(
            "world/plan/global", rr.LineStrips3D([points], colors=[[255, 140, 0]]), static=True
        )
        self.log(
            "world/plan/waypoints",
            rr.Points3D(points, radii=0.08, colors=[[255, 90, 0]]),
            static=True,
        )
        self.log(
            "map/route",
            rr.GeoLineStrings(
                lat_lon=[np.column_stack([latitudes, longitudes])], colors=[[255, 140, 0]]
            ),
            static=True,
        )

    def log_osm(self, osm_map) -> None:
        """The road graph (map view and 3D) and building footprints (3D outlines), static."""
        if not self.enabled:
            return
        roads = [road.latlon for road in osm_map.roads]
        self.log(
            "map/roads", rr.GeoLineStrings(lat_lon=roads, colors=[[120, 120, 120]]), static=True
        )
        lines = [
            np.column_stack([road.points, np.full(len(road.points), 0.05)])
            for road in osm_map.roads
        ]
        self.log("world/map/roads", rr.LineStrips3D(lines, colors=[[110, 110, 110]]), static=True)
        outlines = []
        for building in osm_map.buildings:
            ring = np.vstack([building.footprint, building.footprint[:1]])
            outlines.append(np.column_stack([ring, np.full(len(ring), building.height_m)]))
        if outlines:
            names = [building.name or "" for building in osm_map.buildings]
            self.log(
                "world/map/buildings",
                rr.LineStrips3D(outlines, colors=[[200, 120, 90]], labels=names),
                static=True,
            )

    def log_fix(self, fix) -> None:
        """A GNSS fix: a map point (lat/lon) and a local point, coloured by fix status."""
        if not self.enabled or not np.isfinite(fix.latitude):
            return
        color = _FIX_COLORS.get(int(fix.status), (200, 200, 200))
        self.log(
            "map/gnss",
            rr.GeoPoints(lat_lon=[[fix.latitude, fix.longitude]], radii=0.3, colors=[color]),
        )
        self.log("world/gnss", rr.Points3D([[fix.x, fix.y, fix.z]], radii=0.05, colors=[color]))

    def log_measurement(self, name: str, measurement) -> None:
        """Any sensor's measurement, by sensor name (gnss, imu, lidar, camera)."""
        if not self.enabled:
            return
        if name == "gnss":
            self.log_fix(measurement)
        elif name == "imu":
            if measurement.stamp < self._next_imu - 1e-9:
                return
            self._next_imu = measurement.stamp + IMU_PERIOD_S
            stamp = measurement.stamp
            for axis, value in zip("xyz", measurement.angular_velocity, strict=True):
                self.log_scalar(f"plots/imu/angular_velocity/{axis}", value, stamp)
            for axis, value in zip("xyz", measurement.linear_acceleration, strict=True):
                self.log_scalar(f"plots/imu/linear_acceleration/{axis}", value, stamp)
            self.log_scalar("plots/imu/yaw", measurement.roll_pitch_yaw()[2], stamp)
        elif name == "lidar":
            self.log_cloud(measurement)
        elif name == "camera":
            if measurement.camera not in self._cameras:
                # a camera's first frame: the layout gains a view of it
                self._cameras.append(measurement.camera)
                rr.send_blueprint(recording_blueprint(self._cameras), recording=self._stream)
            self.log(f"world/husky/{measurement.camera}", rr.Image(measurement.data))

    def wants_cloud(self, t: float) -> bool:
        """Whether a sweep stamped `t` would be logged (see log_cloud)."""
        return self.enabled and t >= self._next_cloud - 1e-9

    def log_cloud(self, cloud) -> None:
        """A LiDAR sweep under world/husky/lidar (sensor frame), coloured by class and by height.

        Logged at most every CLOUD_PERIOD_S and every CLOUD_STRIDE-th point: a full OS1-128
        stream would add ~16 MB per simulated second; this keeps ~40 KB/s.
        """
        if not self.enabled or cloud.stamp < self._next_cloud - 1e-9:
            return
        self._next_cloud = cloud.stamp + CLOUD_PERIOD_S
        points = cloud.points[::CLOUD_STRIDE]
        xyz = np.column_stack([points["x"], points["y"], points["z"]])
        self.log("world/husky/lidar", rr.Transform3D(translation=self._lidar_mount))
        self.log(
            "world/husky/lidar/by_class",
            rr.Points3D(xyz, colors=CLASS_PALETTE[points["label"]], radii=0.03),
        )
        # 0 at the ground (the mount's height below the sensor), 1 at 4 m above it
        height = np.clip((xyz[:, 2] + self._lidar_mount[2]) / 4.0, 0.0, 1.0)
        colors = np.column_stack([255 * height, 80 + 100 * (1 - height), 255 * (1 - height)])
        self.log(
            "world/husky/lidar/by_height",
            rr.Points3D(xyz, colors=colors.astype(np.uint8), radii=0.03),
        )

    def set_lidar_mount(self, translation: np.ndarray) -> None:
        """The LiDAR's fixed offset in the robot frame (m), for world/husky/lidar."""
        self._lidar_mount = np.asarray(translation, dtype=float)

    def log_text(self, text: str) -> None:
        """A text event (navigator state changes) on the current timelines."""
        if self.enabled:
            self.log("events", rr.TextLog(text))

    def log_command(self, v: float, w: float) -> None:
        """Commanded linear and angular velocity as time series."""
        self.log_scalar("plots/v_cmd", v)
        self.log_scalar("plots/w_cmd", w)

    def close(self) -> None:
        """Write the full driven path and flush the file."""
        if not self.enabled:
            return
        if self._driven:
            self.log("world/path/driven", rr.LineStrips3D([self._driven], colors=[[30, 120, 255]]))
        for entity_path, (times, values) in self._series.items():
            self._stream.send_columns(
                entity_path,
                indexes=[rr.TimeColumn("sim_time", duration=times)],
                columns=rr.Scalars.columns(scalars=values),
            )
        self._series = {}
        self._stream.flush()
        self._stream.disconnect()


def recording_blueprint(cameras: Sequence[str] = ()) -> rrb.Blueprint:
    """The layout a run opens in: the 3D world and robot with the navigator's events below it;
    the map (route, roads, GNSS fixes) over the time series: cross-track error, commanded v and
    w, and the IMU in tabs. One 2D view per camera (images under world/husky/<camera>)."""
    hidden_images = [f"- world/husky/{camera}" for camera in cameras]
    world = rrb.Spatial3DView(name="World", origin="world", contents=["world/**", *hidden_images])
    events = rrb.TextLogView(name="Navigator events", origin="events")
    left = rrb.Vertical(world, events, row_shares=[4, 1])
    if cameras:
        images = [rrb.Spatial2DView(name=c, origin=f"world/husky/{c}") for c in cameras]
        left = rrb.Vertical(world, rrb.Horizontal(events, *images), row_shares=[3, 2])
    imu = rrb.Tabs(
        rrb.TimeSeriesView(
            name="IMU angular velocity (rad/s)", origin="plots/imu/angular_velocity"
        ),
        rrb.TimeSeriesView(
            name="IMU linear acceleration (m/s²)", origin="plots/imu/linear_acceleration"
        ),
        rrb.TimeSeriesView(name="IMU yaw (rad)", origin="plots/imu/yaw"),
    )
    right = rrb.Vertical(
        rrb.MapView(name="Map: route and GNSS", origin="map"),
        rrb.TimeSeriesView(name="Cross-track error (m)", origin="plots/xte"),
        rrb.Horizontal(
            rrb.TimeSeriesView(name="v command (m/s)", origin="plots/v_cmd"),
            rrb.TimeSeriesView(name="w command (rad/s)", origin="plots/w_cmd"),
        ),
        imu,
        row_shares=[3, 1, 1, 1],
    )
    return rrb.Blueprint(rrb.Horizontal(left, right, column_shares=[3, 2]), collapse_panels=False)


def surface_mesh(
    model: mujoco.MjModel, data: mujoco.MjData, geom_id: int
) -> tuple[np.ndarray, np.ndarray]:
    """World-frame triangle mesh (vertices (N,3), faces (M,3)) of a plane, hfield or mesh geom."""
    rotation = data.geom_xmat[geom_id].reshape(3, 3)
    origin = data.geom_xpos[geom_id]
    geom_type = model.geom_type[geom_id]
    if geom_type == GEOM.mjGEOM_PLANE:
        half_x, half_y = model.geom_size[geom_id][:2]
        local = np.array(
            [[-half_x, -half_y, 0], [half_x, -half_y, 0], [half_x, half_y, 0], [-half_x, half_y, 0]]
        )
        faces = np.array([[0, 1, 2], [0, 2, 3]])
    elif geom_type == GEOM.mjGEOM_HFIELD:
        hfield = model.geom_dataid[geom_id]
        rows, cols = model.hfield_nrow[hfield], model.hfield_ncol[hfield]
        half_x, half_y, top, _ = model.hfield_size[hfield]
        start = model.hfield_adr[hfield]
        heights = model.hfield_data[start : start + rows * cols].reshape(rows, cols) * top
        xs = np.linspace(-half_x, half_x, cols)
        ys = np.linspace(-half_y, half_y, rows)
        grid_x, grid_y = np.meshgrid(xs, ys)
        local = np.stack([grid_x.ravel(), grid_y.ravel(), heights.ravel()], axis=1)
        index = np.arange(rows * cols).reshape(rows, cols)
        a, b = index[:-1, :-1].ravel(), index[:-1, 1:].ravel()
        c, d = index[1:, 1:].ravel(), index[1:, :-1].ravel()
        faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    else:
        mesh = model.geom_dataid[geom_id]
        vstart, vcount = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        fstart, fcount = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
        local = model.mesh_vert[vstart : vstart + vcount].astype(float)
        faces = model.mesh_face[fstart : fstart + fcount].astype(np.int64)
    return local @ rotation.T + origin, faces
