"""Built-in worlds and scenarios: found by name or path, from a checkout or a wheel."""

from pathlib import Path

import pytest

from husky_sim.errors import InputError
from husky_sim.resources import (
    assets_dir,
    builtin_scenarios,
    builtin_worlds,
    resolve_scenario,
    resolve_world,
    worlds_dir,
)

WORLDS = Path(__file__).resolve().parents[1] / "worlds"


def test_builtins_are_the_shipped_files():
    assert (worlds_dir() / "obstacle_course.yaml").is_file()
    assert (assets_dir() / "husky").is_dir()
    worlds = builtin_worlds()
    assert {"obstacle_course", "open_field", "rough_terrain", "campus"} <= set(worlds)
    assert worlds["campus"].name == "campus.yaml"  # a world folder with its own files
    assert list(worlds) == sorted(worlds)
    scenarios = builtin_scenarios()
    assert {"obstacle_navigation", "open_field", "five_waypoints"} <= set(scenarios)
    assert all(path.is_file() for path in (*worlds.values(), *scenarios.values()))


def test_a_name_resolves_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert resolve_world("rough_terrain").samefile(WORLDS / "rough_terrain.yaml")
    assert resolve_world("rough_terrain.yaml").samefile(WORLDS / "rough_terrain.yaml")
    scenario = resolve_scenario("obstacle_navigation")
    assert scenario.samefile(WORLDS / "scenarios" / "obstacle_navigation.yaml")


def test_a_file_in_the_current_folder_wins_over_a_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    own = tmp_path / "open_field.yaml"
    own.write_text("name: mine\n")
    assert resolve_world("open_field.yaml") == Path("open_field.yaml")
    assert resolve_world(str(own)) == own
    assert resolve_world("open_field").samefile(WORLDS / "open_field.yaml")  # no suffix: a name


@pytest.mark.parametrize(
    ("resolve", "field"), [(resolve_world, "--world"), (resolve_scenario, "scenario")]
)
def test_an_unknown_name_names_the_field_the_value_and_the_builtins(tmp_path, resolve, field):
    with pytest.raises(InputError) as error:
        resolve(str(tmp_path / "nowhere.yaml"), field)
    message = str(error.value)
    assert message.startswith(f"{field}: ") and "nowhere.yaml" in message
    assert "built-in" in message and "\n" not in message
    with pytest.raises(InputError, match="no_such_name"):
        resolve("no_such_name", field)


def test_a_folder_is_not_a_world(tmp_path):
    with pytest.raises(InputError, match="folder"):
        resolve_world(str(tmp_path), "--world")
