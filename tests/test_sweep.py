"""Sweeps (husky_sim.sweep): validation, resume, a dead worker, Ctrl-C, and the same metrics in
this process, in a local pool and on a real local Ray."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from husky_sim.cli import main
from husky_sim.sweep import parse_grid, parse_value, run_sweep
from husky_sim.sweep_report import wilson_interval

# Two seeds x two controllers of the five-waypoint mission, 6 s each (GNSS noise: seeds differ).
SMALL = {
    "seeds": [0, 1],
    "set": {"duration": 6},
    "grid": {"controller.type": ["lyapunov", "pd"]},
}
CRASHING_POLICY = """
import os
from husky_sim.navigation.mission import WaypointPolicy


class CrashingPolicy(WaypointPolicy):
    def reset(self, context):
        if context.scenario.seed == 1:
            os._exit(3)  # the worker process dies mid-sweep
        super().reset(context)


def make(config):
    return CrashingPolicy()
"""


def comparable(out_dir: Path) -> dict[str, tuple[dict, bytes]]:
    """folder -> (metrics without wall-clock figures, trajectory.csv bytes)."""
    found = {}
    for path in sorted(out_dir.rglob("metrics.json")):
        metrics = json.loads(path.read_text())
        metrics.pop("wall_time_s"), metrics.pop("real_time_factor")
        folder = path.parent.relative_to(out_dir).as_posix()
        found[folder] = (metrics, (path.parent / "trajectory.csv").read_bytes())
    return found


@pytest.fixture(scope="module")
def sequential(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sequential")
    result = run_sweep("five_waypoints", out, jobs=1, **SMALL)
    assert (result.executed, result.skipped, result.failed) == (4, 0, 0)
    return out


def test_values_parse_as_yaml_scalars_and_grids_split_at_top_level_commas():
    assert parse_value("3") == 3 and parse_value("0.5") == 0.5 and parse_value("1e-3") == 0.001
    assert parse_value("true") is True and parse_value("continuous") == "continuous"
    assert parse_grid("world.size=[30, 30],[40,40]") == ("world.size", [[30, 30], [40, 40]])
    assert parse_grid("navigator.mode=stop_and_plan,continuous")[1] == [
        "stop_and_plan",
        "continuous",
    ]


def test_wilson_interval_matches_the_textbook_values():
    assert wilson_interval(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert wilson_interval(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    assert wilson_interval(0, 2) == pytest.approx((0.0, 0.6576), abs=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_a_bad_grid_key_or_value_exits_2_before_any_run(tmp_path, capsys):
    out = tmp_path / "sweep"
    base = ["sweep", "five_waypoints", "--out", str(out), "--no-record"]
    assert main([*base, "--grid", "controller.bogus=1,2"]) == 2
    assert "controller.bogus: unknown key" in capsys.readouterr().err
    assert main([*base, "--grid", "controller.type=lyapunov,warp"]) == 2
    assert "controller.type: expected one of" in capsys.readouterr().err
    assert main([*base, "--set", "duration=-1"]) == 2
    assert main([*base, "--set", "seed=3"]) == 2
    assert not out.exists()  # validated before anything was written or run


def test_the_report_covers_every_run_and_cell(sequential):
    rows = (sequential / "runs.csv").read_text().splitlines()
    header = rows[0].split(",")
    assert len(rows) == 5 and header[:6] == [
        "folder",
        "status",
        "error",
        "duration",
        "controller.type",
        "seed",
    ]
    assert {"success", "sim_time_s", "xte_mean_m", "waypoints_reached"} <= set(header)
    summary = json.loads((sequential / "summary.json").read_text())
    assert [cell["cell"] for cell in summary["cells"]] == [
        "controller.type=lyapunov",
        "controller.type=pd",
    ]
    for cell in summary["cells"]:
        assert cell["complete"] == 2 and cell["sim_time_s"]["median"] == pytest.approx(6.0, 0.01)
        assert cell["success_interval_95"] == pytest.approx([0.0, 0.6576], abs=1e-4)
    run = json.loads((sequential / "controller.type=pd" / "seed-001" / "run.json").read_text())
    assert run["identity"]["overrides"] == [["duration", 6], ["controller.type", "pd"]]
    assert run["status"] == "complete" and run["identity"]["seed"] == 1
    for name in ("summary.md", "success_rate.png", "loop_time.png", "paths/controller.type=pd.png"):
        assert (sequential / name).is_file(), name


def test_a_rerun_redoes_only_incomplete_runs_matched_by_identity(sequential, tmp_path):
    out = tmp_path / "sweep"
    for path in sequential.rglob("*"):  # a copy of the finished sweep
        if path.is_file():
            target = out / path.relative_to(sequential)
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(path.read_bytes())
    (out / "controller.type=lyapunov" / "seed-001" / "metrics.json").unlink()
    (out / ".partial-0123abcd").mkdir()  # left by a driver killed while writing
    (out / "controller.type=pd" / "seed-000").rename(out / "moved")  # found by its run.json
    result = run_sweep("five_waypoints", out, jobs=1, **SMALL)
    assert (result.executed, result.skipped, result.failed) == (1, 3, 0)
    assert (
        not (out / ".partial-0123abcd").exists()
        and not (out / "controller.type=pd/seed-000").exists()
    )
    assert (
        comparable(out)["controller.type=lyapunov/seed-001"]
        == comparable(sequential)["controller.type=lyapunov/seed-001"]
    )
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] == 4 and len((out / "runs.csv").read_text().splitlines()) == 5
    # Other common settings are other runs: the folders they would take hold other identities.
    changed = run_sweep("five_waypoints", out, jobs=1, **{**SMALL, "set": {"duration": 3}})
    assert (changed.executed, changed.skipped) == (4, 0)
    assert len(list(out.rglob("run.json"))) == 8


def test_a_local_pool_gives_the_sequential_metrics(sequential, tmp_path):
    out = tmp_path / "pool"
    result = run_sweep("five_waypoints", out, jobs=2, **SMALL)
    assert (result.executed, result.failed) == (4, 0)
    assert len({record["worker"] for record in result.records}) <= 2
    assert comparable(out) == comparable(sequential)


def test_ray_gives_the_sequential_metrics(sequential, tmp_path):
    ray = pytest.importorskip("ray", reason="ray not installed: pip install 'husky-sim[ray]'")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        result = run_sweep("five_waypoints", tmp_path / "ray", ray="auto", **SMALL)
    finally:
        ray.shutdown()
    assert (result.executed, result.failed) == (4, 0)
    assert comparable(tmp_path / "ray") == comparable(sequential)


def test_a_killed_worker_fails_its_run_and_the_sweep_goes_on(tmp_path, monkeypatch):
    (tmp_path / "crashing_policy.py").write_text(CRASHING_POLICY)
    monkeypatch.syspath_prepend(str(tmp_path))  # spawned workers inherit sys.path
    out = tmp_path / "sweep"
    result = run_sweep(
        "five_waypoints",
        out,
        seeds=[0, 1, 2],
        set={"duration": 2},
        jobs=2,
        policy="crashing_policy:make",
    )
    statuses = {record["seed"]: (record["status"], record["reason"]) for record in result.records}
    assert statuses[1] == ("failed", "worker process died (exit code 3)")
    assert statuses[0][0] == statuses[2][0] == "complete" and result.failed == 1
    summary = (out / "summary.md").read_text()
    assert "seed-001: worker process died (exit code 3)" in summary


def test_ctrl_c_keeps_finished_runs_and_a_rerun_completes_the_sweep(tmp_path):
    out = tmp_path / "sweep"
    argv = [sys.executable, "-m", "husky_sim.cli", "sweep", "five_waypoints", "--seeds", "6"]
    argv += ["--set", "duration=25", "--jobs", "2", "--no-record", "--out", str(out)]
    child = subprocess.Popen(
        argv,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 40
    while not list(out.glob("seed-*/run.json")) and time.monotonic() < deadline:
        time.sleep(0.1)
    child.send_signal(signal.SIGINT)
    _, stderr = child.communicate(timeout=30)
    assert child.returncode == 130, stderr
    summary = json.loads((out / "summary.json").read_text())
    finished = summary["complete"]
    assert 1 <= finished < 6 and summary["not_run"] == 6 - finished
    assert not list(out.glob(".partial-*"))
    result = run_sweep("five_waypoints", out, seeds=range(6), set={"duration": 25}, jobs=1)
    assert (result.executed, result.skipped) == (6 - finished, finished)
    assert json.loads((out / "summary.json").read_text())["complete"] == 6


def test_run_accepts_set_overrides(tmp_path):
    out = tmp_path / "run"
    argv = ["run", "five_waypoints", "--set", "duration=2", "--set", "controller.type=pd"]
    assert main([*argv, "--no-record", "--out", str(out)]) == 1  # a 2 s mission times out
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["controller"] == "pd" and metrics["sim_time_s"] == pytest.approx(2.0, 0.01)
    assert os.path.getsize(out / "trajectory.csv") > 0
