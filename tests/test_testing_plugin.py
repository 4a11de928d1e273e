"""The pytest plugin (husky_sim.testing): the README example under pytester, failure messages,
the marker and the seed sweep, the options, and a light import."""

from __future__ import annotations

import subprocess
import sys
from importlib.metadata import entry_points
from pathlib import Path

import pytest

from husky_sim import testing
from husky_sim.recording.outputs import TRAJECTORY_COLUMNS
from husky_sim.results import RunMetrics, RunResult, trajectory_array

pytest_plugins = ["pytester"]

# The README's example: a user's scenario test file, run with `pytest` (the plugin loads
# through its pytest11 entry point).
README_EXAMPLE = '''\
"""Scenario tests of my navigation stack: `pytest` runs them, `-m "not husky_scenario"` skips."""
import pytest

from husky_sim.testing import assert_no_collision, assert_reached, assert_xte

ROUTE = [[3, 0], [6, 1], [8, 3]]


@pytest.mark.husky_scenario(seeds=2)  # a simulator test, run for seeds 0 and 1
def test_the_robot_follows_a_short_route(husky_run, seed):
    result = husky_run("five_waypoints", seed=seed, set={"mission.route.waypoints_xy": ROUTE})
    assert_reached(result)
    assert_no_collision(result)
    assert_xte(result, mean_below=0.15, max_below=0.5)
'''

# A route whose first waypoint lies inside a parked car of the obstacle course (27, 1): the
# navigator skips it at once and drives to the second. The simulator's own labels stand in for
# the CNN (no torch to load: the example is about the message).
FAILING_EXAMPLE = """\
import pytest
from husky_sim.testing import assert_reached

CAR_THEN_CLEAR = {
    "mission.route.waypoints_xy": [[27.0, 1.0], [17.5, 3.0]],
    "navigator.classifier": "ground_truth",
}


@pytest.mark.husky_scenario
def test_every_waypoint_is_reached(husky_run):
    assert_reached(husky_run("obstacle_navigation", set=CAR_THEN_CLEAR))
"""


def test_the_plugin_is_registered_as_a_pytest11_entry_point():
    found = {point.name: point.value for point in entry_points(group="pytest11")}
    assert found.get("husky_sim.testing") == "husky_sim.testing", (
        "the pytest11 entry point is missing: refresh the install (pip install -e .)"
    )


def test_naming_the_plugin_as_well_as_installing_it_loads_it_once(pytester):
    pytester.makeconftest('pytest_plugins = ["husky_sim.testing"]\n')
    pytester.makepyfile("def test_fixture(husky_run):\n    assert callable(husky_run)\n")
    pytester.runpytest("-p", "husky_sim.testing").assert_outcomes(passed=1)


def test_importing_the_plugin_loads_nothing_heavy():
    heavy = ("mujoco", "torch", "numba", "numpy", "scipy", "open3d", "rerun", "dm_control")
    code = (
        "import sys, husky_sim.testing\n"
        f"print(sorted(name for name in {heavy!r} if name in sys.modules))"
    )
    output = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert output.strip() == "[]"


@pytest.fixture
def plugin_only(monkeypatch: pytest.MonkeyPatch) -> tuple[str, ...]:
    """pytest arguments for a pytester run that loads no plugin but ours, by its entry point's
    name (the other plugins of this environment cost a second a run)."""
    monkeypatch.setenv("PYTEST_DISABLE_PLUGIN_AUTOLOAD", "1")
    # In-process runs find the module imported already (by this session), too late to rewrite.
    return ("-p", "husky_sim.testing", "-W", "ignore::pytest.PytestAssertRewriteWarning")


def test_the_readme_example_passes_and_a_failing_run_says_why(pytester, plugin_only):
    pytester.makepyfile(test_route=README_EXAMPLE, test_car=FAILING_EXAMPLE)
    # A subprocess: pytester's in-process runs drop the modules they import (numpy's and
    # torch's extensions cannot load twice in one process).
    outcome = pytester.runpytest_subprocess(*plugin_only, "-v", "--husky-record", "--husky-keep")
    outcome.assert_outcomes(passed=2, failed=1)
    outcome.stdout.fnmatch_lines(
        [
            "*test_the_robot_follows_a_short_route?seed0? PASSED*",
            "*test_the_robot_follows_a_short_route?seed1? PASSED*",
        ]
    )
    outcome.stdout.fnmatch_lines(
        [
            "E*AssertionError: reached 1 of 2 waypoints (all 2 wanted): all reachable waypoints "
            "reached: 1 of 2 waypoints reached, 1 skipped, 0 false skips "
            "[[]waypoint 1: inside obstacle (*)[]]",
            "E*run:       obstacle_navigation (seed 0)",
            "E*waypoints: 1 of 2 reached",
            # The navigator's words: "goal inside an obstacle" or, once it looked from two
            # sides and came no nearer, "no progress after 5 plans".
            "E*skipped:   waypoint 1 at t = * s: * (ground truth: inside obstacle)",
            "E*outputs:   */runs/pytest/test_car.py/test_every_waypoint_is_reached/obstacle_*-0",
            "E*replay:    rerun */obstacle_navigation-0/run.rrd",
        ]
    )
    outcome.stdout.fnmatch_lines(  # the report section every run adds to a failing test
        [
            "*Captured husky-sim run call*",
            "obstacle_navigation seed 0: success (all reachable waypoints reached: *) "
            "at t = * s, "
            "1/2 waypoints, 1 skipped, outputs in */obstacle_navigation-0",
        ]
    )
    assert "testing.py" not in outcome.stdout.str()  # the helpers hide their own frames
    kept = pytester.path / "runs" / "pytest" / "test_route.py"
    for seed in (0, 1):
        folder = (
            kept / f"test_the_robot_follows_a_short_route_seed{seed}" / f"five_waypoints-{seed}"
        )
        assert sorted(path.name for path in folder.iterdir()) == [
            "metrics.json",
            "run.rrd",
            "trajectory.csv",
        ]
    outcome.stdout.fnmatch_lines([f"husky-sim: run outputs kept under {pytester.path}/runs/pytest"])
    deselected = pytester.runpytest(*plugin_only, "-m", "not husky_scenario")
    assert deselected.ret == pytest.ExitCode.NO_TESTS_COLLECTED


def test_runs_of_one_test_get_their_own_folders(tmp_path):
    runs = testing.ScenarioRuns(tmp_path, record=False)
    short = {
        "name": "short drive",
        "duration": 1.0,
        "world": {"size": [10, 10]},
        "sensors": {"lidar": {"enabled": False}},
        "commands": [[0.0, 0.4, 0.0]],
    }
    first, second = runs(short, seed=1), runs(short, seed=1, duration=0.5)
    assert first.out_dir == tmp_path / "short_drive-1"
    assert second.out_dir == tmp_path / "short_drive-1-2"
    assert first.metrics.sim_time_s == pytest.approx(1.0)
    assert second.metrics.sim_time_s == pytest.approx(0.5)  # the keyword override
    assert (first.out_dir / "metrics.json").exists() and not (first.out_dir / "run.rrd").exists()
    assert runs.runs == [first, second]


def test_the_marker_sweeps_seeds_and_marks_every_husky_run_test(pytester, plugin_only):
    pytester.makepyfile(
        test_marks="""
import pytest

@pytest.mark.husky_scenario(seeds=3)
def test_sweep(seed):
    assert seed in (0, 1, 2)

@pytest.mark.husky_scenario(seeds=[4, 9])
def test_listed(seed):
    pass

def test_unmarked_but_simulated(husky_run):
    pass

def test_plain():
    pass
"""
    )
    outcome = pytester.runpytest(*plugin_only, "--collect-only", "-q")
    outcome.stdout.fnmatch_lines(
        ["*test_sweep[[]seed0[]]", "*test_sweep[[]seed2[]]", "*test_listed[[]seed9[]]"]
    )
    outcome = pytester.runpytest(*plugin_only, "--collect-only", "-q", "-m", "not husky_scenario")
    assert "test_plain" in outcome.stdout.str() and "test_unmarked" not in outcome.stdout.str()
    outcome = pytester.runpytest(
        *plugin_only, "--collect-only", "-q", "--husky-seeds=5", "-k", "sweep"
    )
    outcome.stdout.fnmatch_lines(["*test_sweep[[]seed4[]]", "5/* tests collected*"])


def test_a_seed_sweep_without_a_seed_argument_is_a_usage_error(pytester, plugin_only):
    pytester.makepyfile(
        "import pytest\n\n@pytest.mark.husky_scenario(seeds=2)\ndef test_x():\n    pass\n"
    )
    outcome = pytester.runpytest(*plugin_only)
    assert outcome.ret == pytest.ExitCode.INTERRUPTED  # a collection error
    outcome.stdout.fnmatch_lines(["test_*.py::test_x: husky_scenario(seeds=...) needs a `seed`*"])


def test_husky_keep_dir_keeps_outputs_under_the_folder_given(pytester, plugin_only):
    pytester.makepyfile(test_where="def test_folder(husky_run):\n    print(husky_run.folder)\n")
    outcome = pytester.runpytest(*plugin_only, "-s", "--husky-keep-dir", "elsewhere")
    outcome.assert_outcomes(passed=1)
    outcome.stdout.fnmatch_lines(
        [f"test_where.py {pytester.path}/elsewhere/test_where.py/test_folder"]
    )


def test_kept_outputs_nest_by_node_id_and_stay_under_the_root():
    assert testing._node_parts("tests/test_x.py::TestA::test_b[seed0]") == [
        "tests",
        "test_x.py",
        "TestA",
        "test_b_seed0",
    ]
    assert testing._node_parts("../elsewhere/test_y.py::test_c") == [
        "_",
        "elsewhere",
        "test_y.py",
        "test_c",
    ]


def test_seeds_counts_from_zero_or_takes_the_given_ones():
    assert testing.seeds(3) == [0, 1, 2]
    assert testing.seeds((7, 11)) == [7, 11]
    with pytest.raises(ValueError, match="at least one non-negative seed"):
        testing.seeds(0)
    with pytest.raises(TypeError):
        testing.seeds(True)


# --- the helpers on results made up for the purpose (no simulation) -------------------------
def made_up_result(tmp_path: Path | None = None, **figures) -> RunResult:
    """A mission that drove (0,0) -> (4,0) with a cross-track error peaking at t = 2 s."""
    rows = []
    for tick in range(5):
        xte = [0.01, 0.05, 0.42, 0.03, 0.02][tick]
        values = {"t": tick * 1.0, "x": float(tick), "y": xte, "xte": xte, "target_index": 1}
        rows.append(tuple(values.get(name) for name in TRAJECTORY_COLUMNS))
    metrics = {
        "scenario": "made_up",
        "seed": 3,
        "success": True,
        "reason": "all waypoints reached",
        "sim_time_s": 4.0,
        "distance_m": 4.0,
        "waypoints_total": 2,
        "waypoints_reached": 2,
        "xte_mean_m": 0.106,
        "xte_max_m": 0.42,
    }
    metrics.update(figures)
    return RunResult(RunMetrics(**metrics), trajectory_array(rows), [], tmp_path)


def failure_of(check, *arguments, **keywords) -> str:
    with pytest.raises(AssertionError) as error:
        check(*arguments, **keywords)
    return str(error.value)


def test_passing_results_pass_every_helper():
    result = made_up_result()
    testing.assert_success(result)
    testing.assert_reached(result)
    testing.assert_reached(result, waypoints=1)
    testing.assert_no_collision(result)
    testing.assert_xte(result, mean_below=0.2, max_below=0.5)
    testing.assert_within(result, seconds=4.0)


def test_a_collision_names_the_class_the_geom_the_time_and_the_place():
    result = made_up_result(
        success=False,
        reason="collision with tree (tree_3)",
        collisions=1,
        collision_classes=("tree",),
    )
    message = failure_of(testing.assert_no_collision, result)
    assert message.startswith("collision with tree (tree_3) at t = 4.0 s at (4.00, 0.02) m")
    assert "collided:  1 contact(s) with tree" in message
    assert "outputs:   none written (out=None)" in message


def test_cross_track_failures_give_the_figures_and_the_worst_place():
    message = failure_of(testing.assert_xte, made_up_result(), mean_below=0.05, max_below=0.3)
    assert message.splitlines()[0] == (
        "cross-track error: mean 0.106 m is not below 0.05 m; maximum 0.420 m is not below "
        "0.3 m (largest at t = 2.0 s, (2.00, 0.42) m, towards waypoint 2)"
    )
    no_route = made_up_result(xte_mean_m=None, xte_max_m=None, waypoints_total=0)
    assert "no cross-track error was scored" in failure_of(testing.assert_xte, no_route)


def test_reached_within_and_success_failures_say_what_happened(tmp_path):
    (tmp_path / "run.rrd").write_bytes(b"")
    timed_out = made_up_result(
        tmp_path,
        success=False,
        reason="timeout",
        waypoints_reached=1,
        waypoints_skipped=1,
        skips=({"waypoint": 2, "t": 3.5, "why": "no progress after 4 plans"},),
    )
    message = failure_of(testing.assert_reached, timed_out)
    assert message.splitlines()[0] == "reached 1 of 2 waypoints (all 2 wanted): timeout"
    assert "  skipped:   waypoint 2 at t = 3.5 s: no progress after 4 plans" in message
    assert f"  replay:    rerun {tmp_path / 'run.rrd'}" in message
    assert "the route has 2" in failure_of(testing.assert_reached, timed_out, waypoints=3)
    assert "did not succeed: timeout" in failure_of(testing.assert_success, timed_out)
    slow = failure_of(testing.assert_within, made_up_result(sim_time_s=90.0), seconds=60)
    assert slow.splitlines()[0] == "the run took 90.0 s, more than 60 s"
    open_loop = made_up_result(waypoints_total=0, waypoints_reached=0)
    assert "no waypoints to reach" in failure_of(testing.assert_reached, open_loop)
