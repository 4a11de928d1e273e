"""Empty and non-mapping scenario / world files are input errors (exit 2), and a refused run
leaves the outputs already in --out as they were."""

import pytest

from husky_sim.cli import main
from husky_sim.config import load_yaml
from husky_sim.errors import InputError
from husky_sim.scenario import load_scenario
from husky_sim.sim.world_config import load_world


@pytest.mark.parametrize("text", ["", "\n\n# only a comment\n", "{}\n", "---\n"])
def test_an_empty_file_is_an_input_error(tmp_path, text):
    path = tmp_path / "empty.yaml"
    path.write_text(text)
    with pytest.raises(InputError, match=r"empty\.yaml: empty file"):
        load_yaml(path)
    with pytest.raises(InputError, match="empty file"):
        load_scenario(path)
    with pytest.raises(InputError, match="empty file"):
        load_world(path)


@pytest.mark.parametrize(
    ("text", "shown"), [("- 1\n- 2\n", r"\[1, 2\]"), ("just words\n", "just words")]
)
def test_a_non_mapping_file_is_an_input_error(tmp_path, text, shown):
    path = tmp_path / "odd.yaml"
    path.write_text(text)
    with pytest.raises(InputError, match=f"expected a mapping at the top level.*{shown}"):
        load_scenario(path)


def test_an_empty_scenario_exits_2_and_keeps_the_outputs_already_written(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    earlier = {"metrics.json": '{"success": true}\n', "trajectory.csv": "t,x,y\n0,0,0\n"}
    for name, text in earlier.items():
        (out / name).write_text(text)
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text("")
    assert main(["run", str(scenario), "--out", str(out)]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "empty file" in error and "scenario.yaml" in error
    assert {path.name: path.read_text() for path in out.iterdir()} == earlier


def test_a_scenario_naming_an_empty_world_file_exits_2(tmp_path, capsys):
    (tmp_path / "world.yaml").write_text("# nothing yet\n")
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text("name: s\nworld: world.yaml\nduration: 1\n")
    assert main(["run", str(scenario), "--out", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err
    assert "world.yaml: empty file" in error
    assert not (tmp_path / "out").exists()
