"""Benchmark of the RRT local planner on synthetic LiDAR scans of an obstacle course.

Usage: .venv/bin/python scripts/bench_rrt.py [--repeats N] [--runs N] [--json]

The scan is an analytic OS1-128-like ray cast (128 rings over +-22.5 deg, 0.7 m above flat
ground, 2 cm range noise) through vertical prisms (a wall, a car, trees, a box, a building, a
boundary wall), cropped to 20 m. Ground returns form the traversable cloud, prism returns the
obstacle cloud, both in the world frame (the robot stands at ROBOT_POSE). The goal lies 15 m
ahead. A wall ends 0.4 m short of the straight line and a car stands 2.1 m beside it on the
other side: the path must thread the 2.5 m gap between them (1 m margin on each side).

Figures (medians over seeds; each plan is timed from the raw clouds, map building included):
  rrt_plan_ms              four scans 1 m apart while approaching (512 columns each), blind
                           zone filled: the goal is reachable; the headline figure.
  rrt_plan_detour_ms       dense ground (0.1 m grid) and a 6.5 m wall across the line: the
                           tree must grow around its end (tens of nodes).
  rrt_plan_single_scan_ms  one scan (1024 columns): beyond ~10 m the rings lie more than
                           2 * epsilon apart, so the goal is not reached and the tree uses all
                           max_nodes (the navigator's "go to the nearest node, re-plan" case).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time
from dataclasses import dataclass

import numpy as np

from husky_sim.planning.blind_zone import with_blind_zone
from husky_sim.planning.rrt import RrtConfig, RrtResult, plan_rrt
from husky_sim.planning.smoothing import smooth_path

ROBOT_POSE = (35.0, -12.0, 0.6)  # world x, y (m), heading (rad)
GOAL_AHEAD = (15.0, 0.0)  # robot frame, m


@dataclass(frozen=True)
class Prism:
    """A vertical prism: a box (centre, half sizes, yaw) or a cylinder (half_width = 0)."""

    x: float
    y: float
    half_length: float  # box half size along its yaw axis, or the cylinder radius
    half_width: float  # 0 for a cylinder
    yaw: float
    height: float


def course(rng: np.random.Generator, jitter: float) -> list[Prism]:
    """Obstacles in the robot's frame (x forward); the goal sits at (15, 0)."""
    base = [
        Prism(7.0, -2.4, 0.15, 2.0, 0.0, 1.5),  # the wall in the way: y in [-4.4, -0.4]
        Prism(7.5, 3.0, 2.25, 0.9, 0.0, 1.5),  # a car across the gap: y in [2.1, 3.9]
        Prism(4.0, 4.5, 0.3, 0.0, 0.0, 4.0),  # trees
        Prism(-3.0, -5.0, 0.35, 0.0, 0.0, 4.0),
        Prism(9.0, -7.0, 0.3, 0.0, 0.0, 4.0),
        Prism(13.5, -3.0, 0.25, 0.0, 0.0, 4.0),
        Prism(2.0, -3.0, 0.6, 0.6, 0.5, 1.0),  # a box
        Prism(19.0, 0.0, 0.2, 10.0, 0.0, 2.0),  # a boundary wall behind the goal
        Prism(-10.0, 2.0, 3.0, 5.0, 0.0, 6.0),  # a building behind the robot
    ]
    moved = base[:2]  # the wall and the car keep the gap: jitter the rest
    for prism in base[2:]:
        dx, dy = rng.uniform(-jitter, jitter, 2)
        moved.append(
            Prism(
                prism.x + dx,
                prism.y + dy,
                prism.half_length,
                prism.half_width,
                prism.yaw,
                prism.height,
            )
        )
    return moved


def _entry_distances(origin: np.ndarray, directions: np.ndarray, prism: Prism) -> np.ndarray:
    """Horizontal distance along each ray (A,) to the prism's side, inf where it misses."""
    centre = np.array([prism.x, prism.y]) - origin
    if prism.half_width == 0.0:
        along = directions @ centre
        squared = along**2 - (centre @ centre - prism.half_length**2)
        hit = (squared >= 0) & (along - np.sqrt(np.maximum(squared, 0)) > 0)
        return np.where(hit, along - np.sqrt(np.maximum(squared, 0)), np.inf)
    cos, sin = math.cos(prism.yaw), math.sin(prism.yaw)
    # Slab test in the box frame.
    local_origin = np.array([-centre @ (cos, sin), -centre @ (-sin, cos)])
    local_dirs = np.column_stack([directions @ (cos, sin), directions @ (-sin, cos)])
    half = np.array([prism.half_length, prism.half_width])
    with np.errstate(divide="ignore", invalid="ignore"):
        low = (-half - local_origin) / local_dirs
        high = (half - local_origin) / local_dirs
    near = np.nanmax(np.minimum(low, high), axis=1)
    far = np.nanmin(np.maximum(low, high), axis=1)
    return np.where((near <= far) & (near > 0), near, np.inf)


def synthetic_scan(
    sensor_xy: np.ndarray,
    heading: float,
    prisms: list[Prism],
    rng: np.random.Generator,
    *,
    height: float = 0.7,
    rings: int = 128,
    columns: int = 1024,
    max_range: float = 20.0,
    range_noise: float = 0.02,
) -> tuple[np.ndarray, np.ndarray]:
    """(traversable (N, 3), obstacle (M, 3)) returns in the frame the prisms are given in."""
    azimuths = heading + np.linspace(-math.pi, math.pi, columns, endpoint=False)
    directions = np.column_stack([np.cos(azimuths), np.sin(azimuths)])
    slopes = np.tan(np.radians(np.linspace(-22.5, 22.5, rings)))
    entry = np.stack([_entry_distances(sensor_xy, directions, p) for p in prisms], axis=1)
    tops = np.array([p.height for p in prisms])
    beam_z = height + entry[:, None, :] * slopes[None, :, None]  # (A, R, K)
    hits = (beam_z >= 0) & (beam_z <= tops) & np.isfinite(entry[:, None, :])
    obstacle_range = np.where(hits, entry[:, None, :], np.inf).min(axis=2)  # (A, R)
    with np.errstate(divide="ignore"):
        ground_range = np.where(slopes < 0, height / -slopes, np.inf)[None, :]
    first = np.minimum(obstacle_range, ground_range)
    noisy = first + rng.normal(0.0, range_noise, first.shape)
    keep = first <= max_range
    ground = keep & (ground_range <= obstacle_range)
    points = []
    for mask, is_ground in ((ground, True), (keep & ~ground, False)):
        a, r = np.nonzero(mask)
        xy = sensor_xy + directions[a] * noisy[a, r][:, None]
        z = np.zeros(len(a)) if is_ground else height + noisy[a, r] * slopes[r]
        points.append(np.column_stack([xy, z + rng.normal(0.0, 0.01, len(a))]))
    return points[0], points[1]


def _to_world(points: np.ndarray) -> np.ndarray:
    x, y, heading = ROBOT_POSE
    cos, sin = math.cos(heading), math.sin(heading)
    world = points.copy()
    world[:, 0] = x + cos * points[:, 0] - sin * points[:, 1]
    world[:, 1] = y + sin * points[:, 0] + cos * points[:, 1]
    return world


def scene(seed: int, accumulated: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(traversable, obstacles, robot xy, goal xy), world frame, clouds within 20 m of the robot.

    accumulated: four scans (512 columns) 1 m apart while approaching, else one (1024 columns).
    """
    rng = np.random.default_rng(seed)
    prisms = course(rng, jitter=0.3)
    positions, columns = ([-3.0, -2.0, -1.0, 0.0], 512) if accumulated else ([0.0], 1024)
    traversable, obstacles = [], []
    for x in positions:
        ground, solid = synthetic_scan(np.array([x, 0.0]), 0.0, prisms, rng, columns=columns)
        traversable.append(ground[np.hypot(ground[:, 0], ground[:, 1]) <= 20.0])
        obstacles.append(solid[np.hypot(solid[:, 0], solid[:, 1]) <= 20.0])
    robot = _to_world(np.zeros((1, 2)))[0]
    goal = _to_world(np.array([GOAL_AHEAD]))[0]
    return _to_world(np.vstack(traversable)), _to_world(np.vstack(obstacles)), robot, goal


def dense_field(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(traversable, obstacles), world frame: ground every 0.1 m (jittered 2 cm) over 23 m x 16 m
    and a 6.5 m wall across the straight line to the goal (robot frame x = 7, y in [-5, 1.5]),
    so the tree must grow around the wall's end: a long detour."""
    xs, ys = np.arange(-3.0, 20.0, 0.1), np.arange(-8.0, 8.0, 0.1)
    ground = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    ground += rng.uniform(-0.02, 0.02, ground.shape)
    in_wall = (np.abs(ground[:, 0] - 7.15) <= 0.15) & (ground[:, 1] >= -5.0) & (ground[:, 1] <= 1.5)
    ground = ground[~in_wall]
    face = np.linspace(-5.0, 1.5, 131)
    wall = np.vstack([np.column_stack([np.full(131, x), face]) for x in (7.0, 7.3)])
    wall = np.vstack([wall, np.column_stack([np.linspace(7.0, 7.3, 7), np.full(7, 1.5)])])
    ground = np.column_stack([ground, np.zeros(len(ground))])
    wall = np.vstack([np.column_stack([wall, np.full(len(wall), z)]) for z in (0.3, 1.0)])
    return _to_world(ground), _to_world(wall)


def _median_ms(values: list[float]) -> float:
    return round(1e3 * statistics.median(values), 2)


def _plans(
    robot: np.ndarray,
    goal: np.ndarray,
    clouds: tuple[np.ndarray, np.ndarray],
    seed: int,
    config: RrtConfig,
    runs: int,
) -> tuple[list[float], RrtResult]:
    """Wall times (s) of `runs` identical plans (same seed: same tree), and the last result."""
    results = [
        plan_rrt(robot, goal, *clouds, np.random.default_rng(seed), config) for _ in range(runs)
    ]
    return [result.time_s for result in results], results[-1]


def bench_rrt(repeats: int = 10, runs: int = 3) -> dict:
    """Plan timings over `repeats` seeds (scene jitter and planner seed), each plan timed `runs`
    times; medians in ms.

    Keys: rrt_plan_ms (accumulated scans, the goal reachable through the gap: the headline),
    rrt_goal_reached (fraction), rrt_nodes (median), rrt_connect_plan_ms (same scene,
    RRT-Connect), rrt_smooth_ms, rrt_blind_zone_ms, rrt_plan_detour_ms / rrt_detour_nodes /
    rrt_detour_goal_reached (dense ground, the tree grows around a 6.5 m wall),
    rrt_plan_single_scan_ms (one scan: the goal is beyond reach, the tree uses all max_nodes),
    rrt_single_scan_goal_reached, and the cloud sizes of the first scene."""
    config, connect = RrtConfig(), RrtConfig(mode="connect")
    times: dict[str, list[float]] = {
        key: [] for key in ("plan", "connect", "smooth", "blind", "detour", "single")
    }
    outcomes: dict[str, list[float]] = {
        key: [] for key in ("reached", "nodes", "detour_reached", "detour_nodes", "single")
    }
    sizes: dict[str, int] = {}
    for seed in range(repeats):
        traversable, obstacles, robot, goal = scene(seed, accumulated=True)
        began = time.perf_counter()
        traversable = with_blind_zone(traversable, robot)
        times["blind"].append(time.perf_counter() - began)
        sizes = sizes or {
            "rrt_traversable_points": len(traversable),
            "rrt_obstacle_points": len(obstacles),
        }
        clouds = (traversable, obstacles)
        spent, result = _plans(robot, goal, clouds, seed, config, runs)
        times["plan"] += spent
        outcomes["reached"].append(result.goal_reached)
        outcomes["nodes"].append(result.nodes_used)
        began = time.perf_counter()
        smooth_path(result.path, result.cloud_map)
        times["smooth"].append(time.perf_counter() - began)
        times["connect"] += _plans(robot, goal, clouds, seed, connect, runs)[0]
        spent, result = _plans(
            robot, goal, dense_field(np.random.default_rng(seed)), seed, config, runs
        )
        times["detour"] += spent
        outcomes["detour_reached"].append(result.goal_reached)
        outcomes["detour_nodes"].append(result.nodes_used)
        traversable, obstacles, robot, goal = scene(seed, accumulated=False)
        clouds = (with_blind_zone(traversable, robot), obstacles)
        spent, result = _plans(robot, goal, clouds, seed, config, runs)
        times["single"] += spent
        outcomes["single"].append(result.goal_reached)
    return {
        "rrt_plan_ms": _median_ms(times["plan"]),
        "rrt_goal_reached": float(np.mean(outcomes["reached"])),
        "rrt_nodes": float(statistics.median(outcomes["nodes"])),
        "rrt_connect_plan_ms": _median_ms(times["connect"]),
        "rrt_smooth_ms": _median_ms(times["smooth"]),
        "rrt_blind_zone_ms": _median_ms(times["blind"]),
        "rrt_plan_detour_ms": _median_ms(times["detour"]),
        "rrt_detour_nodes": float(statistics.median(outcomes["detour_nodes"])),
        "rrt_detour_goal_reached": float(np.mean(outcomes["detour_reached"])),
        "rrt_plan_single_scan_ms": _median_ms(times["single"]),
        "rrt_single_scan_goal_reached": float(np.mean(outcomes["single"])),
        **sizes,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10, help="seeds to run (default 10)")
    parser.add_argument("--runs", type=int, default=3, help="timed runs per plan (default 3)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    arguments = parser.parse_args()
    figures = bench_rrt(arguments.repeats, arguments.runs)
    if arguments.json:
        print(json.dumps(figures))
        return
    for key, value in figures.items():
        print(f"{key:32s} {value}")


if __name__ == "__main__":
    main()
