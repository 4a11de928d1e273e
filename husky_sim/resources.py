"""The files husky-sim ships: the robot MJCF, the worlds, scenarios, routes, the campus OSM
extract and the trained CNN, found the same way from a source checkout and from a wheel.

The project keeps them in its top-level `assets/` and `worlds/` folders. A wheel maps those
folders into the package at build time (pyproject.toml: `husky_sim._data.assets`,
`husky_sim._data.worlds`), so an installed husky-sim finds them with `importlib.resources`; a
source checkout (an editable install included) reads the folders themselves.

Built-in worlds and scenarios can be named without a path: `obstacle_course`, `campus`,
`obstacle_navigation`. A name that is also a file in the current folder means the file.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

from husky_sim.errors import InputError

_PACKAGE = "husky_sim"
_KINDS = ("assets", "worlds")


def data_dir(kind: str) -> Path:
    """The `assets` or `worlds` folder: packaged in the wheel, else the checkout's."""
    if kind not in _KINDS:
        raise ValueError(f"data_dir: expected one of {_KINDS}, got {kind!r}")
    package_root = Path(str(importlib.resources.files(_PACKAGE)))
    packaged = package_root / "_data" / kind
    if packaged.is_dir():
        return packaged
    checkout = package_root.parent / kind
    if checkout.is_dir():
        return checkout
    raise RuntimeError(
        f"husky-sim: its {kind}/ folder is missing (looked in {packaged} and {checkout}); "
        "reinstall the package"
    )


def worlds_dir() -> Path:
    """Shipped worlds (`*.yaml`, `campus/`), `scenarios/` and `routes/`."""
    return data_dir("worlds")


def assets_dir() -> Path:
    """The robot model (`husky/`) and trained weights (`models/`)."""
    return data_dir("assets")


def builtin_worlds() -> dict[str, Path]:
    """Name -> world YAML of every shipped world, sorted by name."""
    root = worlds_dir()
    worlds = {path.stem: path for path in root.glob("*.yaml")}
    for folder in sorted(root.iterdir()):
        own = folder / f"{folder.name}.yaml"  # a world with files of its own (campus/)
        if folder.is_dir() and own.is_file():
            worlds[folder.name] = own
    return dict(sorted(worlds.items()))


def builtin_scenarios() -> dict[str, Path]:
    """Name -> scenario YAML of every shipped scenario, sorted by name."""
    return {path.stem: path for path in sorted((worlds_dir() / "scenarios").glob("*.yaml"))}


def resolve_world(text: str | Path, field: str = "--world") -> Path:
    """A world YAML path, or the name of a built-in world; InputError naming `field` if neither."""
    return _resolve(text, builtin_worlds(), "world", field)


def resolve_scenario(text: str | Path, field: str = "scenario") -> Path:
    """A scenario YAML path, or the name of a built-in scenario; InputError if neither."""
    return _resolve(text, builtin_scenarios(), "scenario", field)


def _resolve(text: str | Path, builtin: dict[str, Path], kind: str, field: str) -> Path:
    path = Path(text)
    if path.is_file():
        return path
    name = path.stem if path.suffix in (".yaml", ".yml") and path.parent == Path() else str(text)
    if name in builtin:
        return builtin[name]
    if path.exists():
        raise InputError(f"{field}: expected a {kind} YAML file, got the folder {str(text)!r}")
    raise InputError(
        f"{field}: no such file and no built-in {kind} named {str(text)!r} "
        f"(built-in: {', '.join(builtin)})"
    )
