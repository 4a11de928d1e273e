"""husky-sim as a wheel: it carries its robot, worlds, scenarios and CNN, and runs from anywhere.

The wheel test builds the wheel from this checkout, installs it (without dependencies) into a
fresh virtual environment whose only other packages are this environment's installed ones, and
runs the CLI from a folder outside the checkout.
"""

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")  # Python 3.11+
ROOT = Path(__file__).resolve().parents[1]


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_every_subpackage_and_data_folder_is_in_the_wheel_list():
    listed = set(_pyproject()["tool"]["setuptools"]["packages"])
    code = {
        ".".join(path.parent.relative_to(ROOT).parts)
        for path in (ROOT / "husky_sim").rglob("__init__.py")
    }
    data = {
        "husky_sim._data." + ".".join(folder.relative_to(ROOT).parts)
        for top in ("assets", "worlds")
        for folder in [ROOT / top, *(ROOT / top).rglob("*")]
        if folder.is_dir() and "__pycache__" not in folder.parts
    }
    assert listed == code | data


def test_metadata_has_an_spdx_licence_and_no_wheel_build_requirement():
    project = _pyproject()
    assert project["project"]["license"] == "MIT"
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")
    assert not any(req.startswith("wheel") for req in project["build-system"]["requires"])


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    # Built from a copy: an in-tree build would leave build/ and an egg-info in the checkout,
    # whose stale entry points a later pytest session would load as a second husky-sim.
    source = out / "source"
    shutil.copytree(
        ROOT,
        source,
        ignore=shutil.ignore_patterns(
            ".git", ".venv", "runs", "build", "data", "*.egg-info", "__pycache__", ".*_cache"
        ),
    )
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q"]
        + ["-w", str(out), str(source)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    (built,) = out.glob("husky_sim-*.whl")
    return built


def test_the_wheel_carries_the_package_data(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for file in (
        "husky_sim/_data/assets/husky/husky.xml",
        "husky_sim/_data/assets/husky/scene.xml",
        "husky_sim/_data/assets/models/traversability.pt",
        "husky_sim/_data/worlds/obstacle_course.yaml",
        "husky_sim/_data/worlds/campus/campus.osm",
        "husky_sim/_data/worlds/routes/campus_loop.csv",
        "husky_sim/_data/worlds/scenarios/obstacle_navigation.yaml",
    ):
        assert file in names
    assert not any(name.startswith(("tests/", "worlds/", "assets/")) for name in names)


@pytest.mark.slow
def test_the_installed_wheel_runs_from_outside_the_checkout(wheel, tmp_path):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    site = Path(
        subprocess.run(
            [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            check=True,
            capture_output=True,
            text=True,
        ).stdout.strip()
    )
    # The dependencies come from this environment (its .pth files, the editable husky-sim's
    # among them, are not processed from there), husky-sim itself only from the wheel.
    (site / "dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    # Without PYTHONPATH, and past any husky-sim pip finds elsewhere (a checkout's egg-info):
    # the wheel's own files must land in the new environment.
    env = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    install = subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "-q"]
        + ["--no-deps", "--no-index", "--ignore-installed", str(wheel)],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert install.returncode == 0, install.stderr
    work = tmp_path / "elsewhere"
    work.mkdir()
    env["MUJOCO_GL"] = env.get("MUJOCO_GL", "egl")
    cli = str(venv / "bin" / "husky-sim")

    def husky_sim(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [cli, *args], cwd=work, env=env, capture_output=True, text=True, timeout=600
        )

    where = subprocess.run(
        [str(python), "-c", "import husky_sim.resources as r; print(r.worlds_dir())"],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
    )
    assert where.returncode == 0, where.stderr
    assert Path(where.stdout.strip()).is_relative_to(venv)

    run = husky_sim("run", "open_field", "--duration", "3", "--no-record", "--out", "run")
    assert run.returncode == 0, run.stderr
    metrics = json.loads((work / "run" / "metrics.json").read_text())
    assert metrics["success"] and metrics["sim_time_s"] == pytest.approx(3.0, abs=0.11)

    scan = husky_sim("scan", "--world", "obstacle_course", "--pose", "0,0,0", "--out", "s.npz")
    assert scan.returncode == 0, scan.stderr
    assert (work / "s.npz").stat().st_size > 100_000 and (work / "s.png").is_file()

    classify = husky_sim("classify", "--scan", "s.npz", "--out", "c.npz")
    assert classify.returncode == 0, classify.stderr
    assert (work / "c.npz").is_file()
    assert not (work / "worlds").exists() and not (work / "assets").exists()
