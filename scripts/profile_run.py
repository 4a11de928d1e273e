"""Profile one `husky-sim run`, and time the IMU and GNSS per sample.

    .venv/bin/python scripts/profile_run.py run [--duration 200] [--scenario NAME]
        [--out DIR] [--profile FILE] [--wall] [--top 25]
    .venv/bin/python scripts/profile_run.py sensors [--scenario NAME] [--samples 20000]

`run` runs the CLI's `run --no-record` under cProfile, imports included (the CLI is imported
inside the profile), and prints the top entries by cumulative and by own time. The profile's
clock is the process's CPU time unless --wall: on a shared machine CPU time does not count the
time other processes held the cores. `sensors` builds the scenario's simulation and sensor
suite, drives the robot a little, and reports microseconds (CPU) per IMU sample, GNSS fix and
GNSS sky-blockage query at the robot's pose; the first call of each is excluded (warm-up).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import platform
import pstats
import time


def profile_run(arguments: argparse.Namespace) -> None:
    """cProfile over the CLI's run verb; prints the summaries and the run's own figures."""
    timer = time.perf_counter if arguments.wall else time.process_time
    profiler = cProfile.Profile(timer)
    wall, cpu = time.perf_counter(), time.process_time()
    profiler.enable()
    from husky_sim.cli import main

    status = main(
        [
            "run",
            arguments.scenario,
            "--duration",
            str(arguments.duration),
            "--no-record",
            "--out",
            arguments.out,
        ]
    )
    profiler.disable()
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    profiler.dump_stats(arguments.profile)
    for order in ("cumulative", "tottime"):
        text = io.StringIO()
        pstats.Stats(profiler, stream=text).sort_stats(order).print_stats(arguments.top)
        print(f"--- by {order} ---")
        print(text.getvalue().split("\n", 6)[-1].rstrip())
    print(f"run exit status {status}: wall {wall:.2f} s, CPU {cpu:.2f} s (under the profiler)")
    print(f"{platform.processor() or platform.machine()}, load average {os.getloadavg()}")


def time_sensors(arguments: argparse.Namespace) -> None:
    """Microseconds of CPU per IMU sample, GNSS fix and sky-blockage query."""
    from husky_sim.api import load_scenario_input
    from husky_sim.sensors.suite import attach_sensors
    from husky_sim.sim.simulation import Simulation
    from husky_sim.sim.world import build_world
    from husky_sim.types import Twist

    scenario = load_scenario_input(arguments.scenario)
    sim = Simulation(build_world(scenario.world), scenario.simulation, scenario.drive)
    suite = attach_sensors(sim, scenario.sensors, scenario.seed)
    for _ in range(20):  # 2 s of driving: a moving robot, rates and accelerations not zero
        sim.step(Twist(0.5, 0.1))
    imu, gnss = suite.sensors["imu"], suite.sensors["gnss"]
    antenna = sim.data.site_xpos[gnss.site_id].copy()
    samples = arguments.samples
    cases = (
        ("imu.sample", imu.sample, sim.data, samples),
        ("gnss.sample", gnss.sample, sim.data, samples // 10),
        ("gnss.sky_blocked_share", gnss.sky_blocked_share, antenna, samples // 10),
    )
    for name, function, argument, count in cases:
        function(argument)
        started = time.process_time()
        for _ in range(count):
            function(argument)
        elapsed = time.process_time() - started
        print(f"{name:24s} {1e6 * elapsed / count:8.1f} us  ({count} calls)")
    suite.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    verbs = parser.add_subparsers(dest="verb", required=True)
    run = verbs.add_parser("run", help="cProfile one run")
    run.add_argument("--scenario", default="obstacle_navigation")
    run.add_argument("--duration", type=float, default=200.0)
    run.add_argument("--out", default="/tmp/husky-sim-profile-run")
    run.add_argument("--profile", default="/tmp/husky-sim-profile.out")
    run.add_argument("--wall", action="store_true", help="profile wall time, not CPU time")
    run.add_argument("--top", type=int, default=25)
    sensors = verbs.add_parser("sensors", help="time the IMU and GNSS per sample")
    sensors.add_argument("--scenario", default="obstacle_navigation")
    sensors.add_argument("--samples", type=int, default=20000)
    arguments = parser.parse_args()
    if arguments.verb == "run":
        profile_run(arguments)
    else:
        time_sensors(arguments)


if __name__ == "__main__":
    main()
