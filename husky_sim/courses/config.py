"""The `course` section and the difficulty levels of the procedural navigation courses.

A course is drawn from `seed` and this section alone (husky_sim.courses.generator): the same
section gives the same course, byte for byte. A difficulty level sets what is placed on the
legs (which obstacle kinds, how many per leg, how narrow the gaps), the ground (flat or fractal,
how rough) and how much clutter is scattered around the route.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from husky_sim.config import constrained
from husky_sim.errors import InputError

DIFFICULTIES = ("easy", "medium", "hard")

# Obstacle kinds a feature on a leg can be (husky_sim.courses.features places each).
FEATURE_KINDS = (
    "rock",  # one rock on the leg line
    "box",  # one crate on the leg line
    "wall",  # a wall across the leg
    "hiding_wall",  # a wall across the leg just before its waypoint, hiding it
    "u_trap",  # three walls open toward the robot: a local minimum on the leg
    "tree_row",  # trees in a row across the leg, gaps between trunks the robot fits through
    "tree_stand",  # a dense stand of trees on the leg
    "car_row",  # parked cars in a row across or along the leg
    "narrow_gap",  # two walls or crates across the leg, a gap just wider than the robot
    "goal_by_obstacle",  # an obstacle 0.6-1.0 m beside the leg's waypoint
)


@dataclass(frozen=True)
class Difficulty:
    """What one difficulty level puts in a course.

    features_per_leg: (min, max) features drawn per leg; kinds: the feature kinds drawn from;
    gap_clearance_m: (min, max) free width of a narrow gap beyond the robot's width (m);
    terrain_amplitude_m: (min, max) peak-to-peak height of fractal ground (0, 0: flat);
    terrain_roughness: (min, max) spectral exponent of the fractal (higher: smoother);
    clutter: obstacles scattered around the route; clutter_corridor_m: how far (m) clutter
    stays from the route's legs.
    """

    features_per_leg: tuple[int, int]
    kinds: tuple[str, ...]
    gap_clearance_m: tuple[float, float]
    terrain_amplitude_m: tuple[float, float]
    terrain_roughness: tuple[float, float]
    clutter: int
    clutter_corridor_m: float

    @property
    def flat(self) -> bool:
        """Whether the ground is a plane (no fractal amplitude)."""
        return self.terrain_amplitude_m[1] <= 0.0


DIFFICULTY_LEVELS: dict[str, Difficulty] = {
    "easy": Difficulty(
        features_per_leg=(1, 1),
        kinds=("rock", "box", "wall", "tree_row"),
        gap_clearance_m=(1.0, 1.2),
        terrain_amplitude_m=(0.0, 0.0),
        terrain_roughness=(2.2, 2.2),
        clutter=8,
        clutter_corridor_m=3.0,
    ),
    "medium": Difficulty(
        features_per_leg=(1, 2),
        kinds=FEATURE_KINDS,
        gap_clearance_m=(0.8, 1.2),
        terrain_amplitude_m=(0.1, 0.3),
        terrain_roughness=(2.2, 2.8),
        clutter=20,
        clutter_corridor_m=1.5,
    ),
    "hard": Difficulty(
        features_per_leg=(2, 3),
        kinds=FEATURE_KINDS,
        gap_clearance_m=(0.8, 0.95),
        terrain_amplitude_m=(0.25, 0.45),
        terrain_roughness=(2.0, 2.4),
        clutter=40,
        clutter_corridor_m=0.9,
    ),
}


@dataclass(frozen=True)
class CourseConfig:
    """The `course` section: which course (seed, difficulty), its route and its world.

    waypoints: the route's K waypoints after the start (K legs); size: the square world (m, x
    and y, centred on the origin); leg_length_m: (min, max) straight length of a leg (m);
    max_attempts: seeded re-draws before an unsolvable course is an error; resolution: cell
    size (m) of the ground-truth occupancy the solvability check runs on; duration_base_s and
    duration_per_m_s: a scenario's duration, base + per metre of the route's shortest path.
    """

    seed: int = constrained(0, nonnegative=True)
    difficulty: str = constrained("medium", choices=DIFFICULTIES)
    waypoints: int = constrained(6, positive=True)
    size: tuple[float, ...] = constrained((50.0, 50.0), length=2, min=20.0)
    leg_length_m: tuple[float, ...] = constrained((8.0, 14.0), length=2, min=6.0)
    max_attempts: int = constrained(20, positive=True)
    resolution: float = constrained(0.1, min=0.02, max=0.25)
    duration_base_s: float = constrained(60.0, positive=True)
    duration_per_m_s: float = constrained(12.0, positive=True)

    def __post_init__(self) -> None:
        # The same checks as from_mapping's, for a section built in code.
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(f"seed: expected a non-negative integer, got {self.seed!r}")
        if self.difficulty not in DIFFICULTIES:
            raise InputError(
                f"difficulty: expected one of {', '.join(DIFFICULTIES)}, got {self.difficulty!r}"
            )
        if isinstance(self.waypoints, bool) or not isinstance(self.waypoints, int):
            raise InputError(f"waypoints: expected a positive integer, got {self.waypoints!r}")
        if self.waypoints < 1:
            raise InputError(f"waypoints: expected a positive integer, got {self.waypoints}")
        shortest, longest = self.leg_length_m
        if not (math.isfinite(longest) and shortest <= longest):
            raise InputError(
                f"leg_length_m: expected [min, max] with min <= max, got {list(self.leg_length_m)}"
            )
        if longest > 0.5 * min(self.size):
            raise InputError(
                f"leg_length_m: expected legs at most half the world ({0.5 * min(self.size):g} "
                f"m), got {list(self.leg_length_m)}"
            )

    @property
    def level(self) -> Difficulty:
        """The difficulty level's settings."""
        return DIFFICULTY_LEVELS[self.difficulty]
