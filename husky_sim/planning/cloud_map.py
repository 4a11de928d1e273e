"""CloudMap: is a ground-plane point safe and on seen ground? Built once per plan.

A point p = (x, y) in the world frame (metres) is *valid* when
  - support:   a traversable point lies within `support_radius` of p (xy distance), and
  - clearance: no obstacle point lies within `robot_radius` of p (xy distance).
z is ignored: both clouds are projected onto the ground plane. A segment is valid when its
samples, at most `edge_resolution` apart, are.

The map rasterises both clouds on a grid (`grid_resolution`, 0.2 m) with one Euclidean distance
transform per cloud. Each cell gets a sound code (surely valid, surely invalid, or unsure); a
point in an unsure cell is settled by its own offset and a witness point, then by an exact scan
of the neighbouring cells. The queries are compiled loops (planning/map_kernels.py): a KD-tree
call costs 20-50 us here (scipy 1.17), far too much for the thousands of small queries of one
RRT plan. Answers equal plain KD-tree queries on the downsampled clouds (tests/test_rrt.py
checks this); only the time differs. `clearance` (exact distances) uses a KD-tree.

Downsampling (it changes the inputs, so it is stated here):
  - traversable: one actual point per 0.2 m grid cell (no support is ever invented);
  - obstacles: the centres of the occupied `obstacle_voxel` cells (0.05 m). A raw point lies
    within obstacle_voxel / sqrt(2) of its centre, so the clearance test uses obstacle_radius =
    robot_radius + obstacle_voxel / sqrt(2) + edge_resolution**2 / (8 robot_radius) (the last
    term covers the sliver between two samples): along a valid segment every raw
    obstacle point stays farther than robot_radius, everywhere, not only at the samples.

The start gets its own rule (`StartRule`): support is waived within support_radius of it (the
robot stands on the ground it cannot see), and a start already inside the obstacle margin may
only move away: within robot_radius of it a point is clear when it is no closer to an obstacle
than the start itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from husky_sim.errors import InputError
from husky_sim.planning import map_kernels

# Cell codes (bit flags, map_kernels.py): BLOCKED surely within the obstacle radius, UNSUPPORTED
# surely no traversable point within the support radius, the UNSURE ones undecided by the cell.
BLOCKED, CLEARANCE_UNSURE = map_kernels.BLOCKED, map_kernels.CLEARANCE_UNSURE
UNSUPPORTED, SUPPORT_UNSURE = map_kernels.UNSUPPORTED, map_kernels.SUPPORT_UNSURE
Point = tuple[float, float] | np.ndarray  # world xy, m
INCLUDE_LIMIT = 10.0  # m: start/goal farther than this beyond the clouds' box stay off the grid


@dataclass(frozen=True)
class StartRule:
    """The start's exceptions (see the module docstring), world xy in metres."""

    center: tuple[float, float]
    support_radius: float  # support waived within this distance
    escape_radius: float  # the relaxed clearance applies within this distance ...
    clearance: float | None  # ... when the start is inside the margin (its clearance), else None

    @cached_property
    def kernel_fields(self) -> tuple:
        """tuple(start_test(self)), built once per rule (queries pass it on every call)."""
        return tuple(start_test(self))


def check_cloud(points: object, name: str, allow_empty: bool) -> np.ndarray:
    """Validate an (N, 2) or (N, 3) cloud; the float64 array, not copied when it is one."""
    array = np.asarray(points, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] < 2:
        raise InputError(f"{name}: expected an (N, 3) array of points, got shape {array.shape}")
    if len(array) == 0 and not allow_empty:
        raise InputError(f"{name}: empty cloud, need at least one point")
    if not np.isfinite(array).all():  # the per-row count only on failure: axis=1 is slow
        bad = int(np.count_nonzero(~np.isfinite(array).all(axis=1)))
        raise InputError(f"{name}: {bad} point(s) with NaN or infinite coordinates")
    return array


def as_point(point: object, name: str) -> np.ndarray:
    """Validate an (x, y) or (x, y, z) point and return its xy as float64 (2,)."""
    array = np.asarray(point, dtype=np.float64).reshape(-1)
    if array.size not in (2, 3) or not np.isfinite(array).all():
        raise InputError(f"{name}: expected finite (x, y) in metres, got {array.tolist()}")
    return array[:2].copy()


class CloudMap:
    """Ground-plane validity over a traversable and an obstacle cloud (world frame, metres)."""

    def __init__(
        self,
        traversable: np.ndarray,
        obstacles: np.ndarray,
        *,
        support_radius: float,
        robot_radius: float,
        edge_resolution: float = 0.1,
        grid_resolution: float = 0.2,
        obstacle_voxel: float = 0.05,
        include: tuple[np.ndarray, ...] = (),
    ) -> None:
        """`include`: xy points (start, goal) the grid should cover, up to INCLUDE_LIMIT away."""
        traversable_xy = check_cloud(traversable, "traversable", allow_empty=False)[:, :2]
        obstacle_xy = check_cloud(obstacles, "obstacles", allow_empty=True)[:, :2]
        self.support_radius, self.robot_radius = float(support_radius), float(robot_radius)
        self.edge_resolution, self.resolution = float(edge_resolution), float(grid_resolution)
        self.obstacle_radius = (
            robot_radius + obstacle_voxel / math.sqrt(2.0) + edge_resolution**2 / (8 * robot_radius)
        )
        self.inverse_resolution = 1.0 / self.resolution
        self.half_diagonal = self.resolution / math.sqrt(2.0)
        x, y = traversable_xy[:, 0], traversable_xy[:, 1]  # per column: axis=0 is slow
        low, high = np.array([x.min(), y.min()]), np.array([x.max(), y.max()])
        cloud_low, cloud_high = low - INCLUDE_LIMIT, high + INCLUDE_LIMIT
        for point in include:
            point = np.minimum(np.maximum(point, cloud_low), cloud_high)
            low, high = np.minimum(low, point), np.maximum(high, point)
        margin = self.support_radius + self.obstacle_radius + 2 * self.resolution
        self.origin = low - margin
        extent = high + margin - self.origin
        self.shape = (int(extent[1] / self.resolution) + 1, int(extent[0] / self.resolution) + 1)
        self.traversable_points = self._representatives(traversable_xy)
        self.obstacle_voxel = float(obstacle_voxel)
        self.obstacle_points = self._voxel_centres(obstacle_xy, obstacle_voxel)
        self._classify_cells()
        self._build_grid()

    # ---- building -------------------------------------------------------------------------

    def _cells(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Grid (row, column) of each point; may fall outside the grid."""
        scaled = (points - self.origin) * self.inverse_resolution
        return np.floor(scaled[:, 1]).astype(np.intp), np.floor(scaled[:, 0]).astype(np.intp)

    def _representatives(self, points: np.ndarray) -> np.ndarray:
        """One actual traversable point per occupied cell, in cell order; also kept per cell."""
        # All points lie inside the grid (it spans their box), so truncation is the floor.
        rows = ((points[:, 1] - self.origin[1]) * self.inverse_resolution).astype(np.intp)
        columns = ((points[:, 0] - self.origin[0]) * self.inverse_resolution).astype(np.intp)
        representative = np.full(self.shape[0] * self.shape[1], -1, dtype=np.intp)
        representative[rows * self.shape[1] + columns] = np.arange(len(points))
        occupied = representative >= 0
        self.cell_support = np.full((len(representative), 2), np.inf)
        self.cell_support[occupied] = points[representative[occupied]]
        return self.cell_support[occupied]

    def _voxel_centres(self, points: np.ndarray, voxel: float) -> np.ndarray:
        """Centres of the occupied voxel cells over the grid's area (obstacles beyond dropped)."""
        shape = (
            int(self.shape[0] * self.resolution / voxel),
            int(self.shape[1] * self.resolution / voxel),
        )
        scaled_x = (points[:, 0] - self.origin[0]) / voxel
        scaled_y = (points[:, 1] - self.origin[1]) / voxel
        keep = (scaled_x >= 0) & (scaled_x < shape[1]) & (scaled_y >= 0) & (scaled_y < shape[0])
        rows, columns = scaled_y[keep].astype(np.intp), scaled_x[keep].astype(np.intp)
        occupied = np.zeros(shape[0] * shape[1], dtype=bool)
        occupied[rows * shape[1] + columns] = True
        cells = np.flatnonzero(occupied)
        return self.origin + (np.column_stack([cells % shape[1], cells // shape[1]]) + 0.5) * voxel

    def _bounds(self, points: np.ndarray, radius: float) -> tuple[np.ndarray, ...]:
        """Per cell: surely within `radius` of a point, surely beyond it, the distance from the
        cell centre to the nearest occupied cell centre, and an actual point of that cell."""
        rows, columns = self._cells(points)
        occupied = np.zeros(self.shape, dtype=bool)
        occupied[rows, columns] = True
        witness = np.full((*self.shape, 2), np.inf)
        witness[rows, columns] = points
        if len(points) == 0:
            return occupied, ~occupied, np.full(self.shape, np.inf), witness
        distance, (near_rows, near_columns) = ndimage.distance_transform_edt(
            ~occupied, sampling=self.resolution, return_indices=True
        )
        witness = witness[near_rows, near_columns]
        half = self.resolution / 2
        centre_x = self.origin[0] + (np.arange(self.shape[1]) + 0.5) * self.resolution
        centre_y = self.origin[1] + (np.arange(self.shape[0]) + 0.5) * self.resolution
        # The cell corner farthest from the witness bounds the distance from above.
        far_x = np.abs(witness[..., 0] - centre_x[None, :]) + half
        far_y = np.abs(witness[..., 1] - centre_y[:, None]) + half
        surely_within = far_x**2 + far_y**2 <= radius**2
        # The query and the nearest point each sit within half a diagonal of their cell centres.
        surely_beyond = distance - 2 * self.half_diagonal > radius
        return surely_within, surely_beyond, distance, witness

    def _classify_cells(self) -> None:
        blocked, clear, distance, witness = self._bounds(self.obstacle_points, self.obstacle_radius)
        self.obstacle_distance, self.obstacle_witness = distance.reshape(-1), witness.reshape(-1, 2)
        supported, unsupported, distance, witness = self._bounds(
            self.traversable_points, self.support_radius
        )
        self.support_distance, self.support_witness = distance.reshape(-1), witness.reshape(-1, 2)
        codes = np.zeros(self.shape, dtype=np.uint8)
        codes[blocked] |= BLOCKED
        codes[~blocked & ~clear] |= CLEARANCE_UNSURE
        codes[unsupported] |= UNSUPPORTED
        codes[~supported & ~unsupported] |= SUPPORT_UNSURE
        # Points beyond the grid read as its border cells: make those invalid outright.
        for border in (codes[0], codes[-1], codes[:, 0], codes[:, -1]):
            border[:] = BLOCKED | UNSUPPORTED
        self.codes = codes.reshape(-1)

    def _build_grid(self) -> None:
        """The MapGrid the compiled queries read (planning/map_kernels.py), obstacle points
        included cell by cell (sorted by grid cell, with each cell's first index)."""
        rows, columns = self._cells(self.obstacle_points)
        rows = np.clip(rows, 0, self.shape[0] - 1)
        columns = np.clip(columns, 0, self.shape[1] - 1)
        cells = rows * self.shape[1] + columns
        order = np.argsort(cells, kind="stable")
        counts = np.bincount(cells, minlength=self.shape[0] * self.shape[1])
        cell_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        self.grid = map_kernels.MapGrid(
            codes=self.codes,
            rows=int(self.shape[0]),
            columns=int(self.shape[1]),
            origin_x=float(self.origin[0]),
            origin_y=float(self.origin[1]),
            inverse_resolution=float(self.inverse_resolution),
            resolution=float(self.resolution),
            half_diagonal=float(self.half_diagonal),
            obstacle_witness=np.ascontiguousarray(self.obstacle_witness),
            obstacle_distance=np.ascontiguousarray(self.obstacle_distance),
            support_witness=np.ascontiguousarray(self.support_witness),
            support_distance=np.ascontiguousarray(self.support_distance),
            cell_support=np.ascontiguousarray(self.cell_support),
            obstacle_radius=float(self.obstacle_radius),
            support_radius=float(self.support_radius),
            obstacle_points=np.ascontiguousarray(
                self.obstacle_points[order].reshape(-1, 2), dtype=np.float64
            ),
            obstacle_cell_start=cell_start,
        )
        self.grid_fields = tuple(self.grid)  # as the kernels' entry points take it

    @cached_property
    def obstacle_tree(self) -> cKDTree | None:
        """KD-tree of the obstacle points (xy), or None without obstacles."""
        if len(self.obstacle_points) == 0:
            return None
        return cKDTree(self.obstacle_points, balanced_tree=False, compact_nodes=False)

    # ---- points ---------------------------------------------------------------------------

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Exact xy distance (m) from each point (K, 2) to the nearest obstacle point."""
        points = np.atleast_2d(points)
        if self.obstacle_tree is None:
            return np.full(len(points), np.inf)
        return self.obstacle_tree.query(points)[0]

    def start_rule(self, start: np.ndarray) -> StartRule | None:
        """The start's rule, or None for a start beyond the grid (nothing there is valid)."""
        row, column = (int(index[0]) for index in self._cells(np.reshape(start, (1, 2))))
        if not (0 < row < self.shape[0] - 1 and 0 < column < self.shape[1] - 1):
            return None
        clearance = float(self.clearance(start)[0])
        escaping = clearance if clearance <= self.obstacle_radius else None
        center = (float(start[0]), float(start[1]))
        return StartRule(center, self.support_radius, self.robot_radius, escaping)

    def valid(self, points: np.ndarray, rule: StartRule | None = None) -> np.ndarray:
        """Validity (support and clearance) of each point (K, 2)."""
        points = np.ascontiguousarray(np.atleast_2d(np.asarray(points, dtype=np.float64))[:, :2])
        return map_kernels.points_valid(points, self.grid_fields, start_fields(rule))

    # ---- segments -------------------------------------------------------------------------

    def segment_samples(self, start: np.ndarray, end: np.ndarray) -> np.ndarray:
        """Points along start -> end at most `edge_resolution` apart, excluding start (K >= 1)."""
        delta = np.asarray(end, dtype=np.float64) - start
        count = max(1, math.ceil(math.hypot(delta[0], delta[1]) / self.edge_resolution))
        return start + (np.arange(1, count + 1) / count)[:, None] * delta

    def segment_valid(self, start: Point, end: Point, rule: StartRule | None = None) -> bool:
        """Whether every sample of start -> end (start excluded) is valid."""
        return bool(
            map_kernels.segment_valid(
                float(start[0]),
                float(start[1]),
                float(end[0]),
                float(end[1]),
                self.edge_resolution,
                self.grid_fields,
                start_fields(rule),
            )
        )

    def segments_valid(
        self, starts: np.ndarray, ends: np.ndarray, rule: StartRule | None = None
    ) -> np.ndarray:
        """Validity (K,) of each segment starts[i] -> ends[i] (ends may be one shared point)."""
        starts = np.ascontiguousarray(np.atleast_2d(np.asarray(starts, dtype=np.float64)))
        ends = np.ascontiguousarray(np.atleast_2d(np.asarray(ends, dtype=np.float64)))
        return map_kernels.segments_valid(
            starts, ends, self.edge_resolution, self.grid_fields, start_fields(rule)
        )


def start_test(rule: StartRule | None) -> map_kernels.StartTest:
    """A start rule as the compiled queries read it (planning/map_kernels.py); inactive for
    None."""
    if rule is None:
        return map_kernels.StartTest(False, 0.0, 0.0, 0.0, 0.0, -1.0)
    return map_kernels.StartTest(
        active=True,
        center_x=float(rule.center[0]),
        center_y=float(rule.center[1]),
        waive_squared=float(rule.support_radius) ** 2,
        escape_squared=float(rule.escape_radius) ** 2,
        escape_clearance=-1.0 if rule.clearance is None else float(rule.clearance),
    )


_NO_START_FIELDS = tuple(start_test(None))


def start_fields(rule: StartRule | None) -> tuple:
    """start_fields(rule), as the kernels' entry points take it (kept on the rule)."""
    return _NO_START_FIELDS if rule is None else rule.kernel_fields
