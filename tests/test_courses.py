"""Procedural navigation courses (husky_sim.courses): deterministic per seed, solvable on the
ground-truth occupancy, features of every kind placed on the legs within their bands, written
as files the simulator loads, usable from scenario YAML and as a sweep variant."""

import json
import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from husky_sim.cli import main
from husky_sim.cli.course import DEFAULT_DIFFICULTY, DEFAULT_WAYPOINTS
from husky_sim.courses import (
    DIFFICULTIES,
    FEATURE_KINDS,
    CourseConfig,
    course_variant,
    generate_course,
)
from husky_sim.courses.features import GOAL_DISTANCE_M, HIDDEN_DISTANCE_M, ROBOT_WIDTH_M
from husky_sim.courses.generator import draw_layout
from husky_sim.courses.geometry import footprint, footprint_distance, point_distance
from husky_sim.errors import InputError
from husky_sim.scenario import load_scenario, scenario_from_mapping
from husky_sim.sim.occupancy import ROBOT_RADIUS, world_occupancy
from husky_sim.sim.world_config import load_world

# Small courses keep the suite fast (the layouts fixture draws courses of the defaults).
SMALL = {"waypoints": 4}
CASES = [("easy", 0), ("medium", 0), ("medium", 1), ("hard", 0)]


@pytest.fixture(scope="module")
def courses():
    return {(d, s): generate_course(CourseConfig(seed=s, difficulty=d, **SMALL)) for d, s in CASES}


def _leg_axis(leg):
    direction = np.subtract(leg.goal, leg.start)
    return direction / np.hypot(*direction)


def test_the_same_config_gives_the_same_course_and_another_seed_another(courses):
    again = generate_course(CourseConfig(seed=0, difficulty="medium", **SMALL))
    first = courses[("medium", 0)]
    assert again.world == first.world  # exact equality, every float
    assert again == first
    other = courses[("medium", 1)]
    assert other.world.obstacles != courses[("medium", 0)].world.obstacles
    assert other.waypoints != courses[("medium", 0)].waypoints
    assert other.world.seed != courses[("medium", 0)].world.seed  # the terrain too


def test_every_course_is_solvable_on_its_ground_truth(courses):
    for course in courses.values():
        assert len(course.legs) == course.config.waypoints == len(course.waypoints)
        for leg in course.legs:
            assert course.occupancy.reachable(leg.start, leg.goal, ROBOT_RADIUS, within=0.5)
            # The shortest path is at least the straight line less the 0.5 m reach radius.
            assert leg.straight_m - 0.5 - 0.2 <= leg.shortest_m < 3.0 * leg.straight_m
        assert course.duration_s == math.ceil(60.0 + 12.0 * course.shortest_length_m)
    # The kept occupancy is the world's own (rebuilt independently here).
    course = courses[("easy", 0)]
    rebuilt = world_occupancy(course.world, resolution=course.config.resolution)
    assert np.array_equal(rebuilt.occupied, course.occupancy.occupied)


@pytest.mark.slow
@pytest.mark.parametrize("difficulty", DIFFICULTIES)
def test_ten_seeds_of_every_difficulty_are_solvable(difficulty):
    for seed in range(10):
        course = generate_course(CourseConfig(seed=seed, difficulty=difficulty))
        for leg in course.legs:
            assert course.occupancy.reachable(leg.start, leg.goal, ROBOT_RADIUS, within=0.5)
            assert math.isfinite(leg.shortest_m)


def test_waypoints_and_start_are_inside_the_world_and_clear_of_footprints(courses):
    for course in courses.values():
        shapes = [footprint(item) for item in course.world.obstacles]
        start = (course.start.x, course.start.y)
        assert min(point_distance(shape, start) for shape in shapes) >= 2.0
        assert course.occupancy.clearance(np.array([start]))[0] >= 2.0 - 0.1
        for x, y in course.waypoints:
            assert course.world.contains(x, y, margin=3.0)
            assert min(point_distance(shape, (x, y)) for shape in shapes) >= 0.6
            assert not course.occupancy.occupied_at(x, y)
        first = np.subtract(course.waypoints[0], start)
        assert (
            abs(math.remainder(course.start.yaw - math.atan2(first[1], first[0]), math.tau)) < 1e-3
        )
        for item in course.world.obstacles:
            if item.type == "tree":  # crowns start at 0.35 x height: above the robot
                assert item.extents[2] >= 4.0


def test_features_do_not_overlap_and_sit_on_their_legs(courses):
    for course in courses.values():
        features = course.features
        for index, feature in enumerate(features):
            assert 0 <= feature.leg < len(course.legs) and feature.description
            for other in features[index + 1 :]:
                gap = min(
                    footprint_distance(footprint(a), footprint(b))
                    for a in feature.obstacles
                    for b in other.obstacles
                )
                assert gap >= 1.5 - 1e-6, (feature.kind, other.kind)
        placed = [item for feature in features for item in feature.obstacles]
        assert tuple(placed) == course.world.obstacles[: len(placed)]


@pytest.fixture(scope="module")
def layouts():
    """First attempts (route, world, features; unchecked, no occupancy) of seeds 0-7."""
    return {
        d: [draw_layout(CourseConfig(seed=s, difficulty=d), 0) for s in range(8)]
        for d in DIFFICULTIES
    }


def test_medium_courses_hold_every_feature_kind_and_hard_ones_more_features(layouts):
    kinds = {d: {f.kind for _, _, features in layouts[d] for f in features} for d in DIFFICULTIES}
    assert kinds["medium"] == set(FEATURE_KINDS)
    assert kinds["easy"] <= {"rock", "box", "wall", "tree_row"} and len(kinds["easy"]) == 4
    count = {d: np.mean([len(features) for _, _, features in layouts[d]]) for d in DIFFICULTIES}
    assert count["easy"] < count["medium"] < count["hard"]
    amplitude = {
        d: max(
            w.terrain.amplitude if w.terrain.type == "fractal" else 0.0 for _, w, _ in layouts[d]
        )
        for d in DIFFICULTIES
    }
    assert amplitude["easy"] == 0.0 and 0.1 <= amplitude["medium"] <= 0.3 < amplitude["hard"]
    assert all(w.terrain.type == "flat" for _, w, _ in layouts["easy"])


def _features(layouts, kind, difficulty="medium"):
    for route, _, features in layouts[difficulty]:
        for feature in features:
            if feature.kind == kind:
                yield route, feature


def test_a_goal_by_an_obstacle_is_0_6_to_1_m_from_its_surface(layouts):
    found = list(_features(layouts, "goal_by_obstacle"))
    assert len(found) >= 3
    for route, feature in found:
        (item,) = feature.obstacles
        waypoint = route.waypoints[feature.leg]
        distance = point_distance(footprint(item), waypoint)
        assert GOAL_DISTANCE_M[0] <= distance <= GOAL_DISTANCE_M[1]
        assert dict(feature.details)["goal_distance_m"] == pytest.approx(distance, abs=1e-4)


def test_a_narrow_gap_is_0_8_to_1_2_m_wider_than_the_robot(layouts):
    for difficulty, band in (("medium", (0.8, 1.2)), ("hard", (0.8, 0.95))):
        found = list(_features(layouts, "narrow_gap", difficulty))
        assert len(found) >= 3
        for _, feature in found:
            first, second = feature.obstacles
            axis = np.array([math.cos(first.yaw), math.sin(first.yaw)])
            along = abs(float(np.subtract(second.pos, first.pos) @ axis))
            gap = along - first.extents[0] / 2 - second.extents[0] / 2
            assert ROBOT_WIDTH_M + band[0] <= gap <= ROBOT_WIDTH_M + band[1]
            assert first.extents[0] <= 3.0 and second.extents[0] <= 3.0  # going round is possible


def test_the_occupancy_sees_the_narrow_gap_open(courses):
    gaps = [(c, f) for c in courses.values() for f in c.features if f.kind == "narrow_gap"]
    assert gaps
    for course, feature in gaps:
        first, second = feature.obstacles
        axis = np.array([math.cos(first.yaw), math.sin(first.yaw)])
        if np.subtract(second.pos, first.pos) @ axis < 0:
            first, second = second, first
        ends = (first.pos + axis * first.extents[0] / 2, second.pos - axis * second.extents[0] / 2)
        middle = np.mean(ends, axis=0)  # between the pieces' inner ends
        width = dict(feature.details)["gap_width_m"]
        clearance = course.occupancy.clearance(middle[None, :])[0]
        assert width / 2 - 0.15 <= clearance <= width / 2 + 0.1
        assert clearance > ROBOT_RADIUS


def test_hiding_walls_u_traps_and_tree_rows_are_built_as_described(layouts):
    for route, feature in _features(layouts, "hiding_wall"):
        (wall,) = feature.obstacles
        waypoint = route.waypoints[feature.leg]
        assert (
            HIDDEN_DISTANCE_M[0]
            <= point_distance(footprint(wall), waypoint)
            <= HIDDEN_DISTANCE_M[1]
        )
        start = route.points[feature.leg]
        line = np.linspace(start, waypoint, 400)
        assert min(point_distance(footprint(wall), p) for p in line) == 0.0  # in the line of sight
    for route, feature in _features(layouts, "u_trap"):
        base, *sides = feature.obstacles
        start = route.points[feature.leg]
        # Open toward the robot: the base is farther from the leg's start than the sides' middles.
        assert all(math.dist(start, base.pos) > math.dist(start, side.pos) for side in sides)
    for _, feature in _features(layouts, "tree_row"):
        trunks = feature.obstacles
        assert len(trunks) >= 4
        for a, b in zip(trunks[:-1], trunks[1:], strict=True):
            assert math.dist(a.pos, b.pos) - a.extents[0] / 2 - b.extents[0] / 2 >= 1.6 - 1e-3


def test_bad_configs_are_input_errors_naming_the_field():
    for bad, field in (
        (dict(seed=-1), "seed"),
        (dict(difficulty="extreme"), "difficulty"),
        (dict(waypoints=0), "waypoints"),
        (dict(leg_length_m=(10.0, 8.0)), "leg_length_m"),
    ):
        with pytest.raises(InputError, match=f"^{field}: "):
            CourseConfig(**bad)
    with pytest.raises(InputError, match="^waypoints: cannot fit 60 legs"):
        generate_course(CourseConfig(size=(20.0, 20.0), leg_length_m=(8.0, 10.0), waypoints=60))


def test_cli_writes_the_four_files_the_simulator_loads(tmp_path, capsys):
    out = tmp_path / "course"
    assert (
        main(
            ["course", "--seed", "4", "--difficulty", "easy", "--waypoints", "3", "--out", str(out)]
        )
        == 0
    )
    assert sorted(p.name for p in out.iterdir()) == [
        "course.json",
        "course.png",
        "scenario.yaml",
        "world.yaml",
    ]
    assert "course_easy_4" in capsys.readouterr().out
    course = generate_course(CourseConfig(seed=4, difficulty="easy", waypoints=3))
    assert replace(load_world(out / "world.yaml"), base_dir="") == course.world
    scenario = load_scenario(out / "scenario.yaml")
    assert scenario.world.obstacles == course.world.obstacles
    assert scenario.mission.route.waypoints_xy == course.waypoints
    assert (scenario.start.x, scenario.start.y) == (course.start.x, course.start.y)
    assert scenario.start.yaw == pytest.approx(course.start.yaw, abs=1e-9)
    assert scenario.navigator is not None and scenario.duration == course.duration_s
    record = json.loads((out / "course.json").read_text())
    assert [leg["shortest_m"] for leg in record["legs"]] == [leg.shortest_m for leg in course.legs]
    assert len(record["features"]) == len(course.features) and record["config"]["seed"] == 4
    assert {"kind", "leg", "centre", "description"} <= set(record["features"][0])
    assert (out / "course.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("arguments", "named"),
    [
        (["--seed", "-1"], "--seed"),
        (["--difficulty", "extreme"], "--difficulty"),
        (["--waypoints", "0"], "--waypoints"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line_naming_the_option(tmp_path, capsys, arguments, named):
    out = tmp_path / "course"
    assert main(["course", *arguments, "--out", str(out)]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and error.startswith(f"husky-sim course: error: {named}: ")
    assert arguments[1] in error and not out.exists()


def test_the_cli_defaults_are_the_configs_and_the_parser_imports_no_generator():
    assert (DEFAULT_DIFFICULTY, DEFAULT_WAYPOINTS) == (
        CourseConfig().difficulty,
        CourseConfig().waypoints,
    )
    code = (
        "import sys; from husky_sim.cli import build_parser; build_parser(); "
        "print(sorted(m for m in sys.modules if m.startswith('husky_sim.courses')))"
    )
    loaded = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert loaded.stdout.strip() == "[]"


SCENARIO = {
    "name": "course_test",
    "course": {"seed": 5, "difficulty": "easy", "waypoints": 2},
    "mission": {"precision": 0.5, "stuck_time_s": 40},
    "navigator": {"mode": "continuous"},
}


def test_a_course_section_generates_world_start_route_and_duration():
    scenario = scenario_from_mapping(SCENARIO)
    course = generate_course(CourseConfig(seed=5, difficulty="easy", waypoints=2))
    assert scenario.world == course.world and scenario.start == course.start
    assert scenario.mission.route.waypoints_xy == course.waypoints
    assert scenario.mission.stuck_time_s == 40 and scenario.navigator.mode == "continuous"
    assert scenario.duration == course.duration_s and scenario.duration_from_course
    timed = scenario_from_mapping({**SCENARIO, "duration": 20})
    assert timed.duration == 20 and not timed.duration_from_course
    with pytest.raises(
        InputError, match=r"^course\.difficulty: expected one of easy, medium, hard"
    ):
        scenario_from_mapping({**SCENARIO, "course": {"difficulty": "extreme"}})


@pytest.mark.parametrize(
    ("extra", "named"),
    [
        ({"world": "../obstacle_course.yaml"}, "world"),
        ({"start": {"x": 0, "y": 0}}, "start"),
        ({"mission": {"route": {"waypoints_xy": [[1, 2]]}}}, "mission.route"),
    ],
)
def test_a_course_section_with_its_own_world_start_or_route_is_an_input_error(extra, named):
    with pytest.raises(InputError, match=f"^s.yaml: {named}: a scenario with a course"):
        scenario_from_mapping({**SCENARIO, **extra}, source="s.yaml")


def test_the_shipped_course_scenario_loads():
    from husky_sim.api import load_scenario_input

    scenario = load_scenario_input(
        "course_navigation", {"course.difficulty": "easy", "course.waypoints": 2}
    )
    assert scenario.course.seed == 3 and scenario.navigator.mode == "stop_and_plan"
    assert len(scenario.mission.route.waypoints_xy) == 2


def test_the_sweep_variant_gives_one_course_per_seed():
    base = scenario_from_mapping(SCENARIO)
    first, second = course_variant(base, 1), course_variant(base, 2)
    assert first.world != second.world and first.start != second.start
    assert first.course.seed == 1 and first.course.difficulty == "easy"
    assert first.duration == generate_course(first.course).duration_s
    assert first.navigator == base.navigator and first.mission.stuck_time_s == 40
    fixed = course_variant(replace(base, duration=20.0, duration_from_course=False), 1)
    assert fixed.duration == 20.0 and fixed.world == first.world


@pytest.mark.slow
def test_a_generated_course_runs(tmp_path):
    out = tmp_path / "course"
    assert (
        main(
            ["course", "--seed", "1", "--difficulty", "easy", "--waypoints", "2", "--out", str(out)]
        )
        == 0
    )
    run = tmp_path / "run"
    code = main(
        ["run", str(out / "scenario.yaml"), "--set", "duration=3", "--no-record", "--out", str(run)]
    )
    assert code in (0, 1)  # a 3 s run of a longer mission times out: it ran
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["scenario"] == "course_easy_1" and metrics["sim_time_s"] == pytest.approx(
        3.0, abs=0.1
    )


def test_an_unsolvable_attempt_is_redrawn_from_the_next_stream(monkeypatch):
    from husky_sim.courses import generator
    from husky_sim.sim.world_config import ObstacleConfig

    config = CourseConfig(seed=7, difficulty="easy", waypoints=2)
    drawn = generator.draw_layout

    def walled_in_first(config, attempt):
        route, world, features = drawn(config, attempt)
        if attempt == 0:  # a closed box of walls round waypoint 2
            x, y = route.waypoints[1]
            walls = tuple(
                ObstacleConfig(type="wall", pos=(x + dx, y + dy), yaw=yaw, size=(3.0, 0.3, 2.0))
                for dx, dy, yaw in (
                    (1.2, 0, math.pi / 2),
                    (-1.2, 0, math.pi / 2),
                    (0, 1.2, 0),
                    (0, -1.2, 0),
                )
            )
            world = replace(world, obstacles=world.obstacles + walls)
        return route, world, features

    monkeypatch.setattr(generator, "draw_layout", walled_in_first)
    course = generator.generate_course(config)
    assert course.attempt == 1
    assert course.rejected == ("attempt 0: leg 1 (to waypoint 2) has no free path",)
    assert course.world == drawn(config, 1)[1]
    monkeypatch.setattr(
        generator, "draw_layout", lambda config, attempt: walled_in_first(config, 0)
    )
    with pytest.raises(InputError, match=r"^max_attempts: no solvable easy course for seed 7 in 2"):
        generator.generate_course(replace(config, max_attempts=2))


def test_every_course_is_fenced_in(courses) -> None:
    """The terrain ends at the world's edge (a robot going round a feature there fell off it):
    four 1 m walls stand on the edge, their outer faces on it, occupied on the ground truth."""
    for course in courses.values():
        half_x, half_y = (0.5 * value for value in course.world.size)
        fence = course.world.obstacles[-4:]
        assert [item.type for item in fence] == ["wall"] * 4
        assert all(item.extents[2] == pytest.approx(1.0) for item in fence)
        occupancy = course.occupancy
        edge = [(0.0, half_y - 0.1), (0.0, 0.1 - half_y), (half_x - 0.1, 3.0), (0.1 - half_x, -3)]
        assert all(occupancy.occupied_at(x, y) for x, y in edge)
        outer = [footprint(item).vertices for item in fence]
        assert max(float(np.abs(v[:, 0]).max()) for v in outer) == pytest.approx(half_x, abs=1e-3)
        assert max(float(np.abs(v[:, 1]).max()) for v in outer) == pytest.approx(half_y, abs=1e-3)
