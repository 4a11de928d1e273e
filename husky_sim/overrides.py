"""Dotted-key overrides of a scenario mapping, before it is validated.

    apply_overrides(mapping, {"navigator.mode": "continuous", "world.scatter[0].count": 5})

A key is a dotted path of mapping keys, each optionally followed by list indices (`[0]`); its
value is what the YAML would hold there (degrees where the YAML takes degrees). Missing
sections are created; unknown keys and bad values are left for the config loader
(husky_sim.config.from_mapping), whose InputError names the same dotted path. Used by
`husky_sim.run(set=...)` and by parameter sweeps.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from husky_sim.errors import InputError

_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")
_INDEX = re.compile(r"\[(\d+)\]")


def parse_key(key: str) -> list[str | int]:
    """`world.scatter[0].count` -> ["world", "scatter", 0, "count"]; InputError if malformed."""
    steps: list[str | int] = []
    for part in str(key).split("."):
        match = _PART.match(part)
        if match is None:
            raise InputError(
                f"set: {key!r}: expected a dotted key such as navigator.mode or "
                f"world.scatter[0].count"
            )
        steps.append(match.group(1))
        steps.extend(int(index) for index in _INDEX.findall(match.group(2)))
    return steps


def apply_overrides(mapping: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """A deep copy of `mapping` with each dotted key set to its value (in the given order)."""
    result = copy.deepcopy(dict(mapping))
    for key, value in overrides.items():
        steps = parse_key(key)
        node: Any = result
        for depth, step in enumerate(steps[:-1]):
            node = _descend(node, step, steps[depth + 1], key)
        _assign(node, steps[-1], copy.deepcopy(value), key)
    return result


def _descend(node: Any, step: str | int, following: str | int, key: str) -> Any:
    """The child at `step`, created (a mapping) when a missing section is named."""
    if isinstance(step, int):
        if not isinstance(node, list) or step >= len(node):
            raise InputError(f"set: {key}: no item [{step}] there")
        return node[step]
    if not isinstance(node, dict):
        raise InputError(f"set: {key}: {step!r} is not inside a section")
    child = node.get(step)
    if child is None:
        if isinstance(following, int):
            raise InputError(f"set: {key}: no list {step!r} to index")
        child = node[step] = {}
    elif isinstance(child, tuple):
        child = node[step] = list(child)
    elif not isinstance(child, (dict, list)):
        raise InputError(f"set: {key}: {step!r} holds a value, not a section")
    return child


def _assign(node: Any, step: str | int, value: Any, key: str) -> None:
    if isinstance(step, int):
        if not isinstance(node, list) or step >= len(node):
            raise InputError(f"set: {key}: no item [{step}] there")
        node[step] = value
    elif isinstance(node, dict):
        node[step] = value
    else:
        raise InputError(f"set: {key}: {step!r} is not inside a section")


def inline_world(mapping: Mapping[str, Any], base_dir: Path) -> dict[str, Any]:
    """The mapping with a `world:` file path replaced by that file's mapping (its own folder
    kept as the world's base_dir), so `world.*` keys can be overridden."""
    from husky_sim.config import load_yaml

    result = dict(mapping)
    world = result.get("world")
    if isinstance(world, str):
        path = Path(world) if Path(world).is_absolute() else Path(base_dir) / world
        if not path.is_file():
            raise InputError(f"world: file not found: {world}")
        inlined = load_yaml(path)
        inlined.setdefault("base_dir", str(path.parent))
        result["world"] = inlined
    return result
