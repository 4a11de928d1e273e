"""Errors the CLI turns into a one-line message and exit code 2."""

from __future__ import annotations


class InputError(ValueError):
    """Invalid user input: a config field, a file, a pose or a goal.

    The message is one line naming the offending field and value, e.g.
    ``scenario.yaml: world.obstacles[3].size: expected 3 positive numbers, got [1, -2, 0.5]``.
    """
