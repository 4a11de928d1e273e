"""Performance figures for `husky-sim bench`: medians of several runs, never asserted in tests.

All figures use worlds/obstacle_course.yaml with the Husky driving a curve, so sweep motion
distortion is on and the scene is the one the navigation stack sees.
"""

from __future__ import annotations

import os
import platform
import statistics
import time
from dataclasses import replace

import numpy as np

from husky_sim.progress import progress_bar
from husky_sim.scenario import WORLDS_DIR
from husky_sim.sensors.lidar import Lidar, LidarConfig
from husky_sim.sensors.raycast import Raycaster
from husky_sim.sensors.suite import SensorsConfig, attach_sensors, sensor_rng
from husky_sim.sim.simulation import Simulation, StartPose
from husky_sim.sim.world import build_world
from husky_sim.sim.world_config import load_world
from husky_sim.types import Twist

DRIVE = Twist(0.5, 0.2)
START = StartPose(18.0, 0.0, 1.5708)  # on the route, heading along it


def _simulation() -> Simulation:
    return Simulation(build_world(load_world(WORLDS_DIR / "obstacle_course.yaml")), start=START)


def _rtf(sim: Simulation, repeats: int, sim_seconds: float) -> float:
    factors = []
    for _ in range(repeats):
        sim.reset()
        start = time.perf_counter()
        for _ in range(int(round(sim_seconds / sim.config.control_period))):
            sim.step(DRIVE)
        factors.append(sim.time / (time.perf_counter() - start))
    return statistics.median(factors)


def physics_rtf(repeats: int, sim_seconds: float = 20.0) -> tuple[float, int]:
    """Median real-time factor of the Husky alone (no sensors); and the obstacle count."""
    sim = _simulation()
    return _rtf(sim, repeats, sim_seconds), len(sim.world.obstacles)


def physics_rtf_rough(repeats: int, sim_seconds: float = 20.0) -> float:
    """Median real-time factor of the Husky alone on worlds/rough_terrain.yaml (wheels on the
    fractal heightfield), the same drive as `physics_rtf` from the rock-free centre."""
    sim = Simulation(
        build_world(load_world(WORLDS_DIR / "rough_terrain.yaml")), start=StartPose(0.0, 0.0, 0.0)
    )
    return _rtf(sim, repeats, sim_seconds)


def sensors_rtf(config: SensorsConfig, repeats: int, sim_seconds: float = 5.0) -> float:
    """Median real-time factor with the given sensors attached (scheduled at their rates)."""
    sim = _simulation()
    attach_sensors(sim, config, seed=0)
    return _rtf(sim, repeats, sim_seconds)


def lidar_scan_ms(columns: int, repeats: int) -> float:
    """Median wall time (ms) of one full 128-beam scan with labels, noise and sweep motion."""
    sim = _simulation()
    for _ in range(5):
        sim.step(DRIVE)  # moving: the sweep is cast from per-column poses
    raycaster = Raycaster.from_model(sim.model, sim.data, sim.semantics)
    lidar = Lidar(
        LidarConfig(columns=columns), sim.model, sim.semantics, sensor_rng(0, "lidar"), raycaster
    )
    lidar.sample(sim.data)  # warm-up
    times = []
    for _ in range(max(repeats, 5)):
        start = time.perf_counter()
        lidar.sample(sim.data)
        times.append(time.perf_counter() - start)
    return 1000.0 * statistics.median(times)


def mujoco_lidar_scan_ms(columns: int, repeats: int) -> float | None:
    """The same rays through the PyPI package mujoco-lidar's CPU backend (None if absent).

    Install it with `pip install -e '.[bench]'`; it casts through mujoco.mj_multiRay, without
    labels, noise or sweep motion, so the comparison favours it.
    """
    try:
        from mujoco_lidar import MjLidarWrapper
    except ImportError:
        return None
    sim = _simulation()
    robot_body = sim.model.body("base").id
    wrapper = MjLidarWrapper(
        sim.model,
        site_name=LidarConfig().site,
        backend="cpu",
        cutoff_dist=120.0,
        args={"bodyexclude": robot_body},
    )
    altitudes = LidarConfig(columns=columns).altitudes()
    azimuths = -2.0 * np.pi * np.arange(columns) / columns
    phi = np.repeat(altitudes, columns)
    theta = np.tile(azimuths, altitudes.size)
    times = []
    for _ in range(max(1, min(repeats, 3))):  # ~1-3 s per scan: keep the bench short
        start = time.perf_counter()
        wrapper.trace_rays(sim.data, theta, phi)
        times.append(time.perf_counter() - start)
    return 1000.0 * statistics.median(times)


def lidar_vs_reference(columns: int, repeats: int) -> tuple[float, float]:
    """Median wall times (ms) of (the lidar_scan_ms scan, a bare Open3D
    `RaycastingScene.cast_rays` of the same sweep's rays), timed in turns so that both see the
    same load. The reference casts the same cast rays, from the same per-column poses, against
    the world as the scan met it before exact primitives: every geom but the planes tessellated
    at 3 mm (510,724 triangles on the obstacle course), on all cores; hits only, no labels,
    noise or points. Their ratio is `lidar_vs_reference_ratio` (issue 16: <= 0.33)."""
    import open3d as o3d

    sim = _simulation()
    for _ in range(5):
        sim.step(DRIVE)
    raycaster = Raycaster.from_model(sim.model, sim.data, sim.semantics)
    lidar = Lidar(
        LidarConfig(columns=columns), sim.model, sim.semantics, sensor_rng(0, "lidar"), raycaster
    )
    rays = o3d.core.Tensor(lidar.sweep_rays(sim.data))
    tessellated = Raycaster.from_model(
        sim.model, sim.data, sim.semantics, engine="open3d", exact_primitives=False
    )
    scene = tessellated.engine.scene
    lidar.sample(sim.data)  # warm-up
    scene.cast_rays(rays)
    scans, references = [], []
    for _ in range(max(repeats, 9)):
        start = time.perf_counter()
        lidar.sample(sim.data)
        scans.append(time.perf_counter() - start)
        start = time.perf_counter()
        scene.cast_rays(rays)
        references.append(time.perf_counter() - start)
    return 1000.0 * statistics.median(scans), 1000.0 * statistics.median(references)


def host_figures() -> dict[str, str | int]:
    """The host the figures were measured on: CPU model (/proc/cpuinfo, else the platform's
    word), logical CPUs, and the threads the LiDAR casts on (one per CPU this process may use)."""
    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as handle:
            names = [
                line.split(":", 1)[1].strip() for line in handle if line.startswith("model name")
            ]
        model = names[0] if names else model
    except OSError:
        pass
    return {
        "host_cpu": model,
        "host_cpus": os.cpu_count() or 1,
        "host_threads_used": len(os.sched_getaffinity(0)),
    }


def replan_figures(repeats: int) -> dict[str, float]:
    """Median ms of: CNN classification of one 1024 x 128 scan, one RRT plan (thesis settings,
    goal hidden behind the wall at waypoint 4: the search uses all 1000 nodes), and a whole
    re-plan as the navigator does it (its perception step: classify, world frame, crop,
    overhead points, blind-zone memory and rings, map; then plan and smooth). rrt_plan_ms
    includes building the map."""
    from husky_sim.navigation.mission_config import NavigatorConfig
    from husky_sim.navigation.sweep_perception import SweepPerception
    from husky_sim.perception.traversability import TraversabilityClassifier
    from husky_sim.planning.rrt import plan_rrt_on_map
    from husky_sim.planning.smoothing import smooth_path
    from husky_sim.runner import robot_geometry
    from husky_sim.types import Pose2D

    sim = Simulation(
        build_world(load_world(WORLDS_DIR / "obstacle_course.yaml")),
        start=StartPose(0.0, 18.0, 3.1416),
    )
    raycaster = Raycaster.from_model(sim.model, sim.data, sim.semantics)
    cloud = Lidar(
        LidarConfig(), sim.model, sim.semantics, sensor_rng(0, "lidar"), raycaster
    ).sample(sim.data)
    classifier = TraversabilityClassifier()
    goal, config = (-9.0, 15.588), NavigatorConfig()
    pose = Pose2D(0.0, 18.0, 3.1416)
    mount = robot_geometry(sim.model, SensorsConfig()).lidar

    def replan(seed: int) -> tuple[float, float, float]:
        began = time.perf_counter()
        seen = SweepPerception(config, classifier, mount).perceive(cloud, pose)
        planning = time.perf_counter()
        result = plan_rrt_on_map(
            (pose.x, pose.y), goal, seen.cloud_map, np.random.default_rng(seed), config.rrt
        )
        planned = time.perf_counter()
        if len(result.path) >= 2:
            smooth_path(result.path, seen.cloud_map)
        plan = seen.map_time_s + planned - planning
        return seen.classify_time_s, plan, time.perf_counter() - began

    replan(0)  # warm-up
    runs = [replan(seed) for seed in range(max(repeats, 3))]
    classify, plan, whole = (statistics.median(column) for column in zip(*runs, strict=True))
    return {
        "classify_ms": round(1000 * classify, 1),
        "rrt_plan_ms": round(1000 * plan, 1),
        "replan_ms": round(1000 * whole, 1),
    }


def hdl64_cloud(columns: int = 1875, seed: int = 0) -> np.ndarray:
    """A synthetic HDL-64-like frame: 64 beams (+2 deg to -24.9 deg, the HDL-64E's two blocks)
    x `columns` azimuths (default 120,000 points), float32 (N, 3) xyz in metres, sensor frame,
    sensor 1.73 m above flat ground (KITTI's mount). The scene is drawn from
    `numpy.random.default_rng(seed)`: ~60 boxes (cars 4.5 x 1.8 x 1.5 m and 0.6 m crates, sizes
    x 0.7-1.4) within 35 m, inside a 6 m high wall 40 m away on every side, so every ray hits;
    range noise sigma 2 cm. Ray-box hits are exact (slab test)."""
    generator = np.random.default_rng(seed)
    mount = 1.73
    altitudes = np.radians(
        np.concatenate([np.linspace(2.0, -8.33, 32), np.linspace(-8.83, -24.9, 32)])
    )
    azimuths = 2.0 * np.pi * np.arange(columns) / columns
    altitude, azimuth = np.meshgrid(altitudes, azimuths, indexing="ij")
    directions = np.stack(
        [np.cos(altitude) * np.cos(azimuth), np.cos(altitude) * np.sin(azimuth), np.sin(altitude)],
        axis=-1,
    ).reshape(-1, 3)
    centres = generator.uniform(-35.0, 35.0, (60, 2))
    centres = centres[np.hypot(centres[:, 0], centres[:, 1]) > 4.0]
    cars = generator.random((centres.shape[0], 1)) < 0.5
    sizes = np.where(cars, [4.5, 1.8, 1.5], [0.6, 0.6, 0.6])
    sizes = sizes * generator.uniform(0.7, 1.4, (centres.shape[0], 1))
    lows = np.column_stack([centres - sizes[:, :2] / 2, np.full(centres.shape[0], -mount)])
    highs = np.column_stack([centres + sizes[:, :2] / 2, sizes[:, 2] - mount])
    half, thickness, top = 40.0, 0.5, 6.0 - mount
    outer = half + thickness
    wall_lows = [
        [-outer, -outer, -mount],
        [half, -outer, -mount],
        [-outer, -outer, -mount],
        [-outer, half, -mount],
    ]
    wall_highs = [
        [-half, outer, top],
        [outer, outer, top],
        [outer, -half, top],
        [outer, outer, top],
    ]
    lows, highs = np.vstack([lows, wall_lows]), np.vstack([highs, wall_highs])
    with np.errstate(divide="ignore", invalid="ignore"):
        inverse = 1.0 / directions
        ranges = np.where(directions[:, 2] < 0, -mount / directions[:, 2], np.inf)  # ground
        for low, high in zip(lows, highs, strict=True):
            entry, leave = low * inverse, high * inverse
            near = np.nanmax(np.minimum(entry, leave), axis=1)
            far = np.nanmin(np.maximum(entry, leave), axis=1)
            hit = (near <= far) & (near > 0) & (near < ranges)
            ranges = np.where(hit, near, ranges)
    ranges = ranges + generator.normal(0.0, 0.02, ranges.shape)
    return (directions * ranges[:, None]).astype(np.float32)


def classify_120k_ms(repeats: int) -> float:
    """Median ms of the CNN's `classify` (TraversabilityClassifier defaults: shipped model, one
    torch thread) of a 120,000-point HDL-64-size cloud (`hdl64_cloud`), after one warm-up."""
    from husky_sim.perception.traversability import TraversabilityClassifier

    cloud = hdl64_cloud()
    classifier = TraversabilityClassifier()
    classifier.classify(cloud)  # warm-up
    times = [classifier.classify(cloud).time_s for _ in range(max(repeats, 5))]
    return 1000.0 * statistics.median(times)


def run_benchmarks(repeats: int = 5) -> dict[str, float | int | str | None]:
    """All figures, keyed as DESIGN.md and the issues name them. On a terminal, a bar of
    figure groups done / total on stderr (husky_sim.progress; never in logs)."""
    figures: dict[str, float | int | str | None] = dict(host_figures())
    bar = progress_bar(total=8, desc="bench", unit="figure")
    rtf, obstacles = physics_rtf(repeats)
    figures["physics_rtf"] = round(rtf, 1)
    figures["obstacles"] = obstacles
    rough = physics_rtf_rough(repeats)
    figures["physics_rtf_rough"] = round(rough, 1)
    figures["physics_rough_vs_flat_ratio"] = round(rtf / rough, 2)  # target <= 1.5 (issue 16)
    bar.update()
    for columns in (512, 1024, 2048):
        figures[f"lidar_scan_ms_{columns}"] = round(lidar_scan_ms(columns, repeats), 2)
        bar.update()
    figures["lidar_scan_ms"] = figures["lidar_scan_ms_1024"]
    reference = mujoco_lidar_scan_ms(1024, repeats)
    figures["mujoco_lidar_scan_ms"] = None if reference is None else round(reference, 1)
    figures["lidar_vs_mujoco_lidar_ratio"] = (
        None if reference is None else round(reference / figures["lidar_scan_ms_1024"], 1)
    )
    scan, tessellated = lidar_vs_reference(1024, repeats)
    figures["lidar_reference_open3d_ms"] = round(tessellated, 2)
    figures["lidar_vs_reference_ratio"] = round(scan / tessellated, 3)
    bar.update()
    no_lidar = SensorsConfig(lidar=replace(LidarConfig(), enabled=False))
    gnss_imu = sensors_rtf(no_lidar, repeats)
    figures["gnss_imu_rtf"] = round(gnss_imu, 1)
    figures["gnss_imu_overhead"] = round(rtf / gnss_imu, 3)  # physics-only time / with GNSS+IMU
    bar.update()
    figures["full_sensor_rtf"] = round(sensors_rtf(SensorsConfig(), repeats), 2)
    bar.update()
    figures.update(replan_figures(repeats))
    figures["classify_ms_120k"] = round(classify_120k_ms(repeats), 1)  # issue 16: <= 150
    bar.update()
    bar.close()
    figures["repeats"] = repeats
    return figures
