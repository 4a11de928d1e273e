"""CloudMap: is a ground-plane point safe and on seen ground? Built once per plan.

A point p = (x, y) in the world frame (metres) is *valid* when
  - support:   a traversable point lies within `support_radius` of p (xy distance), and
  - clearance: no obstacle point lies within `robot_radius` of p (xy distance).
z is ignored: both clouds are projected onto the ground plane. A segment is valid when its
samples, at most `edge_resolution` apart, are.

Exact answers come from two `scipy.spatial.cKDTree`s (traversable and obstacle points), built
once, on first need. They are slow to *call* (20-50 us per call with scipy 1.17 on a small CPU),
far too slow for the thousands of small queries of one RRT plan, so the map also rasterises both
clouds on a grid (`grid_resolution`, 0.2 m) with one Euclidean distance transform per cloud.
Each cell gets a sound code (surely valid, surely invalid, or unsure); a point in an unsure cell
is settled by its own offset and a witness point, then by a scan of the neighbouring cells
(support) or the KD-trees (clearance). Answers equal plain KD-tree queries on the downsampled
clouds (tests/test_rrt.py checks this); only the time differs.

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

# Cell and point codes (bit flags). A point is surely invalid when BLOCKED or UNSUPPORTED is set.
BLOCKED = 1  # surely within the obstacle radius
CLEARANCE_UNSURE = 2
UNSUPPORTED = 4  # surely no traversable point within the support radius
SUPPORT_UNSURE = 8
INVALID = BLOCKED | UNSUPPORTED
UNSURE = CLEARANCE_UNSURE | SUPPORT_UNSURE
Point = tuple[float, float] | np.ndarray  # world xy, m
INCLUDE_LIMIT = 10.0  # m: start/goal farther than this beyond the clouds' box stay off the grid


@dataclass(frozen=True)
class StartRule:
    """The start's exceptions (see the module docstring), world xy in metres."""

    center: tuple[float, float]
    support_radius: float  # support waived within this distance
    escape_radius: float  # the relaxed clearance applies within this distance ...
    clearance: float | None  # ... when the start is inside the margin (its clearance), else None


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
        self.obstacle_points = self._voxel_centres(obstacle_xy, obstacle_voxel)
        self._classify_cells()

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
        self.code_bytes = self.codes.tobytes()

    @cached_property
    def obstacle_tree(self) -> cKDTree | None:
        """KD-tree of the obstacle points (xy), or None without obstacles."""
        if len(self.obstacle_points) == 0:
            return None
        return cKDTree(self.obstacle_points, balanced_tree=False, compact_nodes=False)

    @cached_property
    def traversable_tree(self) -> cKDTree:
        """KD-tree of the traversable representatives (xy)."""
        return cKDTree(self.traversable_points, balanced_tree=False, compact_nodes=False)

    @cached_property
    def _support_lists(self) -> tuple[list[float], list[float]]:
        """Per cell, its traversable representative's x and y (inf where empty), as lists."""
        return self.cell_support[:, 0].tolist(), self.cell_support[:, 1].tolist()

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

    def codes_of(
        self, points: np.ndarray, rule: StartRule | None = None, sharpen: bool = True
    ) -> tuple[np.ndarray, np.ndarray]:
        """(code, cell) of each point (K, 2): its cell's code, sharpened by the point's own
        position unless `sharpen` is False, with the start rule applied."""
        scaled = (points - self.origin) * self.inverse_resolution
        # np.minimum/np.maximum: np.clip costs ~20 us a call in numpy 2.
        rows = np.minimum(np.maximum(scaled[:, 1].astype(np.intp), 0), self.shape[0] - 1)
        columns = np.minimum(np.maximum(scaled[:, 0].astype(np.intp), 0), self.shape[1] - 1)
        cells = rows * self.shape[1] + columns
        codes = self.codes[cells]
        return (
            self.sharpen(points, codes, cells, rule)
            if sharpen
            else self._apply(points, codes, rule)
        ), cells

    def sharpen(
        self, points: np.ndarray, codes: np.ndarray, cells: np.ndarray, rule: StartRule | None
    ) -> np.ndarray:
        """Settle the unsure codes that a point's own position decides, then apply the rule."""
        unsure = np.flatnonzero(((codes & UNSURE) != 0) & ((codes & INVALID) == 0))
        if len(unsure):
            codes = codes.copy()
            codes[unsure] = self._sharpen(points[unsure], codes[unsure], cells[unsure])
        return self._apply(points, codes, rule)

    def _apply(self, points: np.ndarray, codes: np.ndarray, rule: StartRule | None) -> np.ndarray:
        if rule is None:
            return codes
        offset = points - rule.center
        squared = offset[:, 0] ** 2 + offset[:, 1] ** 2
        waived = squared <= rule.support_radius**2
        codes = codes.copy()
        codes[waived] &= ~np.uint8(UNSUPPORTED | SUPPORT_UNSURE)
        if rule.clearance is not None:
            near = squared < rule.escape_radius**2
            codes[near] = (codes[near] & ~np.uint8(BLOCKED)) | CLEARANCE_UNSURE
        return codes

    def _sharpen(self, points: np.ndarray, codes: np.ndarray, cells: np.ndarray) -> np.ndarray:
        """Vectorised twin of `_sharpen_one`."""
        width = self.shape[1]
        centres = self.origin + (np.column_stack([cells % width, cells // width]) + 0.5) * (
            self.resolution
        )
        slack = np.hypot(*(points - centres).T) + self.half_diagonal
        pending = (codes & CLEARANCE_UNSURE) != 0
        blocked = np.sum((points - self.obstacle_witness[cells]) ** 2, axis=1)
        blocked = pending & (blocked <= self.obstacle_radius**2)
        clear = pending & (self.obstacle_distance[cells] - slack > self.obstacle_radius)
        codes = np.where(blocked, codes | BLOCKED, codes)
        codes = np.where(blocked | clear, codes & ~np.uint8(CLEARANCE_UNSURE), codes)
        pending = (codes & SUPPORT_UNSURE) != 0
        supported = np.sum((points - self.support_witness[cells]) ** 2, axis=1)
        supported = pending & (supported <= self.support_radius**2)
        unsupported = pending & (self.support_distance[cells] - slack > self.support_radius)
        codes = np.where(unsupported, codes | UNSUPPORTED, codes)
        return np.where(supported | unsupported, codes & ~np.uint8(SUPPORT_UNSURE), codes)

    def _sharpen_one(self, x: float, y: float, code: int, cell: int) -> int:
        """Settle an unsure code by the point's witnesses (within: blocked / supported) and its
        offset from the cell centre (the distance bound gets tighter: clear / unsupported)."""
        width = self.shape[1]
        centre_x = self.origin[0] + (cell % width + 0.5) * self.resolution
        centre_y = self.origin[1] + (cell // width + 0.5) * self.resolution
        slack = math.hypot(x - centre_x, y - centre_y) + self.half_diagonal
        if code & CLEARANCE_UNSURE:
            witness_x, witness_y = self.obstacle_witness[cell]
            if (x - witness_x) ** 2 + (y - witness_y) ** 2 <= self.obstacle_radius**2:
                return BLOCKED
            if self.obstacle_distance[cell] - slack > self.obstacle_radius:
                code &= ~CLEARANCE_UNSURE
        if code & SUPPORT_UNSURE:
            witness_x, witness_y = self.support_witness[cell]
            if (x - witness_x) ** 2 + (y - witness_y) ** 2 <= self.support_radius**2:
                code &= ~SUPPORT_UNSURE
            elif self.support_distance[cell] - slack > self.support_radius:
                return UNSUPPORTED
        return code

    def _supported_one(self, x: float, y: float) -> bool:
        """Exact support of one point: scan the cells within the support radius (each holds at
        most one traversable representative). Cheaper than one KD-tree call."""
        radius, scale = self.support_radius, self.inverse_resolution
        ox, oy, width = self.origin[0], self.origin[1], self.shape[1]
        first_column = max(int((x - radius - ox) * scale), 0)
        last_column = min(int((x + radius - ox) * scale), width - 1)
        first_row = max(int((y - radius - oy) * scale), 0)
        last_row = min(int((y + radius - oy) * scale), self.shape[0] - 1)
        xs, ys = self._support_lists
        limit = radius * radius
        for row in range(first_row, last_row + 1):
            base = row * width
            for cell in range(base + first_column, base + last_column + 1):
                dx, dy = xs[cell] - x, ys[cell] - y
                if dx * dx + dy * dy <= limit:
                    return True
        return False

    def resolve(
        self, points: np.ndarray, codes: np.ndarray, rule: StartRule | None = None
    ) -> np.ndarray:
        """Exact validity of points from their codes; unsure ones go to the KD-trees."""
        valid = (codes & INVALID) == 0
        check = valid & ((codes & CLEARANCE_UNSURE) != 0)
        if check.any() and self.obstacle_tree is not None:
            radius = np.full(int(check.sum()), self.obstacle_radius)
            if rule is not None and rule.clearance is not None:
                offset = points[check] - rule.center
                near = offset[:, 0] ** 2 + offset[:, 1] ** 2 < rule.escape_radius**2
                radius[near] = max(rule.clearance * (1 - 1e-9) - 1e-9, 0.0)
            hits = self.obstacle_tree.query_ball_point(points[check], radius, return_length=True)
            valid[check] = hits == 0
        check = valid & ((codes & SUPPORT_UNSURE) != 0)
        if check.any():
            hits = self.traversable_tree.query_ball_point(
                points[check], self.support_radius, return_length=True
            )
            valid[check] = hits > 0
        return valid

    def valid(self, points: np.ndarray, rule: StartRule | None = None) -> np.ndarray:
        """Validity (support and clearance) of each point (K, 2)."""
        points = np.atleast_2d(np.asarray(points, dtype=np.float64))
        return self.resolve(points, self.codes_of(points, rule)[0], rule)

    # ---- segments -------------------------------------------------------------------------

    def segment_samples(self, start: np.ndarray, end: np.ndarray) -> np.ndarray:
        """Points along start -> end at most `edge_resolution` apart, excluding start (K >= 1)."""
        delta = np.asarray(end, dtype=np.float64) - start
        count = max(1, math.ceil(math.hypot(delta[0], delta[1]) / self.edge_resolution))
        return start + (np.arange(1, count + 1) / count)[:, None] * delta

    def segment_valid(self, start: Point, end: Point, rule: StartRule | None = None) -> bool:
        """Whether every sample of start -> end (start excluded) is valid."""
        x0, y0 = float(start[0]), float(start[1])
        dx, dy = float(end[0]) - x0, float(end[1]) - y0
        count = max(1, math.ceil(math.hypot(dx, dy) / self.edge_resolution))
        waive, cx, cy = 0.0, 0.0, 0.0  # support waived within sqrt(waive) of (cx, cy)
        if rule is not None and _reaches(rule, x0, y0, x0 + dx, y0 + dy):
            if rule.clearance is not None:
                count = 9  # escaping: the vectorised path applies the relaxed clearance
            waive, (cx, cy) = rule.support_radius**2, rule.center
        if count > 8:
            return bool(self.segments_valid(np.array([[x0, y0]]), (x0 + dx, y0 + dy), rule)[0])
        # Short edges (every RRT extension): plain floats beat numpy's per-call cost.
        scale = self.inverse_resolution
        last_row, last_column, width = self.shape[0] - 1, self.shape[1] - 1, self.shape[1]
        table, unsure = self.code_bytes, []
        step_x, step_y = dx / count, dy / count
        x, y = x0, y0
        ox, oy = float(self.origin[0]), float(self.origin[1])
        for _ in range(count):
            x += step_x
            y += step_y
            row, column = int((y - oy) * scale), int((x - ox) * scale)
            if not (0 <= row <= last_row and 0 <= column <= last_column):
                return False  # beyond the grid
            cell = row * width + column
            code = table[cell]
            if waive and (x - cx) ** 2 + (y - cy) ** 2 <= waive:
                code &= ~(UNSUPPORTED | SUPPORT_UNSURE)
            if code & UNSURE and not code & INVALID:
                code = self._sharpen_one(x, y, code, cell)
                if code & SUPPORT_UNSURE:
                    if not self._supported_one(x, y):
                        return False
                    code &= ~SUPPORT_UNSURE
            if code & INVALID:
                return False
            if code:
                unsure.append((x, y))
        if not unsure:
            return True
        codes = np.full(len(unsure), CLEARANCE_UNSURE, dtype=np.uint8)
        return bool(self.resolve(np.array(unsure), codes).all())

    def segments_valid(
        self, starts: np.ndarray, ends: np.ndarray, rule: StartRule | None = None
    ) -> np.ndarray:
        """Validity (K,) of each segment starts[i] -> ends[i] (ends may be one shared point).

        Staged so that work stops early: every 4th sample's cell code rejects most failing long
        segments, all samples' cell codes most of the rest, the points' own positions settle
        most unsure ones, and only what is left goes to the KD-trees."""
        starts = np.atleast_2d(starts)
        delta = np.broadcast_to(ends, starts.shape) - starts
        counts = np.ceil(np.hypot(delta[:, 0], delta[:, 1]) / self.edge_resolution)
        counts = np.maximum(counts.astype(np.intp), 1)
        valid = np.zeros(len(counts), dtype=bool)
        alive = np.arange(len(counts))
        if counts.sum() > 64:  # a coarse pass: each of its samples is also a fine one
            coarse = counts // 4
            samples, segment, _ = _sample(starts, delta, counts, coarse, stride=4)
            codes = self.codes_of(samples, rule, sharpen=False)[0]
            invalid = np.bincount(segment[(codes & INVALID) != 0], minlength=len(counts))
            alive = np.flatnonzero(invalid == 0)
            if len(alive) == 0:
                return valid
        samples, segment, offsets = _sample(
            starts[alive], delta[alive], counts[alive], counts[alive]
        )
        codes, cells = self.codes_of(samples, rule, sharpen=False)
        combined = np.bitwise_or.reduceat(codes, offsets)
        open_ = ((combined & INVALID) == 0) & (combined != 0)
        if open_.any():
            pick = np.flatnonzero(open_[segment])
            codes[pick] = self.sharpen(samples[pick], codes[pick], cells[pick], rule)
            combined = np.bitwise_or.reduceat(codes, offsets)
            open_ = ((combined & INVALID) == 0) & (combined != 0)
        good = combined == 0
        if open_.any():
            pick = np.flatnonzero(open_[segment] & (codes != 0))
            resolved = self.resolve(samples[pick], codes[pick], rule)
            failures = np.bincount(segment[pick][~resolved], minlength=len(alive))
            good |= open_ & (failures == 0)
        valid[alive] = good
        return valid


def _reaches(rule: StartRule, x0: float, y0: float, x1: float, y1: float) -> bool:
    """Whether a short segment (<= 0.8 m) may come within the rule's radii of the start."""
    cx, cy = rule.center
    reach = (rule.escape_radius if rule.clearance is not None else rule.support_radius) + 0.5
    return min((x0 - cx) ** 2 + (y0 - cy) ** 2, (x1 - cx) ** 2 + (y1 - cy) ** 2) < reach**2


def _sample(
    starts: np.ndarray, delta: np.ndarray, counts: np.ndarray, taken: np.ndarray, stride: int = 1
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Samples k * stride / counts[i] (k = 1 .. taken[i]) of each segment starts[i] + t delta[i]:
    (points, segment index of each, offset of each segment's first sample)."""
    offsets = np.cumsum(taken) - taken
    segment = np.repeat(np.arange(len(taken)), taken)
    fractions = (np.arange(len(segment)) - offsets[segment] + 1) * stride / counts[segment]
    return starts[segment] + fractions[:, None] * delta[segment], segment, offsets
