"""Config loading: field-precise one-line errors for bad YAML."""

from pathlib import Path

import pytest

from husky_sim.errors import InputError
from husky_sim.scenario import load_scenario
from husky_sim.sim.world_config import load_world


def write(tmp_path: Path, text: str, name: str = "scenario.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "world: {obstacles: [{type: box, pos: [1, 1]}, {type: box, pos: [2, 2]}, "
            "{type: box, pos: [3, 3]}, {type: box, pos: [4, 4], size: [1, -2, 0.5]}]}",
            "scenario.yaml: world.obstacles[3].size: expected 3 positive numbers, got [1, -2, 0.5]",
        ),
        ("speed: 3", "scenario.yaml: speed: unknown key"),
        ("duration: .nan", "scenario.yaml: duration: expected a positive number, got nan"),
        (
            "simulation: {control_period: -0.1}",
            "simulation.control_period: expected a positive number",
        ),
        (
            "world: {reference: {latitude: 95}}",
            "world.reference.latitude: expected a number in [-80",
        ),
        (
            "world: {obstacles: [{type: spaceship, pos: [0, 0]}]}",
            "world.obstacles[0].type: expected one of",
        ),
        (
            "simulation: {timestep: 0.002, control_period: 0.105}",
            "control_period: expected a whole multiple of the physics timestep 0.002 s, got 0.105",
        ),
        (
            "world: {size: [20, 20], obstacles: [{type: car, pos: [50, 0]}]}",
            "world.obstacles[0].pos: expected a point inside the world",
        ),
        ("start: {x: 100}", "start: expected a pose inside the world"),
        ("seed: true", "seed: expected a non-negative integer, got True"),
        ("commands: [[0, 0.5, 0], [-1, 0, 0]]", "commands[1].t: expected a time >= 0"),
        ("world: missing.yaml", "world: file not found: missing.yaml"),
    ],
)
def test_bad_scenarios_name_the_field_and_value(tmp_path, text, message):
    with pytest.raises(InputError) as error:
        load_scenario(write(tmp_path, text))
    assert message in str(error.value)
    assert "\n" not in str(error.value)


def test_malformed_yaml_reports_the_line(tmp_path):
    with pytest.raises(InputError, match=r"malformed YAML \(line \d+, column \d+\)"):
        load_scenario(write(tmp_path, "name: x\nworld: {size: [1, 2\n"))


def test_world_file_errors_name_the_world_file(tmp_path):
    write(tmp_path, "terrain: {type: fractal, amplitude: -1}", "w.yaml")
    with pytest.raises(InputError, match=r"w.yaml: terrain.amplitude: expected a non-negative"):
        load_scenario(write(tmp_path, "world: w.yaml"))


def test_degrees_are_converted_and_defaults_filled(tmp_path):
    scenario = load_scenario(write(tmp_path, "start: {x: 1, y: 2, yaw: 90}\nseed: 4"))
    assert scenario.start.yaw == pytest.approx(1.5707963)
    assert scenario.seed == 4
    assert scenario.simulation.timestep == 0.002
    assert scenario.world.reference.latitude == pytest.approx(38.274883)


def test_shipped_worlds_load():
    worlds = Path(__file__).resolve().parents[1] / "worlds"
    for name in ("open_field", "rough_terrain", "obstacle_course"):
        assert load_world(worlds / f"{name}.yaml").name == name
