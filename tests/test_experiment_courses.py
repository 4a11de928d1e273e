"""The course benchmark: rows, per-mode figures, the bar, the tables, and one real course."""

from __future__ import annotations

import json

import pytest

from husky_sim.experiments.courses import course_row, passes, summarise, table_markdown


def record(seed: int, mode: str = "stop_and_plan", **metrics) -> dict:
    figures = {
        "success": True,
        "reason": "all waypoints reached",
        "waypoints_reached": 6,
        "waypoints_total": 6,
        "waypoints_skipped": 0,
        "false_skips": 0,
        "collisions": 0,
        "path_length_ratio": 1.2,
        "time_ratio": 2.0,
        "min_clearance_m": 0.5,
        "sim_time_s": 300.0,
        "real_time_factor": 15.0,
    }
    figures.update(metrics)
    return {"cell": {"navigator.mode": mode}, "seed": seed, "metrics": figures}


def test_a_mode_meets_the_bar_only_without_collisions_and_false_skips():
    rows = [course_row("stop_and_plan", seed, record(seed)) for seed in range(20)]
    summary = summarise(rows)
    assert summary["success_rate"] == 1.0 and passes(summary)
    assert summary["path_ratio_median"] == pytest.approx(1.2)
    # One truly unreachable skip in a successful run keeps the bar met.
    rows[3] = course_row("stop_and_plan", 3, record(3, waypoints_skipped=1, waypoints_reached=5))
    summary = summarise(rows)
    assert passes(summary) and summary["truly_unreachable_skips"] == 1
    # One false skip, even at 95 % success, does not.
    rows[4] = course_row(
        "stop_and_plan",
        4,
        record(4, success=False, waypoints_skipped=1, false_skips=1, reason="5 of 6 ..."),
    )
    summary = summarise(rows)
    assert summary["success_rate"] == 0.95 and summary["false_skips"] == 1
    assert not passes(summary)
    rows[4] = course_row("stop_and_plan", 4, record(4))
    rows[5] = course_row("stop_and_plan", 5, record(5, collisions=2, success=False))
    assert not passes(summarise(rows))


def test_a_run_that_did_not_execute_is_a_failure_with_its_status():
    row = course_row("continuous", 7, {"seed": 7, "status": "failed", "reason": "boom"})
    assert row["success"] is False and row["reason"] == "failed: boom"
    assert row["path_ratio"] is None
    summary = summarise([row, course_row("continuous", 8, record(8, mode="continuous"))])
    assert summary["success_rate"] == 0.5 and summary["path_ratio_median"] == 1.2


def test_the_table_lists_each_mode_and_every_failed_run():
    rows = [course_row("stop_and_plan", 0, record(0))]
    rows.append(
        course_row("continuous", 0, record(0, success=False, reason="timeout", mode="continuous"))
    )
    summary = {
        mode: summarise([r for r in rows if r["mode"] == mode])
        for mode in ("stop_and_plan", "continuous")
    }
    text = table_markdown(summary, rows, "medium")
    assert text.startswith("1 medium courses (seeds 0-0)")
    assert "| stop_and_plan | 1 | 100 % |" in text and "| continuous | 1 | 0 % |" in text
    assert "- continuous, course 0: timeout" in text


def test_the_cli_drives_a_course_and_writes_its_tables(tmp_path):
    import yaml

    from husky_sim.cli import main
    from husky_sim.experiments.courses import SCENARIO

    short = yaml.safe_load(SCENARIO.read_text())
    short["course"]["waypoints"] = 2  # a short course keeps the test quick
    scenario = tmp_path / "short_course.yaml"
    scenario.write_text(yaml.safe_dump(short))
    out = tmp_path / "courses"
    arguments = ["--seeds", "1", "--first-seed", "2000", "--difficulty", "easy"]
    arguments += ["--modes", "stop_and_plan", "--jobs", "1", "--scenario", str(scenario)]
    code = main(["experiment", "courses", *arguments, "--out", str(out)])
    metrics = json.loads((out / "metrics.json").read_text())
    assert code == (0 if metrics["passed"] else 1)
    assert metrics["seeds"] == [2000, 2000] and metrics["difficulty"] == "easy"
    (row,) = metrics["rows"]
    assert row["course"] == 2000 and row["mode"] == "stop_and_plan"
    assert row["waypoints"].endswith("/2")
    assert row["false_skips"] is not None and row["min_clearance_m"] is not None
    assert (out / "table.md").read_text().startswith("1 easy courses (seeds 2000-2000)")
    assert (out / "courses.png").stat().st_size > 1000 and (out / "table.csv").is_file()
    with pytest.raises(SystemExit) as exit_info:
        main(["experiment", "courses", "--difficulty", "brutal"])
    assert exit_info.value.code == 2
