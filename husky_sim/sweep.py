"""Parameter sweeps: seeds x grid values over one scenario, each a normal run, one report.

    from husky_sim.sweep import run_sweep

    result = run_sweep("obstacle_navigation", "runs/sweep", seeds=range(20),
                       grid={"navigator.mode": ["stop_and_plan", "continuous"]}, jobs=2)

Every (grid cell, seed) is one run: `husky_sim.run(scenario, seed, set=set_overrides +
cell)` with its own folder under DIR, `<key>=<value>[,...]/seed-003/` (grid values only: the
`set` overrides are common to all), holding metrics.json, trajectory.csv (run.rrd with record)
and run.json: the run's identity (scenario, the loaded cell config's fingerprint, every
override, seed, variant, policy, observers), its status and why it failed. Aggregates in DIR
(husky_sim.sweep_report): runs.csv, summary.json, summary.md, figures.

Validation first: each cell's scenario is loaded with its overrides before any run starts, so a
bad key or value is an InputError naming it. Resume: a re-run with the same DIR reads every
run.json under DIR and skips the runs whose identity matches a complete one (whatever folder it
is in), re-doing failed and incomplete ones; a folder that holds another identity is left alone
(the new run goes to `seed-003-<hash>`). A run's folder is written as `.partial-*` and renamed
into place, so an interrupted write leaves no half folder (stale ones are removed on start).
Ctrl-C stops the workers, keeps every finished run and writes the aggregate of what is done
(SweepResult.interrupted). Where the runs execute: husky_sim.sweep_workers (jobs=1 in this
process, a local pool, or Ray).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import re
import shutil
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from husky_sim.errors import InputError
from husky_sim.sweep_workers import Task, TaskOutcome, resolve_name

RUN_FILE = "run.json"
_UNSAFE = re.compile(r"[^A-Za-z0-9._=,+-]")
_FLOAT = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


@dataclass(frozen=True)
class SweepRun:
    """One run of the sweep: its grid cell ((key, value) pairs), seed, folder (relative to DIR,
    POSIX), the task the workers run and its identity (what resume matches on)."""

    index: int
    cell: tuple[tuple[str, Any], ...]
    seed: int
    folder: str
    task: Task
    identity: Mapping[str, Any]

    @property
    def identity_key(self) -> str:
        return json.dumps(self.identity, sort_keys=True)


@dataclass(frozen=True)
class SweepPlan:
    """The validated sweep: the runs, the grid cells in order (each with its loaded config) and
    the `set` overrides common to all."""

    runs: tuple[SweepRun, ...]
    cells: tuple[tuple[tuple[str, Any], ...], ...]
    configs: Mapping[str, Any]  # cell label -> ScenarioConfig (before seed and variant)
    common: tuple[tuple[str, Any], ...]
    grid_keys: tuple[str, ...]


@dataclass
class SweepResult:
    """A finished (or interrupted) sweep. records: each planned run's run.json (with its
    metrics under "metrics" once complete), in plan order; executed: runs done by this call;
    skipped: runs found complete; failed: runs that ended failed; summary: summary.json."""

    out_dir: Path
    records: list[dict[str, Any]]
    executed: int = 0
    skipped: int = 0
    failed: int = 0
    interrupted: bool = False
    summary: dict[str, Any] = field(default_factory=dict)


def cell_label(cell: Iterable[tuple[str, Any]]) -> str:
    """`navigator.mode=continuous,navigator.rrt.max_nodes=500` ("all" with no grid)."""
    items = [f"{key}={value_text(value)}" for key, value in cell]
    return ",".join(items) or "all"


def value_text(value: Any) -> str:
    """A value as the command line would give it (true, 3, 0.5, continuous, [1, 2])."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float, str)):
        return str(value)
    return json.dumps(value, separators=(",", ":"))


def parse_value(text: str) -> Any:
    """A command-line value as a YAML scalar (or flow list/mapping): 3, 0.5, 1e-3, true, text."""
    import yaml

    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return text
    if isinstance(value, str) and _FLOAT.match(value):
        return float(value)  # YAML 1.1 reads 1e-3 as text
    return value


def parse_assignment(text: str, option: str = "--set") -> tuple[str, Any]:
    """`KEY=VALUE` -> (key, parsed value); InputError naming the option if malformed."""
    from husky_sim.overrides import parse_key

    key, equals, value = text.partition("=")
    if not equals or not key.strip():
        raise InputError(f"{option}: expected KEY=VALUE, got {text!r}")
    parse_key(key.strip())
    return key.strip(), parse_value(value.strip())


def parse_grid(text: str) -> tuple[str, list[Any]]:
    """`KEY=V1,V2,...` -> (key, values); commas inside [] or {} do not split."""
    key, _ = parse_assignment(text.split("=", 1)[0] + "=", "--grid")
    parts, depth, current = [], 0, ""
    for character in text.split("=", 1)[1]:
        depth += character in "[{"
        depth -= character in "]}"
        if character == "," and depth == 0:
            parts.append(current)
            current = ""
        else:
            current += character
    parts.append(current)
    if not any(part.strip() for part in parts):
        raise InputError(f"--grid: {key}: expected values V1,V2,..., got {text!r}")
    return key, [parse_value(part.strip()) for part in parts]


def plan_sweep(
    scenario: str | Path | Mapping[str, Any],
    seeds: Iterable[int] = (0,),
    set: Mapping[str, Any] | None = None,  # noqa: A002  (as husky_sim.run calls it)
    grid: Mapping[str, Sequence[Any]] | None = None,
    record: bool = False,
    variant: str | None = None,
    policy: str | None = None,
    observers: Sequence[str] = (),
) -> SweepPlan:
    """Validate the sweep (every cell's scenario loaded with its overrides; InputError naming
    the key) and lay out its runs. Folders are relative; identities are JSON-able."""
    from husky_sim.api import load_scenario_input

    seeds = _checked_seeds(seeds)
    common = tuple((str(key), value) for key, value in (set or {}).items())
    grid = {str(key): list(values) for key, values in (grid or {}).items()}
    for key, values in grid.items():
        if not values:
            raise InputError(f"--grid: {key}: expected at least one value")
        if len({json.dumps(value, sort_keys=True) for value in values}) != len(values):
            raise InputError(f"--grid: {key}: values repeat: {values}")
    for key, value in [*common, *grid.items()]:
        try:
            json.dumps(value)
        except (TypeError, ValueError):
            raise InputError(
                f"{key}: expected YAML values (numbers, text, booleans, lists, mappings), "
                f"got {value!r}"
            ) from None
        if key == "seed" or key.startswith("seed."):
            raise InputError(f"{key}: a sweep's seeds come from --seeds / --seed-list")
    doubled = sorted({key for key, _ in common} & {str(key) for key in grid})
    if doubled:
        raise InputError(f"--grid: {doubled[0]}: also given with --set")
    for name, what in (
        (variant, "variant"),
        (policy, "policy"),
        *((o, "observer") for o in observers),
    ):
        if name is not None:
            resolve_name(name, what)
    reference = _scenario_reference(scenario)
    cells = tuple(
        tuple(zip(grid, values, strict=True)) for values in itertools.product(*grid.values())
    )
    configs, runs = {}, []
    for cell in cells:
        overrides = common + cell
        config = load_scenario_input(scenario, dict(overrides))
        configs[cell_label(cell)] = config
        if variant is not None:
            from dataclasses import replace

            resolve_name(variant, "variant")(replace(config, seed=seeds[0]), seeds[0])
        fingerprint = hashlib.sha256(repr(config).encode()).hexdigest()[:16]
        for seed in seeds:
            identity = {
                "scenario": reference if isinstance(reference, str) else "mapping",
                "config": fingerprint,
                "overrides": [[key, value] for key, value in overrides],
                "seed": seed,
                "variant": variant,
                "policy": policy,
                "observers": list(observers),
            }
            task = Task(reference, overrides, seed, record, variant, policy, tuple(observers))
            folder = _folder(cell, seed)
            runs.append(SweepRun(len(runs), cell, seed, folder, task, identity))
    return SweepPlan(tuple(runs), cells, configs, common, tuple(grid))


def _checked_seeds(seeds: Iterable[int]) -> list[int]:
    seeds = list(seeds)
    for seed in seeds:
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise InputError(f"--seeds: expected non-negative integers, got {seed!r}")
    if not seeds or len(set(seeds)) != len(seeds):
        raise InputError(f"--seed-list: expected distinct seeds, got {seeds}")
    return seeds


def _scenario_reference(scenario: str | Path | Mapping[str, Any]) -> str | dict[str, Any]:
    """What a worker loads: a mapping as is, a file as its absolute path, a built-in by name."""
    if isinstance(scenario, Mapping):
        return dict(scenario)
    from husky_sim.resources import resolve_scenario

    resolve_scenario(scenario, "scenario")  # InputError now if neither a file nor a built-in
    path = Path(scenario)
    return str(path.resolve()) if path.is_file() else str(scenario)


def _folder(cell: tuple[tuple[str, Any], ...], seed: int) -> str:
    name = f"seed-{seed:03d}"
    if not cell:
        return name
    label = cell_label(cell)
    safe = _UNSAFE.sub("_", label)
    if safe != label or len(safe) > 80:
        safe = f"{safe[:60]}-{_digest(label)}"
    return f"{safe}/{name}"


def _digest(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()[:8]


def read_run(folder: Path) -> dict[str, Any] | None:
    """A run folder's run.json (with "metrics" from metrics.json when complete), or None."""
    try:
        record = json.loads((folder / RUN_FILE).read_text())
        if record.get("status") == "complete":
            record["metrics"] = json.loads((folder / "metrics.json").read_text())
    except (OSError, ValueError):
        return None
    return record


def existing_runs(out_dir: Path) -> dict[str, tuple[str, dict[str, Any]]]:
    """identity key -> (folder, record) for every run.json under out_dir (dot folders aside)."""
    found = {}
    for path in sorted(out_dir.rglob(RUN_FILE)):
        relative = path.parent.relative_to(out_dir)
        if any(part.startswith(".") for part in relative.parts):
            continue
        record = read_run(path.parent)
        if record is not None and "identity" in record:
            key = json.dumps(record["identity"], sort_keys=True)
            found[key] = (relative.as_posix(), record)
    return found


def is_complete(record: dict[str, Any] | None, folder: Path, record_wanted: bool) -> bool:
    """A run done before: complete, with its metrics (and run.rrd when a recording is wanted)."""
    if record is None or record.get("status") != "complete" or "metrics" not in record:
        return False
    return (folder / "trajectory.csv").is_file() and (
        not record_wanted or (folder / "run.rrd").is_file()
    )


def assign_folders(plan: SweepPlan, out_dir: Path) -> tuple[list[SweepRun], list[SweepRun]]:
    """(runs to do, runs already complete), each with the folder it has or will have."""
    from dataclasses import replace

    found = existing_runs(out_dir)
    to_do, done = [], []
    for run in plan.runs:
        key = run.identity_key
        if key in found:
            folder, record = found[key]
            if is_complete(record, out_dir / folder, run.task.record):
                done.append(replace(run, folder=folder))
                continue
            to_do.append(replace(run, folder=folder))
            continue
        folder = run.folder
        occupant = read_run(out_dir / folder)
        if occupant is not None and json.dumps(occupant.get("identity"), sort_keys=True) != key:
            folder = f"{folder}-{_digest(key)}"
        to_do.append(replace(run, folder=folder))
    return to_do, done


def write_run_folder(out_dir: Path, run: SweepRun, outcome: TaskOutcome) -> dict[str, Any]:
    """Write the run's files and run.json to `.partial-*`, then rename it into its folder."""
    record = {
        "identity": dict(run.identity),
        "status": outcome.status,
        "reason": outcome.reason,
        "cell": {key: value for key, value in run.cell},
        "seed": run.seed,
        "folder": run.folder,
        "wall_time_s": round(outcome.wall_time_s, 3),
        "worker": outcome.worker,
        "files": sorted(outcome.files),
    }
    partial = out_dir / f".partial-{_digest(run.folder)}"
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)
    for name, payload in outcome.files.items():
        (partial / name).write_bytes(payload)
    (partial / RUN_FILE).write_text(json.dumps(record, indent=2, sort_keys=True) + "\n")
    final = out_dir / run.folder
    final.parent.mkdir(parents=True, exist_ok=True)
    if final.exists():
        trash = out_dir / f".trash-{_digest(run.folder)}-{os.getpid()}"
        os.replace(final, trash)
        os.replace(partial, final)
        shutil.rmtree(trash, ignore_errors=True)
    else:
        os.replace(partial, final)
    return read_run(final) or record


def run_sweep(
    scenario: str | Path | Mapping[str, Any],
    out: str | Path,
    seeds: Iterable[int] = (0,),
    set: Mapping[str, Any] | None = None,  # noqa: A002  (as husky_sim.run calls it)
    grid: Mapping[str, Sequence[Any]] | None = None,
    jobs: int | None = None,
    ray: str | None = None,
    record: bool = False,
    variant: str | None = None,
    policy: str | None = None,
    observers: Sequence[str] = (),
    figures: bool = True,
) -> SweepResult:
    """Run the sweep into `out` (see the module docstring) and write its report.

    seeds: the seeds of every cell; set: {"dotted.key": value} for every run; grid: {"dotted.key":
    [values]} whose product makes the cells; jobs: local worker processes (None: the cores this
    process may use; 1: in this process); ray: a Ray address ("auto", "ray://...", "local")
    instead of local workers; record: run.rrd per run; variant / policy / observers: dotted
    `module:function` names (husky_sim.sweep_workers.Task); figures: draw the figures.
    """
    from husky_sim import sweep_workers
    from husky_sim.progress import progress_bar
    from husky_sim.sweep_report import write_reports

    plan = plan_sweep(scenario, seeds, set, grid, record, variant, policy, observers)
    jobs = len(os.sched_getaffinity(0)) if jobs is None else jobs
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise InputError(f"--jobs: expected a positive integer, got {jobs!r}")
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    for stale in [*out_dir.glob(".partial-*"), *out_dir.glob(".trash-*"), out_dir / ".work"]:
        shutil.rmtree(stale, ignore_errors=True)
    to_do, done = assign_folders(plan, out_dir)
    records: dict[int, dict[str, Any]] = {}
    for run in done:
        records[run.index] = read_run(out_dir / run.folder) or {}
    by_index = {run.index: run for run in to_do}
    result = SweepResult(out_dir, [], skipped=len(done))
    bar = progress_bar(total=len(plan.runs), desc="sweep", unit="run")
    bar.update(len(done))

    def on_outcome(index: int, outcome: TaskOutcome) -> None:
        records[index] = write_run_folder(out_dir, by_index[index], outcome)
        result.executed += 1
        result.failed += outcome.status != "complete"
        bar.set_postfix_str(f"failed {result.failed}")
        bar.update()

    work_root = str(out_dir / ".work")
    tasks = [(run.index, _with_work_root(run.task, work_root, ray)) for run in to_do]
    try:
        if ray is not None:
            sweep_workers.run_ray(tasks, ray, on_outcome)
        elif jobs == 1:
            sweep_workers.run_sequential(tasks, on_outcome)
        else:
            sweep_workers.run_pool(tasks, min(jobs, len(tasks)), on_outcome)
    except KeyboardInterrupt:
        result.interrupted = True
    finally:
        bar.close()
        for scratch in [*out_dir.glob(".partial-*"), out_dir / ".work"]:  # a write cut short
            shutil.rmtree(scratch, ignore_errors=True)
    runs = sorted([*done, *to_do], key=lambda run: run.index)
    result.records = [records.get(run.index) or _on_disk(out_dir, run) for run in runs]
    result.summary = write_reports(out_dir, plan, runs, result.records, figures=figures)
    return result


def _with_work_root(task: Task, work_root: str, ray: str | None) -> Task:
    from dataclasses import replace

    return task if ray is not None else replace(task, work_root=work_root)


def _on_disk(out_dir: Path, run: SweepRun) -> dict[str, Any]:
    """The run's record as its folder holds it (a run written just as Ctrl-C came), else the
    record of a run not done (the sweep was interrupted before it)."""
    record = read_run(out_dir / run.folder)
    if record is not None and json.dumps(record.get("identity"), sort_keys=True) == (
        run.identity_key
    ):
        return record
    cell = {key: value for key, value in run.cell}
    return {
        "identity": dict(run.identity),
        "status": "not run",
        "reason": "",
        "cell": cell,
        "seed": run.seed,
        "folder": run.folder,
    }
