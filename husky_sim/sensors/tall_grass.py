"""Tall grass as a porous layer for the LiDAR: rays partly pass, returns scatter in height.

A tall-grass patch is a box geom of class `tall_grass` (husky_sim.sim.vegetation): its footprint
a rectangle (centre, yaw, half length and width), its height above the local ground the box's
full height. The grass blades are not surfaces: the ray scene leaves the boxes out
(raycast._included_geoms), and each return of a sweep is re-drawn here.

Model (Beer-Lambert): a ray travels through grass over the last L metres before its hard return
p (ground, a rock in the grass, ...). L is the shortest of: the way back up to the grass top
(the local grass height above p over the ray's descent per metre), the way back out of the
footprint (a slab test in the patch frame), and the range itself (a sensor inside the layer).
A blade is met after a free path s drawn from an exponential law of rate
`LidarConfig.grass_extinction_per_m` (1/m); when s < L the return comes from the grass, at
range r - L + s, labelled `tall_grass` and traversable, else the hard return stands. Returns
therefore spread through the layer's height, densest at its top, and some reach the ground.

The local ground is the first axis-aligned heightfield's height under p (bilinear), or, on a
plane world, the bottom of the patch's box. Points are moved along their own sensor-frame ray
(x, y, z scaled with the range), so the ray geometry of each point, motion smear included,
is kept. A ray that returned nothing is not re-drawn (a sensor inside the grass misses blades
on rays into the sky). Only the world position used to find the patch and the ground comes
from the single sensor pose at the sweep's stamp (a smear of at most a few cm).
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np

from husky_sim.sim.semantics import CLASS_IDS, GeomSemantics
from husky_sim.sim.terrain import HeightGrid
from husky_sim.sim.vegetation import grass_patches

_MIN_DESCENT = 1e-3  # per metre of ray: below it a ray runs level through the grass


class TallGrass:
    """The tall-grass patches of a compiled model, and the re-draw of a sweep's returns."""

    def __init__(
        self,
        model: mujoco.MjModel,
        semantics: GeomSemantics,
        extinction_per_m: float,
        reflectivity: float,
    ) -> None:
        self.extinction_per_m = float(extinction_per_m)
        self.reflectivity = float(reflectivity)
        patches = grass_patches(model, semantics)
        self.geom_ids = np.array([patch.geom_id for patch in patches], dtype=np.int32)
        self.centres = np.array([patch.centre[:2] for patch in patches]).reshape(-1, 2)
        yaws = np.array([patch.yaw for patch in patches])
        self.axes = np.stack((np.cos(yaws), np.sin(yaws)), axis=1)  # each patch's x axis
        self.half = np.array([patch.half_extents[:2] for patch in patches]).reshape(-1, 2)
        self.heights = np.array([2.0 * patch.half_extents[2] for patch in patches])
        self.bottoms = np.array([patch.centre[2] - patch.half_extents[2] for patch in patches])
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        self.ground = _terrain(model, data)
        self.label = np.int16(CLASS_IDS["tall_grass"])

    def __bool__(self) -> bool:
        return self.geom_ids.size > 0

    def redraw(
        self,
        points: np.ndarray,
        position: np.ndarray,
        rotation: np.ndarray,
        rng: np.random.Generator,
        min_range_m: float,
    ) -> np.ndarray:
        """The sweep `points` (POINT_DTYPE, sensor frame) with the returns of rays through
        tall grass re-drawn (module docstring); `position`, `rotation`: world-from-sensor at
        the stamp. Draws from `rng` only when some return lies in a patch."""
        if not self or points.size == 0:
            return points
        local = np.stack((points["x"], points["y"], points["z"]), axis=1).astype(np.float64)
        world = local @ rotation.T + position
        ranges = np.linalg.norm(local, axis=1)
        direction = (world - position) / np.maximum(ranges, 1e-9)[:, None]
        inside = np.full(points.size, -1, dtype=np.int64)
        through = np.zeros(points.size)
        for patch in range(self.geom_ids.size):
            length = self._path_in_patch(patch, world, direction, ranges)
            better = length > through
            inside[better] = patch
            through[better] = length[better]
        candidates = np.flatnonzero(through > 0.0)
        if candidates.size == 0:
            return points
        free_path = rng.exponential(1.0 / self.extinction_per_m, candidates.size)
        caught = free_path < through[candidates]
        rows = candidates[caught]
        new_range = ranges[rows] - through[rows] + free_path[caught]
        out = points.copy()
        scale = (new_range / np.maximum(ranges[rows], 1e-9)).astype(np.float32)
        for name in ("x", "y", "z", "range"):
            out[name][rows] *= scale
        out["label"][rows] = self.label
        out["traversable"][rows] = True
        out["geom"][rows] = self.geom_ids[inside[rows]]
        out["intensity"][rows] = np.float32(self.reflectivity)
        keep = np.ones(points.size, dtype=bool)
        keep[rows[new_range < min_range_m]] = False
        return out if keep.all() else out[keep]

    def _path_in_patch(
        self, patch: int, world: np.ndarray, direction: np.ndarray, ranges: np.ndarray
    ) -> np.ndarray:
        """Metres of each ray inside patch `patch` just before its return (0 when the return
        is outside the patch or above its grass)."""
        axis = self.axes[patch]
        normal = np.array([-axis[1], axis[0]])
        offset = world[:, :2] - self.centres[patch]
        along, across = offset @ axis, offset @ normal
        half_length, half_width = self.half[patch]
        result = np.zeros(world.shape[0])
        inside = np.flatnonzero((np.abs(along) < half_length) & (np.abs(across) < half_width))
        if inside.size == 0:
            return result
        x, y, z = world[inside, 0], world[inside, 1], world[inside, 2]
        ground = self.ground.at(x, y) if self.ground is not None else self.bottoms[patch]
        below_top = ground + self.heights[patch] - z
        hit = below_top > 0.0
        inside, below_top = inside[hit], below_top[hit]
        if inside.size == 0:
            return result
        back = -direction[inside]
        rise = back[:, 2]  # the way back climbs this much per metre (the ray's descent)
        to_top = np.where(rise > _MIN_DESCENT, below_top / np.maximum(rise, _MIN_DESCENT), np.inf)
        to_edge = np.minimum(
            _slab_exit(along[inside], back[:, :2] @ axis, half_length),
            _slab_exit(across[inside], back[:, :2] @ normal, half_width),
        )
        result[inside] = np.minimum(np.minimum(to_top, to_edge), ranges[inside])
        return result


def _slab_exit(start: np.ndarray, velocity: np.ndarray, half: float) -> np.ndarray:
    """Distance along a ray from `start` (inside |s| < half) with `velocity` (per metre) to the
    slab's boundary (inf for a ray parallel to it)."""
    limit = np.where(velocity > 0.0, half - start, -half - start)
    with np.errstate(divide="ignore", invalid="ignore"):
        distance = np.where(np.abs(velocity) > 1e-12, limit / velocity, np.inf)
    return np.maximum(distance, 0.0)


def _terrain(model: mujoco.MjModel, data: mujoco.MjData) -> _Ground | None:
    """The first level heightfield's world heights (raycast.level_heightfields); None on a
    plane world."""
    from husky_sim.sensors.raycast import level_heightfields

    for terrain in level_heightfields(model, data):
        grid = HeightGrid(terrain.heights + terrain.centre[2], *terrain.half)
        return _Ground(grid, (float(terrain.centre[0]), float(terrain.centre[1])))
    return None


class _Ground(NamedTuple):
    """A heightfield's world heights, centred on `centre` (x, y) m."""

    grid: HeightGrid
    centre: tuple[float, float]

    def at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Bilinear height (m) at world x, y (clamped to the grid)."""
        return self.grid.height_at(x - self.centre[0], y - self.centre[1])
