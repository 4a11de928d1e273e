"""Courses in scenarios: the `course:` section of a scenario YAML, and the sweep variant.

    course: {seed: 3, difficulty: medium, waypoints: 6}

A scenario with this section drives the generated course: its world, its start pose and its
route replace the scenario's (which must then give none of the three; the rest of `mission`,
the `navigator` and the sensors are the scenario's own). Without a `duration` the scenario gets
the course's (Course.duration_s: base + per metre of the shortest path).

    run_sweep(scenario, out, seeds=range(50), variant="husky_sim.courses:course_variant")

runs one course per seed (the difficulty and the rest of the section from the scenario's
`course:`, medium when it has none).
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any

from husky_sim.config import from_mapping
from husky_sim.courses.config import CourseConfig
from husky_sim.errors import InputError

if TYPE_CHECKING:
    from husky_sim.courses.generator import Course
    from husky_sim.scenario import ScenarioConfig

_REPLACED = ("world", "start")  # what a course sets and a course scenario must not give


def expand_course_section(mapping: dict[str, Any], source: str = "") -> dict[str, Any]:
    """`mapping` (a scenario's, parsed YAML) with its `course:` section turned into the world,
    start, mission route and, unless given, duration of the generated course."""
    from husky_sim.courses.generator import generate_course
    from husky_sim.planning.routes import RouteConfig

    prefix = f"{source}: " if source else ""
    for key in _REPLACED:
        if key in mapping:
            raise InputError(
                f"{prefix}{key}: a scenario with a course: section gets its {key} from the "
                "course; remove one of the two"
            )
    mission = mapping.get("mission")
    if mission is not None and not isinstance(mission, dict):
        raise InputError(f"{prefix}mission: expected a mapping, got {mission!r}")
    if mission and "route" in mission:
        raise InputError(
            f"{prefix}mission.route: a scenario with a course: section drives the course's "
            "route; remove one of the two"
        )
    section = mapping["course"]
    if not isinstance(section, CourseConfig):
        section = from_mapping(CourseConfig, section, where="course", source=source)
    course = generate_course(section)
    expanded = dict(mapping)
    expanded["course"] = section
    expanded["world"] = course.world
    expanded["start"] = course.start
    expanded["mission"] = {**(mission or {}), "route": RouteConfig(waypoints_xy=course.waypoints)}
    if "duration" not in mapping:
        expanded["duration"] = course.duration_s
        expanded["duration_from_course"] = True
    return expanded


def with_course(config: ScenarioConfig, course: Course) -> ScenarioConfig:
    """`config` driving `course`: its world, start and route (the rest of the mission kept), and
    its duration when the scenario's came from its course or it had none."""
    from husky_sim.navigation.mission_config import MissionConfig
    from husky_sim.planning.routes import RouteConfig

    mission = replace(
        config.mission or MissionConfig(), route=RouteConfig(waypoints_xy=course.waypoints)
    )
    timed = config.duration_from_course or config.course is None
    return replace(
        config,
        world=course.world,
        start=course.start,
        mission=mission,
        course=course.config,
        duration=course.duration_s if timed else config.duration,
        duration_from_course=timed,
    )


def course_variant(config: ScenarioConfig, seed: int) -> ScenarioConfig:
    """The sweep variant: `config` with the course of `seed` (the rest of its course section,
    or the defaults: medium, 6 waypoints)."""
    section = replace(config.course or CourseConfig(), seed=seed)
    from husky_sim.courses.generator import generate_course

    return with_course(config, generate_course(section))
