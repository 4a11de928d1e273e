"""Settings of the local planner (RRT, path smoothing, blind-zone rings), importable alone.

Only the standard library and husky_sim.config / errors: a scenario's `navigator` section loads
and is checked without numba, scipy or the planners themselves. husky_sim.planning.rrt,
.smoothing and .blind_zone re-export their class from here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from husky_sim.config import constrained
from husky_sim.errors import InputError


@dataclass(frozen=True)
class RrtConfig:
    """RRT parameters; lengths in metres. Defaults are the thesis' (epsilon 0.4, 1000 nodes)."""

    epsilon: float = constrained(0.4, positive=True)  # max step and support radius
    robot_radius: float = constrained(1.0, positive=True)  # 0.5 m robot + 0.5 m margin
    max_nodes: int = constrained(1000, min=2)
    max_iterations: int = constrained(5000, min=1)  # extension attempts, failed ones included
    goal_bias: float = constrained(0.1, min=0.0, max=1.0)
    mode: Literal["rrt", "connect"] = constrained("rrt")
    connect_to_goal: bool = constrained(True)  # try new node -> goal after every extension
    goal_tolerance: float = constrained(0.3, positive=True)
    edge_resolution: float = constrained(0.1, positive=True)
    grid_resolution: float = constrained(0.2, positive=True)
    obstacle_voxel: float = constrained(0.05, positive=True)

    def __post_init__(self) -> None:
        if self.edge_resolution > min(self.epsilon, self.robot_radius / 4):
            raise InputError(
                f"edge_resolution: expected at most min(epsilon, robot_radius / 4) = "
                f"{min(self.epsilon, self.robot_radius / 4)}, got {self.edge_resolution}"
            )


@dataclass(frozen=True)
class SmoothingConfig:
    """Smoothing parameters; lengths in metres."""

    shortcut: bool = constrained(True)
    spline: bool = constrained(True)
    spacing: float = constrained(0.2, positive=True)  # resampling step of the output
    tolerance: float = constrained(0.1, positive=True)  # RMS deviation allowed to the spline
    repair_rounds: int = constrained(4, min=0)  # widenings of a replaced stretch before giving up


@dataclass(frozen=True)
class BlindZoneConfig:
    """Ring fill around the robot; lengths in metres."""

    spacing: float = constrained(0.3, positive=True)  # between rings and between ring points
    max_radius: float = constrained(3.5, positive=True)  # never fill beyond this
    sectors: int = constrained(36, min=1)  # angular sectors, each with its own reach
    ground_neighbours: int = constrained(32, min=1)  # returns averaged for the ring height
