"""The Python API: `husky_sim.run(scenario, ...)` from a script, a notebook or a test.

    import husky_sim

    result = husky_sim.run("five_waypoints", seed=3, set={"duration": 30})
    result.success, result.metrics.xte_mean_m, result.trajectory["x"][-1]

Nothing is written to disk unless `out` names a folder (and `record=True` adds run.rrd).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from husky_sim.errors import InputError

if TYPE_CHECKING:
    from husky_sim.observers import Observer
    from husky_sim.policy import Policy
    from husky_sim.results import RunResult
    from husky_sim.scenario import ScenarioConfig


def load_scenario_input(
    scenario: str | Path | Mapping[str, Any] | ScenarioConfig,
    overrides: Mapping[str, Any] | None = None,
) -> ScenarioConfig:
    """A ScenarioConfig from a built-in scenario's name, a YAML path, a mapping (the YAML's
    schema; its world a mapping or a path relative to the current folder) or a ScenarioConfig,
    with `overrides` ({"dotted.key": value}) applied to the mapping before validation."""
    from husky_sim.config import load_yaml
    from husky_sim.overrides import apply_overrides, inline_world
    from husky_sim.scenario import ScenarioConfig, scenario_from_mapping

    if overrides is not None and not isinstance(overrides, Mapping):
        raise InputError(f"set: expected a mapping of dotted keys to values, got {overrides!r}")
    overrides = dict(overrides or {})
    if isinstance(scenario, ScenarioConfig):
        if overrides:
            raise InputError(
                "set: overrides apply to a scenario given as a name, a path or a mapping "
                "(this one is already a ScenarioConfig: use dataclasses.replace)"
            )
        return scenario
    if isinstance(scenario, Mapping):
        mapping, source, base_dir = dict(scenario), "", Path.cwd()
    elif isinstance(scenario, (str, Path)):
        from husky_sim.resources import resolve_scenario

        path = resolve_scenario(scenario, "scenario")
        mapping, source, base_dir = load_yaml(path), str(path), path.parent
    else:
        raise InputError(
            f"scenario: expected a name, a YAML path, a mapping or a ScenarioConfig, "
            f"got {type(scenario).__name__}"
        )
    if any(str(key).split(".")[0].split("[")[0] == "world" for key in overrides):
        mapping = inline_world(mapping, base_dir)
    mapping = apply_overrides(mapping, overrides)
    return scenario_from_mapping(mapping, source=source, base_dir=base_dir)


def default_policy(scenario: ScenarioConfig) -> Policy:
    """The scenario's own policy: the navigator (with its classifier) for a `navigator`
    section, the waypoint mission for a `mission`, else the open-loop `commands`."""
    if scenario.navigator is not None:
        from husky_sim.navigation.navigator import NavigatorPolicy
        from husky_sim.perception.traversability import TraversabilityClassifier

        config = scenario.navigator
        return NavigatorPolicy(TraversabilityClassifier(config.model or None, config.classifier))
    if scenario.mission is not None:
        from husky_sim.navigation.mission import WaypointPolicy

        return WaypointPolicy()
    from husky_sim.navigation.open_loop import OpenLoopPolicy

    return OpenLoopPolicy()


def run(
    scenario: str | Path | Mapping[str, Any] | ScenarioConfig,
    seed: int | None = None,
    set: Mapping[str, Any] | None = None,  # noqa: A002  (the documented keyword)
    out: str | Path | None = None,
    record: bool = False,
    policy: Policy | None = None,
    observers: Sequence[Observer] = (),
) -> RunResult:
    """Run a scenario headless and return its RunResult (metrics, trajectory, events).

    scenario: a built-in name, a YAML path, a mapping or a ScenarioConfig. seed: replaces the
    scenario's. set: {"dotted.key": value} overrides (husky_sim.overrides), checked like the
    YAML (InputError naming the key). out: a folder for trajectory.csv and metrics.json (None:
    nothing written); record: also run.rrd there (needs out). policy: None runs the scenario's
    own (default_policy); any object with the Policy methods plugs in (husky_sim.policy).
    observers: extra husky_sim.observers, which see the run and change nothing.
    """
    from husky_sim.runner import Runner

    config = load_scenario_input(scenario, set)
    if seed is not None:
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise InputError(f"seed: expected a non-negative integer, got {seed!r}")
        config = replace(config, seed=seed)
    if record and out is None:
        raise InputError("record: needs out, the folder run.rrd is written to")
    chosen = default_policy(config) if policy is None else policy
    return Runner(config, chosen, observers, out_dir=out, record=record).run()
