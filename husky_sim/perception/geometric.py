"""Geometric traversability baseline: height steps and slopes in a horizontal grid.

The cloud (sensor frame, z up, metres) is binned into square cells of `cell_size` in x, y. The
lowest point of a cell stands for its ground. A point is traversable when all three hold:

1. step: it lies at most `step_threshold` above the lowest point of its own cell (vertical
   structure inside a cell: walls, trunks, the sides of rocks and cars);
2. slope: its cell's ground differs from every observed one of the 8 neighbouring cells by at
   most tan(max_slope) * distance + `slope_margin` (steep terrain, and the edges of anything
   standing on the ground);
3. clearance: it lies at most `step_threshold + tan(max_slope) * ground_radius` above the lowest
   cell ground within `ground_radius` (the tops of wide obstacles seen without their sides).

Defaults: 0.25 m cells, 0.15 m step (the rise inside one cell on a 20° slope is 0.13 m),
max_slope 20° (the dataset's ground-truth limit), 0.05 m slope margin for range noise, 1.0 m
ground radius. No learning, numpy and scipy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import minimum_filter

from husky_sim.config import constrained
from husky_sim.errors import InputError
from husky_sim.perception.voxels import points_xyz

_MAX_GRID_CELLS = 16_000_000  # 1 km square at 0.25 m; beyond it the dense grid is refused


@dataclass(frozen=True)
class GeometricConfig:
    """Thresholds of the geometric classifier (metres; max_slope in rad, degrees in YAML)."""

    cell_size: float = constrained(0.25, positive=True)  # m
    step_threshold: float = constrained(0.15, positive=True)  # m
    max_slope: float = constrained(math.radians(20.0), unit="deg", min=0.0, max=89.0)  # rad
    slope_margin: float = constrained(0.05, nonnegative=True)  # m
    ground_radius: float = constrained(1.0, positive=True)  # m

    def __post_init__(self) -> None:
        if not 0.0 <= self.max_slope < math.pi / 2:
            raise InputError(f"max_slope: expected an angle in [0, 90) deg, got {self.max_slope}")


class GeometricClassifier:
    """Per-point traversable labels from the grid criteria of the module docstring."""

    def __init__(self, config: GeometricConfig | None = None) -> None:
        self.config = config if config is not None else GeometricConfig()

    def traversable(self, points: np.ndarray) -> np.ndarray:
        """Boolean (N,) traversable flags of a cloud (structured or (N, 3) xyz, sensor frame)."""
        xyz = points_xyz(points).astype(np.float64)
        if xyz.shape[0] == 0:
            return np.zeros(0, dtype=bool)
        if not np.isfinite(xyz).all():
            raise InputError("points: NaN or infinite coordinates (drop them first)")
        config = self.config
        cells = np.floor(xyz[:, :2] / config.cell_size).astype(np.int64)
        origin = cells.min(axis=0) - 1  # a border of empty cells keeps neighbours in range
        cells -= origin
        shape = tuple(int(extent) for extent in cells.max(axis=0) + 2)
        if shape[0] * shape[1] > _MAX_GRID_CELLS:
            span = max(shape) * config.cell_size
            raise InputError(f"points: cloud spans {span:.0f} m, beyond the baseline's grid limit")
        flat = cells[:, 0] * shape[1] + cells[:, 1]
        ground = np.full(shape[0] * shape[1], np.inf)
        np.minimum.at(ground, flat, xyz[:, 2])
        step_ok = xyz[:, 2] - ground[flat] <= config.step_threshold
        slope_ok = self._gentle_cells(ground, shape)[flat]
        clearance_ok = self._clearance(ground, shape, flat, xyz[:, 2])
        return step_ok & slope_ok & clearance_ok

    def classify(self, points: np.ndarray) -> np.ndarray:
        """float32 (N,) scores 1.0 (traversable) or 0.0, the CNN's `classify` contract."""
        return self.traversable(points).astype(np.float32)

    def _gentle_cells(self, ground: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
        """Per cell: no observed neighbour's ground deviates beyond the slope allowance."""
        config = self.config
        occupied = np.flatnonzero(np.isfinite(ground))
        gentle = np.ones(ground.shape[0], dtype=bool)
        slope = math.tan(config.max_slope)
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                if dx == 0 and dy == 0:
                    continue
                neighbour = ground[occupied + dx * shape[1] + dy]
                allowance = slope * config.cell_size * math.hypot(dx, dy) + config.slope_margin
                steep = np.isfinite(neighbour) & (np.abs(ground[occupied] - neighbour) > allowance)
                gentle[occupied[steep]] = False
        return gentle

    def _clearance(
        self, ground: np.ndarray, shape: tuple[int, int], flat: np.ndarray, heights: np.ndarray
    ) -> np.ndarray:
        """Per point: not higher than the clearance above the lowest ground nearby."""
        config = self.config
        reach = max(1, int(round(config.ground_radius / config.cell_size)))
        lowest = minimum_filter(ground.reshape(shape), size=2 * reach + 1, mode="nearest")
        limit = config.step_threshold + math.tan(config.max_slope) * config.ground_radius
        return heights - lowest.reshape(-1)[flat] <= limit


# The baseline tuned for F1 on training worlds (`husky-sim tune-geometric --data
# data/traversability --max-scans 120`, geometric_tuning: 120 scans of the training split of
# the randomised-sensor dataset, rock, box and curb points counted 5 times as in the CNN's
# loss, max_slope held at the label's 20 deg): weighted training F1 0.925, from 0.904 with the
# defaults. It is the comparison the CNN is held to beside the defaults. The defaults stay the
# navigator's: the tuned step (0.25 m) lets curbs and low rocks through, and its 0.5 m ground
# radius calls the middle of a car roof seen without its sides ground (tests/test_geometric.py).
TUNED_GEOMETRIC = GeometricConfig(
    cell_size=0.1, step_threshold=0.25, slope_margin=0.12, ground_radius=0.5
)
