"""The open-loop policy: a schedule of Twist commands, each row held until the next row's time.

Used by `husky-sim drive` and by `husky-sim run` for a scenario without a mission. Pure: it
reads only the observation's time. The run lasts the scenario's duration (or until a
collision); running to the end is a success (`schedule complete`).
"""

from __future__ import annotations

from typing import Any

from husky_sim.policy import Action, BasePolicy, Observation, PolicyContext
from husky_sim.scenario import command_at
from husky_sim.types import Twist


class OpenLoopPolicy(BasePolicy):
    """commands: rows (t s, v m/s, w rad/s); None takes the scenario's `commands` at reset."""

    def __init__(self, commands: tuple[tuple[float, ...], ...] | None = None) -> None:
        self.commands = commands
        self._schedule: tuple[tuple[float, ...], ...] = commands or ()

    def reset(self, context: PolicyContext) -> None:
        super().reset(context)
        self._schedule = self.commands if self.commands is not None else context.scenario.commands

    def act(self, observation: Observation) -> Action:
        v, w = command_at(self._schedule, observation.t)
        return Action(Twist(v, w))

    def wants(self, sensor: str, t: float) -> bool:
        return False  # it reads no sensor: on-demand ones are cast only for observers

    def outcome(self) -> dict[str, Any]:
        return {"success": True, "reason": "schedule complete"}  # applies to a timeout only
