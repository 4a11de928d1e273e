"""Performance figures for `husky-sim bench`: medians of several runs, never asserted in tests."""

from __future__ import annotations

import statistics
import time

from husky_sim.scenario import WORLDS_DIR
from husky_sim.sim.simulation import Simulation, StartPose
from husky_sim.sim.world import build_world
from husky_sim.sim.world_config import load_world
from husky_sim.types import Twist


def physics_rtf(repeats: int, sim_seconds: float = 20.0) -> tuple[float, int]:
    """Median real-time factor of the Husky driving a curve in obstacle_course (physics only)."""
    world = build_world(load_world(WORLDS_DIR / "obstacle_course.yaml"))
    sim = Simulation(world, start=StartPose(0.0, 0.0, 0.0))
    factors = []
    for _ in range(repeats):
        sim.reset()
        start = time.perf_counter()
        for _ in range(int(sim_seconds / sim.config.control_period)):
            sim.step(Twist(0.5, 0.2))
        factors.append(sim.time / (time.perf_counter() - start))
    return statistics.median(factors), len(world.obstacles)


def run_benchmarks(repeats: int = 5) -> dict[str, float]:
    """All figures, keyed as DESIGN.md names them."""
    rtf, obstacles = physics_rtf(repeats)
    return {"physics_rtf": round(rtf, 1), "obstacles": obstacles, "repeats": repeats}
