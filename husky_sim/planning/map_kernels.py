"""Compiled (numba) queries of a CloudMap and the single-tree RRT loop over them.

`CloudMap` (cloud_map.py) rasterises the two clouds into a `MapGrid` and states the start's
exceptions as a `StartTest`; these loops answer its questions exactly. Both are typed named
tuples (numba passes them by value and reads their fields by name, at the cost of the plain
tuples they replace), defined here at module level so that `cache=True` can find their types.
The entry points called from Python (points_valid, segment_valid, segments_valid, grow_tree)
take their fields as plain tuples (`tuple(grid)`) and name them on entry: numba's dispatcher
types a plain tuple in C but a NamedTuple in Python, 4 us more a call (measured, a 17-field
MapGrid), and RRT-Connect and the smoother make thousands of these calls a plan.

`point_valid` reads the cell code; unsure cells are settled by the point's witnesses and offset,
then by an exact scan (the support representatives of the cells within the support radius, or
the obstacle points of the cells within the clearance radius, held cell by cell). The start
test waives support within sqrt(waive_squared) of the start and, when escape_clearance >= 0,
requires within sqrt(escape_squared) only that a point be no closer to an obstacle than the
start. Answers equal plain KD-tree queries on the map's clouds (tests/test_rrt.py).

Compiled once per machine (`cache=True`), single-threaded: the same inputs give the same tree.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

BLOCKED = 1
CLEARANCE_UNSURE = 2
UNSUPPORTED = 4
SUPPORT_UNSURE = 8


class MapGrid(NamedTuple):
    """What the compiled queries read of a CloudMap (built by CloudMap._build_grid): the grid
    (world xy, metres; cell (row, column) spans origin + [column, column + 1) * resolution in x,
    [row, row + 1) * resolution in y) and, per cell (flat index row * columns + column), its code
    and the witnesses of the two distance transforms."""

    codes: np.ndarray  # uint8 (cells,): BLOCKED | CLEARANCE_UNSURE | UNSUPPORTED | SUPPORT_UNSURE
    rows: int
    columns: int
    origin_x: float  # m
    origin_y: float  # m
    inverse_resolution: float  # 1/m
    resolution: float  # m, cell side
    half_diagonal: float  # m
    obstacle_witness: np.ndarray  # (cells, 2): an obstacle point of the nearest occupied cell
    obstacle_distance: np.ndarray  # (cells,) m: cell centre to the nearest occupied centre
    support_witness: np.ndarray  # (cells, 2): the same for the traversable representatives
    support_distance: np.ndarray  # (cells,) m
    cell_support: np.ndarray  # (cells, 2): the cell's traversable representative (inf: none)
    obstacle_radius: float  # m, the clearance test's radius
    support_radius: float  # m
    obstacle_points: np.ndarray  # (M, 2) obstacle points sorted by cell
    obstacle_cell_start: np.ndarray  # int64 (cells + 1,): each cell's first obstacle point


class StartTest(NamedTuple):
    """The start's exceptions (cloud_map.StartRule) as the compiled queries read them; inactive
    (`active` False) when there is no rule."""

    active: bool
    center_x: float  # m, world
    center_y: float  # m, world
    waive_squared: float  # m^2: support waived within this squared distance of the start
    escape_squared: float  # m^2: the relaxed clearance applies within this squared distance ...
    escape_clearance: float  # ... when >= 0 (m, the start's own clearance); -1: no escape


@numba.njit(cache=True, nogil=True)
def _cell_window(x: float, y: float, radius: float, grid: MapGrid) -> tuple[int, int, int, int]:
    """(first row, last row, first column, last column) of the cells within `radius` of (x, y),
    clipped to the grid."""
    ox, oy, scale = grid.origin_x, grid.origin_y, grid.inverse_resolution
    return (
        max(int((y - radius - oy) * scale), 0),
        min(int((y + radius - oy) * scale), grid.rows - 1),
        max(int((x - radius - ox) * scale), 0),
        min(int((x + radius - ox) * scale), grid.columns - 1),
    )


@numba.njit(cache=True, nogil=True)
def _obstacle_within(x: float, y: float, radius: float, grid: MapGrid) -> bool:
    """Whether an obstacle point lies within `radius` (<=) of (x, y)."""
    columns, points, starts = grid.columns, grid.obstacle_points, grid.obstacle_cell_start
    first_row, last_row, first_column, last_column = _cell_window(x, y, radius, grid)
    limit = radius * radius
    for row in range(first_row, last_row + 1):
        base = row * columns
        for k in range(starts[base + first_column], starts[base + last_column + 1]):
            dx, dy = points[k, 0] - x, points[k, 1] - y
            if dx * dx + dy * dy <= limit:
                return True
    return False


@numba.njit(cache=True, nogil=True)
def _supported(x: float, y: float, grid: MapGrid) -> bool:
    """Whether a traversable representative lies within the support radius (<=) of (x, y)."""
    columns, support, radius = grid.columns, grid.cell_support, grid.support_radius
    first_row, last_row, first_column, last_column = _cell_window(x, y, radius, grid)
    limit = radius * radius
    for row in range(first_row, last_row + 1):
        base = row * columns
        for cell in range(base + first_column, base + last_column + 1):
            dx, dy = support[cell, 0] - x, support[cell, 1] - y
            if dx * dx + dy * dy <= limit:
                return True
    return False


@numba.njit(cache=True, nogil=True)
def point_valid(x: float, y: float, grid: MapGrid, rule: StartTest) -> bool:
    """Support and clearance of one point (world xy, m); see the module docstring."""
    codes, rows, columns = grid.codes, grid.rows, grid.columns
    ox, oy, scale = grid.origin_x, grid.origin_y, grid.inverse_resolution
    resolution, half_diagonal = grid.resolution, grid.half_diagonal
    row_f, column_f = (y - oy) * scale, (x - ox) * scale
    if not (row_f >= 0.0 and column_f >= 0.0 and row_f < rows and column_f < columns):
        return False  # beyond the grid: no seen ground within the support radius
    row, column = int(row_f), int(column_f)
    cell = row * columns + column
    code = codes[cell]
    waived = escaping = False
    if rule.active:
        squared = (x - rule.center_x) ** 2 + (y - rule.center_y) ** 2
        waived = squared <= rule.waive_squared
        escaping = rule.escape_clearance >= 0.0 and squared < rule.escape_squared
    slack = -1.0
    if escaping:
        if _obstacle_within(x, y, max(rule.escape_clearance * (1 - 1e-9) - 1e-9, 0.0), grid):
            return False
    elif code & BLOCKED:
        return False
    elif code & CLEARANCE_UNSURE:
        radius = grid.obstacle_radius
        witness = grid.obstacle_witness
        if (x - witness[cell, 0]) ** 2 + (y - witness[cell, 1]) ** 2 <= radius * radius:
            return False
        centre_x = ox + (column + 0.5) * resolution
        centre_y = oy + (row + 0.5) * resolution
        slack = math.hypot(x - centre_x, y - centre_y) + half_diagonal
        if not grid.obstacle_distance[cell] - slack > radius and _obstacle_within(
            x, y, radius, grid
        ):
            return False
    if waived:
        return True
    if code & UNSUPPORTED:
        return False
    if code & SUPPORT_UNSURE:
        radius = grid.support_radius
        witness = grid.support_witness
        if (x - witness[cell, 0]) ** 2 + (y - witness[cell, 1]) ** 2 <= radius * radius:
            return True
        if slack < 0.0:
            centre_x = ox + (column + 0.5) * resolution
            centre_y = oy + (row + 0.5) * resolution
            slack = math.hypot(x - centre_x, y - centre_y) + half_diagonal
        if grid.support_distance[cell] - slack > radius:
            return False
        return _supported(x, y, grid)
    return True


@numba.njit(cache=True, nogil=True)
def _segment_valid(
    x0: float,
    y0: float,
    x1: float,
    y1: float,
    edge_resolution: float,
    grid: MapGrid,
    rule: StartTest,
) -> bool:
    """Whether every sample of (x0, y0) -> (x1, y1), at most edge_resolution apart, start
    excluded, is valid (samples k / n of the way, k = 1 .. n)."""
    dx, dy = x1 - x0, y1 - y0
    count = max(1, math.ceil(math.hypot(dx, dy) / edge_resolution))
    for k in range(1, count + 1):
        fraction = k / count
        if not point_valid(x0 + fraction * dx, y0 + fraction * dy, grid, rule):
            return False
    return True


@numba.njit(cache=True, nogil=True)
def segment_valid(
    x0: float,
    y0: float,
    x1: float,
    y1: float,
    edge_resolution: float,
    grid_fields: tuple,
    rule_fields: tuple,
) -> bool:
    """_segment_valid of one segment; grid_fields, rule_fields: tuple(MapGrid), tuple(StartTest)."""
    return _segment_valid(
        x0, y0, x1, y1, edge_resolution, MapGrid(*grid_fields), StartTest(*rule_fields)
    )


@numba.njit(cache=True, nogil=True)
def points_valid(points: np.ndarray, grid_fields: tuple, rule_fields: tuple) -> np.ndarray:
    """point_valid of each row of points (K, 2); grid_fields, rule_fields: tuple(MapGrid),
    tuple(StartTest)."""
    grid, rule = MapGrid(*grid_fields), StartTest(*rule_fields)
    valid = np.empty(points.shape[0], dtype=np.bool_)
    for i in range(points.shape[0]):
        valid[i] = point_valid(points[i, 0], points[i, 1], grid, rule)
    return valid


@numba.njit(cache=True, nogil=True)
def segments_valid(
    starts: np.ndarray,
    ends: np.ndarray,
    edge_resolution: float,
    grid_fields: tuple,
    rule_fields: tuple,
) -> np.ndarray:
    """_segment_valid of starts[i] -> ends[i] (ends (K, 2), or (1, 2) shared by all);
    grid_fields, rule_fields: tuple(MapGrid), tuple(StartTest)."""
    grid, rule = MapGrid(*grid_fields), StartTest(*rule_fields)
    valid = np.empty(starts.shape[0], dtype=np.bool_)
    shared = ends.shape[0] == 1
    for i in range(starts.shape[0]):
        e = 0 if shared else i
        valid[i] = _segment_valid(
            starts[i, 0], starts[i, 1], ends[e, 0], ends[e, 1], edge_resolution, grid, rule
        )
    return valid


@numba.njit(cache=True, nogil=True)
def grow_tree(
    xs: np.ndarray,
    ys: np.ndarray,
    parents: np.ndarray,
    targets: np.ndarray,
    goal_x: float,
    goal_y: float,
    connect: bool,
    step: float,
    goal_tolerance: float,
    max_nodes: int,
    edge_resolution: float,
    grid_fields: tuple,
    rule_fields: tuple,
) -> tuple[int, int, bool, int]:
    """Single-tree RRT from node 0 (xs, ys, parents preallocated, > max_nodes long).

    Target i (targets (K, 2), the goal where drawn so) pulls the nearest node one step of at
    most `step` toward it; a valid edge adds the node, and (connect) the planner then tries the
    straight edge to the goal, which on success ends the search with the goal as a node.
    Returns (tree size, end node, goal reached, iterations): the search also ends at a node
    within goal_tolerance of the goal, or when the tree holds max_nodes nodes. grid_fields,
    rule_fields: tuple(MapGrid), tuple(StartTest).
    """
    grid, rule = MapGrid(*grid_fields), StartTest(*rule_fields)
    size = 1
    tolerance_squared = goal_tolerance * goal_tolerance
    if connect and _segment_valid(xs[0], ys[0], goal_x, goal_y, edge_resolution, grid, rule):
        xs[1], ys[1], parents[1] = goal_x, goal_y, 0
        return 2, 1, True, 0
    for iteration in range(targets.shape[0]):
        tx, ty = targets[iteration, 0], targets[iteration, 1]
        near, best = 0, np.inf
        for node in range(size):
            squared = (xs[node] - tx) ** 2 + (ys[node] - ty) ** 2
            if squared < best:
                near, best = node, squared
        length = math.sqrt(best)
        if length < 1e-9:
            continue
        scale = min(1.0, step / length)
        x, y = xs[near] + (tx - xs[near]) * scale, ys[near] + (ty - ys[near]) * scale
        if not _segment_valid(xs[near], ys[near], x, y, edge_resolution, grid, rule):
            continue
        new = size
        xs[new], ys[new], parents[new] = x, y, near
        size += 1
        if connect and _segment_valid(x, y, goal_x, goal_y, edge_resolution, grid, rule):
            xs[size], ys[size], parents[size] = goal_x, goal_y, new
            return size + 1, size, True, iteration + 1
        if (x - goal_x) ** 2 + (y - goal_y) ** 2 <= tolerance_squared:
            return size, new, True, iteration + 1
        if size >= max_nodes:
            return size, new, False, iteration + 1
    return size, 0, False, targets.shape[0]
