"""What `husky-sim worlds` lists: each built-in world and scenario in one line.

Read from the YAML files alone, never by building a world, so the listing is instant: the
description is the first sentence of a file's leading comment; worlds add their size and
obstacle count (fixed obstacles plus scattered ones), scenarios their world and duration.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

from husky_sim.resources import builtin_scenarios, builtin_worlds

DESCRIPTION_CHARACTERS = 90  # longer first sentences end in "..."


@dataclass(frozen=True)
class CatalogEntry:
    """One built-in: kind ("world" or "scenario"), name, YAML path, one-line description."""

    kind: str
    name: str
    path: Path
    description: str


def leading_comment(text: str) -> str:
    """The first sentence of the comment lines a YAML file opens with ('' if none)."""
    lines = []
    for line in text.splitlines():
        stripped = line.strip()
        if not stripped.startswith("#"):
            break
        lines.append(stripped.lstrip("#").strip())
    joined = " ".join(part for part in lines if part)
    end = joined.find(". ")
    sentence = joined if end < 0 else joined[: end + 1]
    if len(sentence) > DESCRIPTION_CHARACTERS:
        sentence = sentence[: DESCRIPTION_CHARACTERS - 3].rstrip() + "..."
    return sentence


def _mapping(text: str) -> dict:
    try:
        loaded = yaml.safe_load(text)
    except yaml.YAMLError:
        return {}
    return loaded if isinstance(loaded, dict) else {}


def world_facts(mapping: dict) -> str:
    """'70 x 70 m, 12 obstacles' from a world YAML mapping (what it states, nothing built)."""
    facts = []
    size = mapping.get("size")
    if isinstance(size, list) and len(size) == 2:
        facts.append(f"{size[0]:g} x {size[1]:g} m")
    obstacles = mapping.get("obstacles")
    count = len(obstacles) if isinstance(obstacles, list) else 0
    for scatter in mapping.get("scatter") or []:
        if isinstance(scatter, dict) and isinstance(scatter.get("count"), int):
            count += scatter["count"]
    if count:
        facts.append(f"{count} obstacles")
    if mapping.get("osm"):
        facts.append(f"from {mapping['osm']}")
    return ", ".join(facts)


def scenario_facts(mapping: dict) -> str:
    """'world open_field, 40 s' from a scenario YAML mapping."""
    facts = []
    world = mapping.get("world")
    if isinstance(world, str):
        facts.append(f"world {Path(world).stem}")
    elif isinstance(world, dict):
        facts.append("inline world")
    if isinstance(mapping.get("duration"), (int, float)):
        facts.append(f"{mapping['duration']:g} s")
    return ", ".join(facts)


def _entry(kind: str, name: str, path: Path) -> CatalogEntry:
    text = path.read_text(encoding="utf-8")
    mapping = _mapping(text)
    facts = world_facts(mapping) if kind == "world" else scenario_facts(mapping)
    comment = leading_comment(text)
    description = f"{comment} ({facts})" if comment and facts else comment or facts
    return CatalogEntry(kind, name, path, description)


def catalog() -> list[CatalogEntry]:
    """Every built-in world, then every built-in scenario, each sorted by name."""
    entries = [_entry("world", name, path) for name, path in builtin_worlds().items()]
    entries += [_entry("scenario", name, path) for name, path in builtin_scenarios().items()]
    return entries
