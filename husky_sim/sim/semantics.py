"""Semantic classes of world geoms: the ground truth shared by sensors and scorers.

Every geom of a composed world carries a class id and a traversable flag. LiDAR returns carry
the class of the geom they hit; the traversability dataset and the collision counter read the
same table.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Order fixes the integer ids written into point clouds and datasets: append, never reorder.
CLASS_NAMES: tuple[str, ...] = (
    "unknown",
    "ground",
    "road",
    "grass",
    "wall",
    "building",
    "tree",
    "car",
    "rock",
    "box",
    "robot",
    "bush",
    "hedge",
    "tall_grass",
    "curb",
    "ditch",  # an invisible, contact-free marker of a ditch's footprint (vegetation.py)
)
CLASS_IDS: dict[str, int] = {name: index for index, name in enumerate(CLASS_NAMES)}
GROUND_CLASSES: frozenset[str] = frozenset({"ground", "road", "grass"})
OBSTACLE_CLASSES: frozenset[str] = frozenset(
    {"wall", "building", "tree", "car", "rock", "box", "bush", "hedge", "curb"}
)
# Classes the robot may drive on or through: the ground, and tall grass (porous, no contacts;
# the dataset labels it traversable by this flag).
TRAVERSABLE_CLASSES: frozenset[str] = GROUND_CLASSES | {"tall_grass"}

# Display colours (RGB 0-255) per class, used by rerun and the figures.
CLASS_COLORS: dict[str, tuple[int, int, int]] = {
    "unknown": (128, 128, 128),
    "ground": (150, 130, 100),
    "road": (90, 90, 95),
    "grass": (80, 150, 60),
    "wall": (190, 170, 150),
    "building": (200, 120, 90),
    "tree": (40, 100, 30),
    "car": (200, 40, 40),
    "rock": (120, 110, 100),
    "box": (210, 170, 60),
    "robot": (240, 200, 0),
    "bush": (60, 120, 45),
    "hedge": (35, 85, 35),
    "tall_grass": (150, 190, 70),
    "curb": (175, 175, 165),
    "ditch": (110, 80, 50),
}


# RGB uint8 colour per class id, for indexing with an array of ids.
CLASS_PALETTE: np.ndarray = np.array([CLASS_COLORS[name] for name in CLASS_NAMES], dtype=np.uint8)


def class_id(name: str) -> int:
    """Integer id of a class name; raises KeyError for an unknown class."""
    return CLASS_IDS[name]


@dataclass(frozen=True)
class GeomSemantics:
    """Per-geom class ids and traversable flags of a compiled model, indexed by geom id."""

    class_id: np.ndarray  # int16, shape (ngeom,)
    traversable: np.ndarray  # bool, shape (ngeom,)

    @property
    def is_robot(self) -> np.ndarray:
        """Bool mask of geoms that belong to the robot."""
        return self.class_id == CLASS_IDS["robot"]

    @property
    def is_obstacle(self) -> np.ndarray:
        """Bool mask of geoms whose contact with the robot counts as a collision."""
        obstacle_ids = [CLASS_IDS[name] for name in OBSTACLE_CLASSES]
        return np.isin(self.class_id, obstacle_ids)

    def class_name(self, geom_id: int) -> str:
        """Class name of one geom."""
        return CLASS_NAMES[int(self.class_id[geom_id])]

    def color_of(self, class_ids: np.ndarray) -> np.ndarray:
        """RGB uint8 colours, shape (N, 3), for an array of class ids."""
        return CLASS_PALETTE[np.asarray(class_ids, dtype=np.int64)]
