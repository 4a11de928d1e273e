"""Benchmark of the dm_env environment (husky_sim.env): control steps (0.1 s) per second.

A random-policy rollout (uniform actions within the action spec, seeded) on the obstacle
course, with the LiDAR range image observed and without; the median of the repeats. Only the
env.step calls are timed (load and the first reset are not); a step that ends an episode and
the reset after it are counted as they come.

    .venv/bin/python scripts/bench_env.py [--scenario obstacle_navigation] [--steps 300]
        [--repeats 3] [--classified] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import time

import numpy as np

import husky_sim.env as husky_env


def rollout_rate(scenario: str, steps: int, seed: int, lidar: bool, classified: bool) -> float:
    """Control steps per second (wall clock) of one random rollout of `steps` steps (the
    scenario's control period: 0.1 s by default)."""
    options = {"classifier": "geometric"} if classified else {}
    env = husky_env.load(scenario, seed, lidar=lidar, classified=classified, **options)
    spec = env.action_spec()
    rng = np.random.default_rng(seed)
    actions = rng.uniform(spec.minimum, spec.maximum, size=(steps, 2))
    env.reset()
    started = time.perf_counter()
    for action in actions:
        env.step(action)
    elapsed = time.perf_counter() - started
    env.close()
    return steps / elapsed


def cpu_model() -> str:
    """The CPU's model name (lscpu), or the platform's processor string."""
    try:
        listing = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return platform.processor() or "unknown"
    for line in listing.splitlines():
        if line.startswith("Model name:"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or "unknown"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="obstacle_navigation")
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--classified", action="store_true", help="also lidar + geometric mask")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    modes = {"lidar off": (False, False), "lidar on": (True, False)}
    if args.classified:
        modes["lidar + classified (geometric)"] = (True, True)
    # A first short rollout compiles the numba kernels (LiDAR, GNSS), outside the timing.
    rollout_rate(args.scenario, 2, 0, True, args.classified)
    rates: dict[str, float] = {}
    runs: dict[str, list[float]] = {}
    for label, (lidar, classified) in modes.items():
        runs[label] = [
            rollout_rate(args.scenario, args.steps, seed, lidar, classified)
            for seed in range(args.repeats)
        ]
        rates[label] = statistics.median(runs[label])
    report = {
        "scenario": args.scenario,
        "steps": args.steps,
        "repeats": args.repeats,
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "steps_per_second": rates,
        "runs": runs,
    }
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(f"{args.scenario}: {args.steps}-step random rollouts, median of {args.repeats}")
    print(f"CPU: {report['cpu']} ({report['cores']} cores)")
    for label, rate in rates.items():
        each = ", ".join(f"{value:.1f}" for value in runs[label])
        print(f"  {label:32s} {rate:7.1f} steps/s  (runs: {each})")


if __name__ == "__main__":
    main()
