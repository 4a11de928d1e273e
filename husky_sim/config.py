"""Typed, validated configuration: frozen dataclasses built from YAML with field-precise errors.

Every section of a scenario is a frozen dataclass. `from_mapping` turns a parsed YAML mapping
into one, checking every field against its type hint and its `metadata` constraints, and raises
`InputError` with one line naming the file, the dotted field path and the offending value:

    scenario.yaml: world.obstacles[3].size: expected 3 positive numbers, got [1, -2, 0.5]

Field constraints live next to the field, in `dataclasses.field(metadata=...)`:
    positive=True      number > 0 (every element, for tuples)
    nonnegative=True   number >= 0
    min=, max=         inclusive bounds
    choices=(...)      allowed strings
    length=N           exact tuple length
    unit="deg"         YAML value in degrees, stored in radians
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from pathlib import Path
from typing import Any, Literal, TypeVar, Union, get_args, get_origin, get_type_hints

import yaml

from husky_sim.errors import InputError

T = TypeVar("T")


def constrained(default: Any = dataclasses.MISSING, **metadata: Any) -> Any:
    """A dataclass field with validation metadata (see module docstring)."""
    if isinstance(default, (list, dict, set)):
        raise TypeError("mutable defaults are not allowed; use a tuple")
    return dataclasses.field(default=default, metadata=metadata)


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Parse a YAML file into a mapping; malformed YAML or a non-mapping is an InputError."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    try:
        with path.open(encoding="utf-8") as handle:
            document = yaml.safe_load(handle)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        raise InputError(f"{path}: malformed YAML{where}: {problem}") from None
    # An empty file is not "all defaults": a scenario that names nothing would run a default
    # schedule and overwrite the outputs of a real one.
    if document is None or document == {}:
        raise InputError(f"{path}: empty file: expected a mapping of settings at the top level")
    if not isinstance(document, dict):
        raise InputError(f"{path}: expected a mapping at the top level, got {_show(document)}")
    return document


def from_mapping(cls: type[T], mapping: Any, where: str = "", source: str = "") -> T:
    """Build the frozen dataclass `cls` from a parsed mapping, validating every field.

    `where` is the dotted path of this section (for messages); `source` the file name.
    """
    prefix = f"{source}: " if source else ""
    try:
        return _build_dataclass(cls, mapping, where)
    except _FieldError as error:
        raise InputError(f"{prefix}{error.path}: {error.message}") from None


class _FieldError(Exception):
    def __init__(self, path: str, message: str) -> None:
        super().__init__(f"{path}: {message}")
        self.path = path
        self.message = message


def _show(value: Any) -> str:
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_show(item) for item in value) + "]"
    if isinstance(value, dict):
        return "a mapping"
    if value is None:
        return "null"
    return str(value)


def _join(where: str, name: str) -> str:
    return f"{where}.{name}" if where else name


def _build_dataclass(cls: type, mapping: Any, where: str) -> Any:
    if mapping is None:
        mapping = {}
    if not isinstance(mapping, dict):
        raise _FieldError(where or "<root>", f"expected a mapping, got {_show(mapping)}")
    hints = get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    for key in mapping:
        if key not in fields:
            known = ", ".join(sorted(fields))
            raise _FieldError(_join(where, str(key)), f"unknown key (known: {known})")
    values = {}
    for name, spec in fields.items():
        path = _join(where, name)
        if name not in mapping:
            if spec.default is dataclasses.MISSING and spec.default_factory is dataclasses.MISSING:
                raise _FieldError(path, "required field is missing")
            continue
        values[name] = _convert(hints[name], mapping[name], path, spec.metadata)
    try:
        return cls(**values)
    except InputError as error:
        # __post_init__ messages start with the field path relative to this section.
        relative, _, message = str(error).partition(": ")
        raise _FieldError(_join(where, relative), message) from None


def _convert(hint: Any, value: Any, path: str, metadata: typing.Mapping[str, Any]) -> Any:
    origin = get_origin(hint)
    args = get_args(hint)
    if origin in (Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        options = [arg for arg in args if arg is not type(None)]
        errors: list[_FieldError] = []
        for option in options:
            try:
                return _convert(option, value, path, metadata)
            except _FieldError as error:
                errors.append(error)
        raise errors[0]
    if origin is Literal:
        if value not in args:
            allowed = ", ".join(repr(arg) for arg in args)
            raise _FieldError(path, f"expected one of {allowed}, got {_show(value)}")
        return value
    if dataclasses.is_dataclass(hint):
        if isinstance(value, hint):  # already built (e.g. a section loaded from its own file)
            return value
        return _build_dataclass(hint, value, path)
    if origin is tuple:
        return _convert_tuple(args, value, path, metadata)
    if hint is bool:
        if not isinstance(value, bool):
            raise _FieldError(path, f"expected true or false, got {_show(value)}")
        return value
    if hint in (int, float):
        return _convert_number(hint, value, path, metadata)
    if hint is str:
        if not isinstance(value, str):
            raise _FieldError(path, f"expected a string, got {_show(value)}")
        choices = metadata.get("choices")
        if choices and value not in choices:
            raise _FieldError(path, f"expected one of {', '.join(choices)}, got {_show(value)}")
        return value
    if hint is Any:
        return value
    raise TypeError(f"unsupported config type {hint!r} at {path}")


def _number_ok(value: Any, integer: bool) -> bool:
    if isinstance(value, bool):
        return False
    if integer:
        return isinstance(value, int)
    return isinstance(value, (int, float))


def _describe_constraint(integer: bool, metadata: typing.Mapping[str, Any]) -> str:
    kind = "integer" if integer else "number"
    if metadata.get("positive"):
        return f"a positive {kind}"
    if metadata.get("nonnegative"):
        return f"a non-negative {kind}"
    low, high = metadata.get("min"), metadata.get("max")
    if low is not None and high is not None:
        return f"a {kind} in [{low}, {high}]"
    if low is not None:
        return f"a {kind} >= {low}"
    if high is not None:
        return f"a {kind} <= {high}"
    return f"a finite {kind}"


def _check_number(value: Any, integer: bool, metadata: typing.Mapping[str, Any]) -> bool:
    if not _number_ok(value, integer) or not math.isfinite(value):
        return False
    if metadata.get("positive") and not value > 0:
        return False
    if metadata.get("nonnegative") and not value >= 0:
        return False
    if metadata.get("min") is not None and value < metadata["min"]:
        return False
    return not (metadata.get("max") is not None and value > metadata["max"])


def _convert_number(
    hint: type, value: Any, path: str, metadata: typing.Mapping[str, Any]
) -> int | float:
    integer = hint is int
    if not _check_number(value, integer, metadata):
        raise _FieldError(
            path, f"expected {_describe_constraint(integer, metadata)}, got {_show(value)}"
        )
    if integer:
        return int(value)
    return math.radians(value) if metadata.get("unit") == "deg" else float(value)


def _convert_tuple(args: tuple, value: Any, path: str, metadata: typing.Mapping[str, Any]) -> tuple:
    if not isinstance(value, (list, tuple)):
        raise _FieldError(path, f"expected a list, got {_show(value)}")
    variadic = len(args) == 2 and args[1] is Ellipsis
    length = metadata.get("length") if variadic else len(args)
    element_hints = [args[0]] * len(value) if variadic else list(args)
    numeric = all(h in (int, float) for h in element_hints) and element_hints
    if numeric and (length is None or len(value) == length):
        if all(_check_number(item, element_hints[0] is int, metadata) for item in value):
            return tuple(
                _convert_number(h, item, path, metadata)
                for h, item in zip(element_hints, value, strict=True)
            )
    if numeric:
        count = f"{length} " if length is not None else ""
        plural = "s" if length != 1 else ""
        described = _describe_constraint(element_hints[0] is int, metadata)
        described = described.replace("a ", "", 1).replace("an ", "", 1)
        raise _FieldError(path, f"expected {count}{described}{plural}, got {_show(value)}")
    if length is not None and len(value) != length:
        raise _FieldError(path, f"expected {length} items, got {len(value)}")
    return tuple(
        _convert(h, item, f"{path}[{index}]", {})
        for index, (h, item) in enumerate(zip(element_hints, value, strict=True))
    )
