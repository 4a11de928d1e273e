"""A course as files: world.yaml, scenario.yaml, course.json and course.png in one folder.

world.yaml is a normal world file (`husky-sim drive --world DIR/world.yaml`), written so that it
reads back equal to the generated WorldConfig (yaws in degrees to 0.01, as generated);
scenario.yaml a navigator scenario over it (`husky-sim run DIR/scenario.yaml`); course.json
what the course is (its config, features and each leg's shortest ground-truth path, for a
benchmark's path-length ratios); course.png a top-down map. Every file is written atomically.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from husky_sim.courses.generator import Course
from husky_sim.recording.outputs import atomic_write_text
from husky_sim.sim.world_config import ObstacleConfig, WorldConfig

# The navigator of the published obstacle scenario (worlds/scenarios/obstacle_navigation.yaml).
DEFAULT_NAVIGATOR: Mapping[str, Any] = {
    "mode": "stop_and_plan",
    "classifier": "cnn",
    "path_spacing_m": 2.0,
    "path_precision_m": 0.5,
}
DEFAULT_MISSION: Mapping[str, Any] = {"precision": 0.5, "stuck_time_s": 40}


@dataclass(frozen=True)
class CourseFiles:
    """The four files of a written course."""

    world: Path
    scenario: Path
    record: Path
    figure: Path


def command_line(course: Course) -> str:
    """The `husky-sim course` command that writes this course."""
    config = course.config
    return (
        f"husky-sim course --seed {config.seed} --difficulty {config.difficulty} "
        f"--waypoints {config.waypoints}"
    )


def _degrees(yaw: float) -> float:
    return round(math.degrees(yaw), 2) + 0.0


def _obstacle_mapping(item: ObstacleConfig) -> dict[str, Any]:
    return {
        "type": item.type,
        "pos": list(item.pos),
        "yaw": _degrees(item.yaw),
        "size": list(item.extents),
    }


def world_mapping(world: WorldConfig) -> dict[str, Any]:
    """The world as its YAML holds it (degrees where the YAML takes degrees)."""
    terrain = dataclasses.asdict(world.terrain)
    if not terrain["file"]:
        del terrain["file"]
    return {
        "name": world.name,
        "size": list(world.size),
        "seed": world.seed,
        "reference": dataclasses.asdict(world.reference),
        "terrain": terrain,
        "obstacles": [_obstacle_mapping(item) for item in world.obstacles],
    }


def scenario_mapping(
    course: Course,
    world_file: str = "world.yaml",
    navigator: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """A navigator scenario driving the course in the world file `world_file` (relative to the
    scenario); `navigator`: its navigator section (default DEFAULT_NAVIGATOR)."""
    start = course.start
    return {
        "name": course.name,
        "seed": course.config.seed,
        "duration": course.duration_s,
        "world": world_file,
        "start": {"x": start.x, "y": start.y, "yaw": _degrees(start.yaw)},
        "mission": {
            "route": {"waypoints_xy": [list(point) for point in course.waypoints]},
            **DEFAULT_MISSION,
        },
        "navigator": dict(DEFAULT_NAVIGATOR if navigator is None else navigator),
    }


def course_record(course: Course) -> dict[str, Any]:
    """What course.json holds: the config, the route, the features (with the indices of their
    obstacles in the world's list) and each leg's straight and shortest length (m)."""
    features, first = [], 0
    for feature in course.features:
        count = len(feature.obstacles)
        features.append(
            {
                "kind": feature.kind,
                "leg": feature.leg,
                "centre": list(feature.centre),
                "description": feature.description,
                "details": dict(feature.details),
                "obstacles": list(range(first, first + count)),
            }
        )
        first += count
    return {
        "name": course.name,
        "command": command_line(course),
        "config": dataclasses.asdict(course.config),
        "attempt": course.attempt,
        "rejected": list(course.rejected),
        "terrain": dataclasses.asdict(course.world.terrain),
        "start": {"x": course.start.x, "y": course.start.y, "yaw_deg": _degrees(course.start.yaw)},
        "waypoints": [list(point) for point in course.waypoints],
        "legs": [
            {
                "index": leg.index,
                "from": list(leg.start),
                "to": list(leg.goal),
                "straight_m": leg.straight_m,
                "shortest_m": leg.shortest_m,
            }
            for leg in course.legs
        ],
        "shortest_length_m": round(course.shortest_length_m, 4),
        "straight_length_m": round(sum(leg.straight_m for leg in course.legs), 4),
        "duration_s": course.duration_s,
        "obstacles": len(course.world.obstacles),
        "features": features,
    }


def _yaml(mapping: Mapping[str, Any], comment: str) -> str:
    """YAML text after a comment line: sections as blocks, a list of lists or mappings one
    item a line, everything else in flow style."""
    return "\n".join([f"# {comment}", *_block(mapping, "")]) + "\n"


def _block(mapping: Mapping[str, Any], indent: str) -> list[str]:
    lines = []
    for key, value in mapping.items():
        if isinstance(value, list) and value and isinstance(value[0], (list, dict)):
            lines.append(f"{indent}{key}:")
            lines += [f"{indent}  - {_flow(item)}" for item in value]
        elif isinstance(value, dict) and any(isinstance(v, (list, dict)) for v in value.values()):
            lines.append(f"{indent}{key}:")
            lines += _block(value, indent + "  ")
        else:
            lines.append(f"{indent}{key}: {_flow(value)}")
    return lines


def _flow(value: Any) -> str:
    text = yaml.safe_dump(value, default_flow_style=True, sort_keys=False, width=10**6)
    return text.strip().removesuffix("...").strip()


_NUMBERS = re.compile(r"\[\n\s+([^\[\]{}]*?)\n\s*\]")


def _json(record: Mapping[str, Any]) -> str:
    """Indented JSON with each list of plain values on one line."""
    text = json.dumps(record, indent=2)
    return (
        _NUMBERS.sub(
            lambda match: (
                "[" + " ".join(line.strip() for line in match.group(1).splitlines()) + "]"
            ),
            text,
        )
        + "\n"
    )


def write_course(
    course: Course, out_dir: str | Path, navigator: Mapping[str, Any] | None = None
) -> CourseFiles:
    """Write the course's four files into `out_dir` (created); returns their paths."""
    from husky_sim.courses.figure import course_figure

    out_dir = Path(out_dir)
    files = CourseFiles(
        world=out_dir / "world.yaml",
        scenario=out_dir / "scenario.yaml",
        record=out_dir / "course.json",
        figure=out_dir / "course.png",
    )
    summary = (
        f"{len(course.waypoints)} waypoints, {course.shortest_length_m:.1f} m shortest path, "
        f"{len(course.features)} features ({command_line(course)})."
    )
    atomic_write_text(
        files.world,
        _yaml(world_mapping(course.world), f"Procedural course {course.name}: {summary}"),
    )
    atomic_write_text(
        files.scenario,
        _yaml(
            scenario_mapping(course, files.world.name, navigator),
            f"Navigating the procedural course {course.name}: {summary}",
        ),
    )
    atomic_write_text(files.record, _json(course_record(course)))
    course_figure(course, files.figure)
    return files
