"""`husky-sim course`: generate a seeded procedural navigation course into a folder.

Writes DIR/world.yaml, DIR/scenario.yaml (run it with `husky-sim run DIR/scenario.yaml`),
DIR/course.json and DIR/course.png (husky_sim.courses.writer). The parser needs nothing heavy
(`husky-sim --help` answers at once): the generator is imported when a course is made.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from husky_sim.errors import InputError

# CourseConfig's defaults, stated here so that the parser needs no import of the generator
# (tests/test_courses.py checks that the two agree).
DEFAULT_DIFFICULTY = "medium"
DEFAULT_WAYPOINTS = 6


def add_course_parser(verbs) -> argparse.ArgumentParser:
    """Register the `course` verb on an argparse subparsers object; returns its parser."""
    course = verbs.add_parser(
        "course",
        help="generate a seeded procedural navigation course (world, scenario, map)",
        epilog="Same seed and options, same course. Every course is checked solvable on the "
        "ground-truth occupancy (re-drawn from the next attempt's stream if not).",
    )
    course.add_argument("--seed", type=int, default=0, help="course seed (default 0)")
    course.add_argument(
        "--difficulty",
        default=DEFAULT_DIFFICULTY,
        help=f"easy, medium or hard (default {DEFAULT_DIFFICULTY})",
    )
    course.add_argument(
        "--waypoints",
        type=int,
        default=DEFAULT_WAYPOINTS,
        help=f"waypoints on the route (default {DEFAULT_WAYPOINTS})",
    )
    course.add_argument("--out", help="output folder (default runs/course-<difficulty>-<seed>/)")
    return course


def course_config_of(args: argparse.Namespace):
    """The CourseConfig of the options; InputError naming the option and its value."""
    from husky_sim.config import from_mapping
    from husky_sim.courses.config import CourseConfig

    section = {"seed": args.seed, "difficulty": args.difficulty, "waypoints": args.waypoints}
    try:
        return from_mapping(CourseConfig, section)
    except InputError as error:  # "seed: expected ..." -> "--seed: expected ..."
        raise InputError(f"--{error}") from None


def cmd_course(args: argparse.Namespace) -> int:
    """Generate, write, print a summary; 0 on success. Bad input raises InputError."""
    config = course_config_of(args)
    from husky_sim.courses.generator import generate_course
    from husky_sim.courses.writer import write_course

    out = Path(args.out) if args.out else Path("runs") / f"course-{config.difficulty}-{config.seed}"
    began = time.perf_counter()
    course = generate_course(config)
    generated = time.perf_counter() - began
    files = write_course(course, out)
    kinds = sorted({feature.kind for feature in course.features})
    print(f"course          {course.name} ({config.difficulty}, seed {config.seed})")
    print(
        f"route           {len(course.waypoints)} waypoints, "
        f"{sum(leg.straight_m for leg in course.legs):.1f} m straight, "
        f"{course.shortest_length_m:.1f} m shortest free path"
    )
    print(f"features        {len(course.features)}: {', '.join(kinds)}")
    print(f"obstacles       {len(course.world.obstacles)}, terrain {course.world.terrain.type}")
    print(
        f"generated       in {generated:.1f} s (attempt {course.attempt + 1}, "
        f"{len(course.rejected)} re-drawn as unsolvable)"
    )
    print(f"duration        {course.duration_s:g} s (scenario)")
    print(
        f"outputs         {out}/ ({files.world.name}, {files.scenario.name}, "
        f"{files.record.name}, {files.figure.name}); run: husky-sim run {files.scenario}"
    )
    return 0
