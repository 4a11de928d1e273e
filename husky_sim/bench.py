"""Performance figures for `husky-sim bench`: medians of several runs, never asserted in tests.

All figures use worlds/obstacle_course.yaml with the Husky driving a curve, so sweep motion
distortion is on and the scene is the one the navigation stack sees.
"""

from __future__ import annotations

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
        site_name="lidar",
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
    mount = sim.model.site("lidar").pos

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


def run_benchmarks(repeats: int = 5) -> dict[str, float | int | None]:
    """All figures, keyed as DESIGN.md and the issues name them. On a terminal, a bar of
    figure groups done / total on stderr (husky_sim.progress; never in logs)."""
    figures: dict[str, float | int | None] = {}
    bar = progress_bar(total=8, desc="bench", unit="figure")
    rtf, obstacles = physics_rtf(repeats)
    figures["physics_rtf"] = round(rtf, 1)
    figures["obstacles"] = obstacles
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
    bar.update()
    no_lidar = SensorsConfig(lidar=replace(LidarConfig(), enabled=False))
    gnss_imu = sensors_rtf(no_lidar, repeats)
    figures["gnss_imu_rtf"] = round(gnss_imu, 1)
    figures["gnss_imu_overhead"] = round(rtf / gnss_imu, 3)  # physics-only time / with GNSS+IMU
    bar.update()
    figures["full_sensor_rtf"] = round(sensors_rtf(SensorsConfig(), repeats), 2)
    bar.update()
    figures.update(replan_figures(repeats))
    bar.update()
    bar.close()
    figures["repeats"] = repeats
    return figures
