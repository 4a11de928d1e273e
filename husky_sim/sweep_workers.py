"""Where a sweep's runs execute: in this process, in a local pool of worker processes, or as Ray
tasks. Every backend runs the same `execute_task(task)` and hands back a `TaskOutcome` (the run
folder's files as bytes); the driver (husky_sim.sweep) writes them, so the three give the same
folders and the same metrics for the same task.

Workers are single-threaded inside (`configure_worker`: OpenMP/MKL/OpenBLAS/numba threads 1,
torch 1 thread, the LiDAR raycaster's thread count through $HUSKY_SIM_RAY_THREADS), so J workers
do not fight over J cores. A worker is started once and runs many tasks: its imports, numba's
compiled kernels and the CNN classifier (cached per (model, backend), `cached_classifier`) are
paid once per worker, not per run.

Local pool: concurrent.futures.ProcessPoolExecutor with the "spawn" start method (not fork: the
parent may hold torch/numba/OpenMP threads). At most `jobs` tasks are in flight. A worker that
dies (killed, os._exit, a segfault) breaks the pool: the runs that were in flight are re-run one
at a time in a fresh pool, and the one that kills its worker again alone is marked failed with
the exit status; the others complete normally.

Ray (`run_ray`): the same tasks as `ray.remote(num_cpus=1, max_retries=0)` tasks on an existing
cluster (address "auto", "ray://head:10001", ...) or, with address "local", a Ray started here.
On a cluster the package must be importable on every node: `pip install 'husky-sim[ray]'` on each
(the same version as the driver's), or `ray.init(runtime_env={"pip": ["husky-sim"]})` /
`{"working_dir": "."}` from a checkout; name scenarios that ship with husky-sim by name (they
resolve on each node) and give other files as paths every node can read (a shared filesystem).
Start the cluster (`ray start --head` on the head node, `ray start --address HEAD:6379` on the
others), then on the head node: `husky-sim sweep obstacle_navigation --seeds 20 --grid
navigator.mode=stop_and_plan,continuous --ray auto --no-record`.
"""

from __future__ import annotations

import functools
import importlib
import os
import shutil
import signal
import socket
import tempfile
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

# Environment variables that cap a worker's threads; HUSKY_SIM_RAY_THREADS is the raycaster's.
SINGLE_THREAD_ENVIRONMENT = {
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "NUMBA_NUM_THREADS": "1",
    "HUSKY_SIM_RAY_THREADS": "1",
}


@dataclass(frozen=True)
class Task:
    """One run, as a worker needs it (picklable). scenario: a built-in name, a YAML path or a
    mapping; overrides: (dotted key, value) pairs applied in order; variant / policy: dotted
    names `module:function` of a scenario variant (config, seed) -> config and of a policy
    factory (config) -> Policy (None: the scenario's own policy); observers: dotted names of
    observer factories (out_dir, config) -> Observer | None; work_root: the folder the worker's
    scratch run folder goes in (None: the system's temporary folder)."""

    scenario: str | Mapping[str, Any]
    overrides: tuple[tuple[str, Any], ...]
    seed: int
    record: bool = False
    variant: str | None = None
    policy: str | None = None
    observers: tuple[str, ...] = ()
    work_root: str | None = None


@dataclass(frozen=True)
class TaskOutcome:
    """What a task gave back. status: `complete` (the run finished, whatever its mission's
    result), `failed` (an error or a dead worker: reason says which) or `interrupted`; files:
    the run folder's files by name; wall_time_s: the task's wall time; worker: host:pid."""

    status: str
    reason: str = ""
    files: Mapping[str, bytes] = field(default_factory=dict)
    wall_time_s: float = 0.0
    worker: str = ""


def resolve_name(dotted: str, what: str) -> Callable[..., Any]:
    """The function named `module:function` (or `module.function`); InputError if missing."""
    from husky_sim.errors import InputError

    module_name, _, attribute = dotted.partition(":") if ":" in dotted else dotted.rpartition(".")
    try:
        found = getattr(importlib.import_module(module_name), attribute)
    except (ImportError, AttributeError, ValueError) as error:
        raise InputError(f"{what}: cannot import {dotted!r} ({error})") from None
    if not callable(found):
        raise InputError(f"{what}: {dotted!r} is not callable")
    return found


def configure_worker(ignore_interrupt: bool = True) -> None:
    """Make this (worker) process single-threaded; with ignore_interrupt, leave Ctrl-C to the
    driver (a terminal sends SIGINT to the whole process group; the driver stops the workers)."""
    os.environ.update(SINGLE_THREAD_ENVIRONMENT)
    if ignore_interrupt:
        signal.signal(signal.SIGINT, signal.SIG_IGN)


@functools.lru_cache(maxsize=4)  # the worker's own cache: one classifier per (model, backend)
def cached_classifier(model: str, backend: str) -> Any:
    """The TraversabilityClassifier for (model, backend), built once per process."""
    import torch

    from husky_sim.perception.traversability import TraversabilityClassifier

    classifier = TraversabilityClassifier(model or None, backend, threads=1)
    torch.set_num_threads(1)
    return classifier


def worker_policy(config: Any) -> Any:
    """The scenario's own policy (husky_sim.api.default_policy), with the navigator's
    classifier taken from this process's cache."""
    if config.navigator is not None:
        from husky_sim.navigation.navigator import NavigatorPolicy

        navigator = config.navigator
        return NavigatorPolicy(cached_classifier(navigator.model, navigator.classifier))
    from husky_sim.api import default_policy

    return default_policy(config)


def execute_task(task: Task) -> TaskOutcome:
    """Run `task` into a scratch folder and return its files (the driver writes them)."""
    started = time.perf_counter()
    worker = f"{socket.gethostname()}:{os.getpid()}"
    try:
        from husky_sim.api import load_scenario_input, run

        config = load_scenario_input(task.scenario, dict(task.overrides))
        config = replace(config, seed=task.seed)
        if task.variant:
            config = resolve_name(task.variant, "variant")(config, task.seed)
        policy = resolve_name(task.policy, "policy")(config) if task.policy else None
        policy = worker_policy(config) if policy is None else policy
        if task.work_root is not None:
            Path(task.work_root).mkdir(parents=True, exist_ok=True)
        scratch = Path(tempfile.mkdtemp(prefix="run-", dir=task.work_root))
        try:
            observers = [resolve_name(name, "observer")(scratch, config) for name in task.observers]
            observers = [observer for observer in observers if observer is not None]
            result = run(
                config, out=scratch, record=task.record, policy=policy, observers=observers
            )
            files = {path.name: path.read_bytes() for path in scratch.iterdir() if path.is_file()}
        finally:
            shutil.rmtree(scratch, ignore_errors=True)
    except Exception as error:  # the run failed; the sweep goes on and reports why
        reason = f"{type(error).__name__}: {error}".splitlines()[0]
        return TaskOutcome("failed", reason, {}, time.perf_counter() - started, worker)
    status = "interrupted" if result.metrics.reason == "interrupted" else "complete"
    return TaskOutcome(status, "", files, time.perf_counter() - started, worker)


OutcomeSink = Callable[[int, TaskOutcome], None]


def run_sequential(tasks: Sequence[tuple[int, Task]], on_outcome: OutcomeSink) -> None:
    """Each task in this process, in order. Ctrl-C: KeyboardInterrupt after the current run
    (which the runner ends as `interrupted`; it is not kept)."""
    for index, task in tasks:
        outcome = execute_task(task)
        if outcome.status == "interrupted":
            raise KeyboardInterrupt
        on_outcome(index, outcome)


def run_pool(tasks: Sequence[tuple[int, Task]], jobs: int, on_outcome: OutcomeSink) -> None:
    """The tasks on `jobs` spawned worker processes (see the module docstring for crashes).
    Ctrl-C: the workers are terminated and KeyboardInterrupt propagates."""
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool

    pending, suspects = deque(tasks), deque()
    executor = _new_pool(jobs)
    running: dict[Any, tuple[int, Task]] = {}
    try:
        while pending or suspects or running:
            isolated = bool(suspects)
            queue = suspects if isolated else pending
            while queue and len(running) < (1 if isolated else jobs):
                item = queue.popleft()
                running[executor.submit(execute_task, item[1])] = item
            processes = list(getattr(executor, "_processes", {}).values())
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            if not any(isinstance(future.exception(), BrokenProcessPool) for future in done):
                for future in done:
                    on_outcome(*_outcome_of(running.pop(future), future.result()))
                continue
            wait(running)  # a broken pool fails every task in flight at once
            broken = [item for item in running.items() if item[0].exception() is not None]
            for future, item in list(running.items()):
                if future.exception() is None:
                    on_outcome(*_outcome_of(item, future.result()))
            running.clear()
            executor.shutdown(wait=True)  # joins the workers: their exit codes are known after
            executor = _new_pool(jobs)
            if len(broken) == 1:  # alone in flight: this run killed its worker
                on_outcome(broken[0][1][0], _died(processes))
            else:
                suspects.extend(item for _, item in broken)
    except BaseException:
        _stop_pool(executor)
        raise
    executor.shutdown(wait=True)


def _outcome_of(item: tuple[int, Task], outcome: TaskOutcome) -> tuple[int, TaskOutcome]:
    return item[0], outcome


def _new_pool(jobs: int) -> Any:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(
        max_workers=jobs,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=configure_worker,
    )


def _died(processes: list[Any]) -> TaskOutcome:
    """A failed outcome for a run whose worker died, with the worker's exit status."""
    codes = sorted({p.exitcode for p in processes if p.exitcode not in (None, -signal.SIGTERM)})
    words = [f"killed by signal {-code}" if code < 0 else f"exit code {code}" for code in codes]
    detail = f" ({', '.join(words)})" if words else ""
    return TaskOutcome("failed", f"worker process died{detail}")


def _stop_pool(executor: Any) -> None:
    """Terminate the pool's workers now (a run in flight is lost) and shut the pool down."""
    for process in list(getattr(executor, "_processes", {}).values()):
        if process.is_alive():
            process.terminate()
    executor.shutdown(wait=True, cancel_futures=True)


def _ray_task(task: Task) -> TaskOutcome:
    """execute_task as a Ray task: single-threaded, Ctrl-C left to the driver's ray.cancel."""
    configure_worker(ignore_interrupt=False)
    return execute_task(task)


def run_ray(tasks: Sequence[tuple[int, Task]], address: str, on_outcome: OutcomeSink) -> None:
    """The tasks as Ray tasks (one CPU each, no retries: a dead worker is a failed run). Uses the
    Ray this process is connected to, else connects to `address` ("auto", "ray://...") or, for
    "local", starts one here (shut down at the end). Ctrl-C cancels the tasks in flight."""
    from husky_sim.errors import InputError

    try:
        import ray
    except ImportError:
        raise InputError("--ray: ray is not installed (pip install 'husky-sim[ray]')") from None
    started_here = not ray.is_initialized()
    if started_here:
        try:
            options: dict[str, Any] = {"include_dashboard": False} if address == "local" else {}
            ray.init(
                address=None if address == "local" else address,
                runtime_env={"env_vars": SINGLE_THREAD_ENVIRONMENT},
                log_to_driver=False,
                **options,
            )
        except (ConnectionError, ValueError, RuntimeError) as error:
            raise InputError(f"--ray: cannot connect to {address!r} ({error})") from None
    remote = ray.remote(num_cpus=1, max_retries=0)(_ray_task)
    references = {remote.remote(task): index for index, task in tasks}
    try:
        while references:
            done, _ = ray.wait(list(references), num_returns=1)
            for reference in done:
                index = references.pop(reference)
                try:
                    outcome = ray.get(reference)
                except ray.exceptions.RayError as error:
                    reason = f"ray: {type(error).__name__}: {error}".splitlines()[0]
                    outcome = TaskOutcome("failed", reason)
                on_outcome(index, outcome)
    except BaseException:
        for reference in references:
            ray.cancel(reference, force=True)
        raise
    finally:
        if started_here:
            ray.shutdown()
