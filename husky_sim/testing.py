"""A pytest plugin for scenario tests: the `husky_run` fixture, assertion helpers, a marker.

Installing husky-sim registers this module with pytest (the `pytest11` entry point
`husky_sim.testing`; `-p no:husky_sim.testing` turns it off). A user's test:

    import pytest
    from husky_sim.testing import assert_reached, assert_xte

    @pytest.mark.husky_scenario(seeds=3)          # marks it, and sweeps `seed` over 0, 1, 2
    def test_route(husky_run, seed):
        result = husky_run("five_waypoints", seed=seed, set={"mission.precision": 0.2})
        assert_reached(result)
        assert_xte(result, mean_below=0.15)

- `husky_run(scenario, seed=0, set=None, record=False, **overrides)` runs husky_sim.run in
  the test's tmp_path (folder `<scenario>-<seed>`) and returns its RunResult. Keyword overrides
  are scenario keys, `__` standing for a dot (`navigator__mode="continuous"`).
- Options: `--husky-record` records run.rrd for every run; `--husky-keep` keeps the outputs
  under runs/pytest/<test node id> in the rootdir instead of tmp_path (`--husky-keep-dir=DIR`:
  under DIR); `--husky-seeds=N` widens (or narrows) every `husky_scenario(seeds=...)` sweep
  to 0..N-1.
- The marker `husky_scenario` marks simulator tests (slow): `pytest -m "not husky_scenario"`
  leaves them out. Every test that uses `husky_run` gets it, decorated or not.
- Helpers (`assert_success`, `assert_reached`, `assert_no_collision`, `assert_xte`,
  `assert_within`) fail with what happened: the run's reason, waypoints reached and skipped
  (why), where it ended, the output folder and the `rerun` command when run.rrd was recorded.

Only the standard library and pytest are imported here: pytest loads this module in every
session of every project that installs husky-sim, so the simulator loads on the first run.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

if TYPE_CHECKING:
    from husky_sim.observers import Observer
    from husky_sim.policy import Policy
    from husky_sim.results import RunResult

MARKER = "husky_scenario"
_OUTPUT_FILES = ("metrics.json", "trajectory.csv", "run.rrd")


# --- seeds ----------------------------------------------------------------------------------
def seeds(count: int | Iterable[int]) -> list[int]:
    """The seeds of a sweep: 0..count-1 for an int, the given ones otherwise, e.g.
    `@pytest.mark.parametrize("seed", seeds(5))` (what `husky_scenario(seeds=5)` does)."""
    if isinstance(count, bool) or not isinstance(count, (int, Iterable)):
        raise TypeError(f"seeds: expected a count or an iterable of seeds, got {count!r}")
    values = list(range(count)) if isinstance(count, int) else [int(seed) for seed in count]
    if not values or any(seed < 0 for seed in values):
        raise ValueError(f"seeds: expected at least one non-negative seed, got {count!r}")
    return values


# --- the pytest hooks -----------------------------------------------------------------------
def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("husky-sim", "husky-sim scenario tests")
    group.addoption(
        "--husky-record",
        action="store_true",
        help="record run.rrd for every husky_run (open it with `rerun <folder>/run.rrd`)",
    )
    group.addoption(
        "--husky-keep",
        action="store_true",
        help="keep husky_run outputs under runs/pytest/<test node id> in the rootdir "
        "(or --husky-keep-dir) instead of the test's tmp_path",
    )
    group.addoption(
        "--husky-keep-dir",
        default=None,
        metavar="DIR",
        help="keep husky_run outputs under DIR/<test node id> (relative to the rootdir)",
    )
    group.addoption(
        "--husky-seeds",
        type=int,
        default=None,
        metavar="N",
        help="run every husky_scenario(seeds=...) sweep over seeds 0..N-1",
    )


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers",
        f"{MARKER}(seeds=None): a husky-sim scenario test (drives the simulator: slow; "
        f'deselect with -m "not {MARKER}"). seeds=N (or a list) parametrises the test\'s '
        "`seed` argument over 0..N-1.",
    )


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    marker = metafunc.definition.get_closest_marker(MARKER)
    if marker is None:
        return
    sweep = marker.kwargs.get("seeds", marker.args[0] if marker.args else None)
    if sweep is None:
        return
    if "seed" not in metafunc.fixturenames:
        pytest.fail(
            f"{metafunc.definition.nodeid}: {MARKER}(seeds=...) needs a `seed` argument",
            pytrace=False,
        )
    width = metafunc.config.getoption("husky_seeds")
    values = seeds(sweep if width is None else width)
    metafunc.parametrize("seed", values, ids=[f"seed{seed}" for seed in values])


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if "husky_run" in getattr(item, "fixturenames", ()) and not item.get_closest_marker(MARKER):
            item.add_marker(MARKER)


def pytest_terminal_summary(terminalreporter: Any, config: pytest.Config) -> None:
    root = _keep_root(config)
    if root is not None:
        terminalreporter.write_line(f"husky-sim: run outputs kept under {root}")


def _keep_root(config: pytest.Config) -> Path | None:
    """Where --husky-keep / --husky-keep-dir keep the outputs (None: in tmp_path)."""
    folder = config.getoption("husky_keep_dir")
    if folder is None and not config.getoption("husky_keep"):
        return None
    return Path(config.rootpath, folder or "runs/pytest").resolve()


# --- the fixture ----------------------------------------------------------------------------
class ScenarioRuns:
    """The `husky_run` fixture: a callable that runs scenarios for one test. runs: the
    RunResults so far (in order); folder: where their outputs go."""

    def __init__(self, folder: Path, record: bool, item: pytest.Item | None = None) -> None:
        self.folder, self.record, self.item = folder, record, item
        self.runs: list[RunResult] = []

    def __call__(
        self,
        scenario: Any,
        seed: int | None = 0,
        set: Mapping[str, Any] | None = None,  # noqa: A002  (husky_sim.run's keyword)
        record: bool = False,
        *,
        policy: Policy | None = None,
        observers: Sequence[Observer] = (),
        **overrides: Any,
    ) -> RunResult:
        """Run `scenario` (a built-in name, a YAML path, a mapping or a ScenarioConfig) with
        `seed` (None: the scenario's), the dotted-key overrides `set` and keyword `overrides`
        (`__` for a dot), into `<folder>/<scenario>-<seed>`; record: also run.rrd."""
        from husky_sim import run

        changes = dict(set or {})
        changes.update({key.replace("__", "."): value for key, value in overrides.items()})
        out = self._output_folder(scenario, seed)
        result = run(
            scenario,
            seed=seed,
            set=changes or None,
            out=out,
            record=record or self.record,
            policy=policy,
            observers=observers,
        )
        self.runs.append(result)
        if self.item is not None:
            # Shown with a failing test's output, however it failed (a plain assert too).
            self.item.add_report_section("call", "husky-sim run", summary_line(result))
        return result

    def _output_folder(self, scenario: Any, seed: int | None) -> Path:
        label = f"{_scenario_label(scenario)}-{'default' if seed is None else seed}"
        used = {result.out_dir.name for result in self.runs if result.out_dir is not None}
        name, count = label, 1
        while name in used:  # a test that runs the same scenario and seed twice
            count += 1
            name = f"{label}-{count}"
        out = self.folder / name
        for stale in _OUTPUT_FILES:  # a kept folder from an earlier session
            (out / stale).unlink(missing_ok=True)
        return out


def _scenario_label(scenario: Any) -> str:
    if isinstance(scenario, Mapping):
        name = str(scenario.get("name", "scenario"))
    elif isinstance(scenario, (str, Path)):
        name = Path(scenario).stem if str(scenario).endswith((".yaml", ".yml")) else str(scenario)
    else:
        name = str(getattr(scenario, "name", "scenario"))
    return _safe(name) or "scenario"


def _safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._=-]+", "_", text).strip("_")


def _node_parts(node_id: str) -> list[str]:
    """Folder names for a test's node id: `tests/test_x.py::test_a[seed0]` ->
    tests, test_x.py, test_a_seed0 (never `..`, so the folder stays under the keep root)."""
    parts = [_safe(part) for part in re.split(r"::|/", node_id)]
    return [part if part.strip(".") else "_" for part in parts]


@pytest.fixture
def husky_run(request: pytest.FixtureRequest, tmp_path: Path) -> ScenarioRuns:
    """Run a scenario for this test: `husky_run(scenario, seed=0, set=None, record=False,
    **overrides) -> RunResult`, its outputs in tmp_path (or under --husky-keep)."""
    config = request.config
    root = _keep_root(config)
    folder = tmp_path if root is None else root.joinpath(*_node_parts(request.node.nodeid))
    return ScenarioRuns(folder, bool(config.getoption("husky_record")), request.node)


# --- what a run did -------------------------------------------------------------------------
def describe(result: RunResult) -> str:
    """A few lines on how a run went: reason, waypoints, skips, collisions, where it ended,
    its output folder and how to replay it."""
    metrics = result.metrics
    lines = [
        f"run:       {metrics.scenario} (seed {metrics.seed})",
        f"ended:     {'success' if metrics.success else 'failure'}: {metrics.reason} "
        f"at t = {metrics.sim_time_s:.1f} s, {metrics.distance_m:.1f} m driven",
    ]
    if metrics.waypoints_total:
        lines.append(f"waypoints: {metrics.waypoints_reached} of {metrics.waypoints_total} reached")
    for skip in metrics.skips:
        lines.append(
            f"skipped:   waypoint {skip.get('waypoint')} at t = {skip.get('t')} s: "
            f"{skip.get('why')}"
            + (f" (ground truth: {skip['truth'].replace('_', ' ')})" if "truth" in skip else "")
        )
    if metrics.collisions:
        classes = ", ".join(metrics.collision_classes)
        lines.append(f"collided:  {metrics.collisions} contact(s) with {classes}")
    if len(result.trajectory):
        last = result.trajectory[-1]
        lines.append(f"last pose: ({last['x']:.2f}, {last['y']:.2f}) m at t = {last['t']:.1f} s")
    if result.out_dir is None:
        lines.append("outputs:   none written (out=None)")
    else:
        lines.append(f"outputs:   {result.out_dir}")
        recording = Path(result.out_dir) / "run.rrd"
        if recording.exists():
            lines.append(f"replay:    rerun {recording}")
        else:
            lines.append("replay:    not recorded (pytest --husky-record writes run.rrd)")
    return "\n".join(lines)


def summary_line(result: RunResult) -> str:
    """One line on a run, e.g. `five_waypoints seed 0: success (all waypoints reached) at
    t = 70.2 s, 5/5 waypoints, 0 skipped, outputs in <folder>`."""
    metrics = result.metrics
    line = (
        f"{metrics.scenario} seed {metrics.seed}: {'success' if metrics.success else 'failure'} "
        f"({metrics.reason}) at t = {metrics.sim_time_s:.1f} s"
    )
    if metrics.waypoints_total:
        line += (
            f", {metrics.waypoints_reached}/{metrics.waypoints_total} waypoints, "
            f"{metrics.waypoints_skipped} skipped"
        )
    return line + f", outputs in {result.out_dir}" if result.out_dir is not None else line


def _fail(headline: str, result: RunResult) -> None:
    __tracebackhide__ = True
    indented = "\n".join(f"  {line}" for line in describe(result).splitlines())
    raise AssertionError(f"{headline}\n{indented}")


# --- the assertions -------------------------------------------------------------------------
def assert_success(result: RunResult) -> None:
    """The run ended in success (its policy finished its mission or schedule)."""
    __tracebackhide__ = True
    if not result.metrics.success:
        _fail(f"the run did not succeed: {result.metrics.reason}", result)


def assert_reached(result: RunResult, waypoints: int | None = None) -> None:
    """At least `waypoints` waypoints were reached (None: every waypoint of the route).
    Skipped waypoints do not count as reached."""
    __tracebackhide__ = True
    metrics = result.metrics
    if metrics.waypoints_total == 0:
        _fail("the run has no waypoints to reach (an open-loop schedule?)", result)
    wanted = metrics.waypoints_total if waypoints is None else waypoints
    if wanted > metrics.waypoints_total:
        _fail(f"{wanted} waypoints wanted but the route has {metrics.waypoints_total}", result)
    if metrics.waypoints_reached < wanted:
        wanted_text = f"all {wanted}" if waypoints is None else f"at least {wanted}"
        _fail(
            f"reached {metrics.waypoints_reached} of {metrics.waypoints_total} waypoints "
            f"({wanted_text} wanted): {metrics.reason}",
            result,
        )


def assert_no_collision(result: RunResult) -> None:
    """The robot touched no obstacle (the run stops at the first contact)."""
    __tracebackhide__ = True
    metrics = result.metrics
    if metrics.collisions or metrics.reason.startswith("collision"):
        where = ""
        if len(result.trajectory):
            last = result.trajectory[-1]
            where = f" at ({last['x']:.2f}, {last['y']:.2f}) m"
        _fail(f"{metrics.reason} at t = {metrics.sim_time_s:.1f} s{where}", result)


def assert_xte(
    result: RunResult, mean_below: float | None = None, max_below: float | None = None
) -> None:
    """The cross-track error (m, scored on the true position) has a mean below mean_below
    and a maximum below max_below (None: not checked)."""
    __tracebackhide__ = True
    metrics = result.metrics
    if metrics.xte_mean_m is None or metrics.xte_max_m is None:
        _fail("no cross-track error was scored (the policy follows no route?)", result)
    problems = []
    if mean_below is not None and not metrics.xte_mean_m < mean_below:
        problems.append(f"mean {metrics.xte_mean_m:.3f} m is not below {mean_below:g} m")
    if max_below is not None and not metrics.xte_max_m < max_below:
        problems.append(f"maximum {metrics.xte_max_m:.3f} m is not below {max_below:g} m")
    if problems:
        _fail(f"cross-track error: {'; '.join(problems)}{_worst_xte(result)}", result)


def _worst_xte(result: RunResult) -> str:
    """Where the largest cross-track error was, e.g. ` (largest at t = 12.3 s, (4.1, 0.5) m,
    towards waypoint 2)`; empty when the trajectory has none."""
    trajectory = result.trajectory
    if not len(trajectory) or "xte" not in (trajectory.dtype.names or ()):
        return ""
    values = [abs(value) if math.isfinite(value) else -1.0 for value in trajectory["xte"]]
    row = trajectory[max(range(len(values)), key=values.__getitem__)]
    target = int(row["target_index"]) if "target_index" in trajectory.dtype.names else -1
    heading = f", towards waypoint {target + 1}" if target >= 0 else ""
    return f" (largest at t = {row['t']:.1f} s, ({row['x']:.2f}, {row['y']:.2f}) m{heading})"


def assert_within(result: RunResult, seconds: float) -> None:
    """The run succeeded within `seconds` of simulated time."""
    __tracebackhide__ = True
    metrics = result.metrics
    if not metrics.success:
        _fail(f"the run did not succeed (wanted within {seconds:g} s): {metrics.reason}", result)
    if metrics.sim_time_s > seconds:
        _fail(f"the run took {metrics.sim_time_s:.1f} s, more than {seconds:g} s", result)
