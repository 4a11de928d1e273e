"""Ground-truth occupancy of a world: where the robot's body cannot be, from the compiled model.

The grid marks every cell whose vertical line, between the ground and the robot's height above
it, meets a geom whose contact with the robot counts as a collision (GeomSemantics.is_obstacle:
walls, buildings, trunks, cars, rocks, boxes, bushes, hedges, curbs), and every cell of a
ditch's rectangle (carved into the terrain, World.obstacles). Tall grass is free. Each geom
is intersected exactly along the line through the cell centre (boxes, spheres, ellipsoids,
cylinders, capsules, and meshes as the convex hull MuJoCo collides with), so a tree's crown
above the robot is not an obstacle but its trunk is, and a rock lying on rough ground covers
the cells it rises over.

Questions the scorers ask (husky_sim.outcomes, the course generator): is a point inside a
footprint, can a disc of the robot's radius get from a start to within `within` m of a goal,
how long is the shortest such path (any-angle: a 16-connected Dijkstra, then the path pulled
taut along lines of sight), how far are points from the nearest footprint. Frames: local ENU
metres; the grid is row y, column x, cell (0, 0) centred at `origin` + resolution / 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np
from scipy import ndimage, sparse
from scipy.sparse import csgraph
from scipy.spatial import ConvexHull

from husky_sim.sim.semantics import GeomSemantics
from husky_sim.sim.terrain import inside_rectangle
from husky_sim.sim.world import World, build_world
from husky_sim.sim.world_config import WorldConfig

# The Husky A200 is 0.67 m wide over its tyres (assets/husky): a disc of half that, plus a
# 5 cm margin, is the robot for reachability (it turns on the spot, so a gap it fits through
# sideways-on is one it can drive through).
ROBOT_RADIUS = 0.4  # m
# Geom parts lower than this above the ground are ground-level (a buried base, a kerb of paint).
_GROUND_LEVEL_M = 0.02
_PATH_CELL_M = 0.2  # m, the grid the shortest paths run on (coarser than the footprints)
GEOM = mujoco.mjtGeom


@dataclass
class Occupancy:
    """Obstacle footprints on a grid. occupied: bool (rows y, columns x); origin: (x, y) m of
    the grid's lower-left corner; resolution: m per cell; bounds: (half_x, half_y) m of the
    world (the robot stays inside it)."""

    occupied: np.ndarray
    origin: tuple[float, float]
    resolution: float
    bounds: tuple[float, float]
    _distance: np.ndarray | None = field(default=None, repr=False)
    _graphs: dict = field(default_factory=dict, repr=False)

    # --- points ---------------------------------------------------------------------------
    def cell_of(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rows, columns) of the cells holding points (N, 2) m, clipped to the grid."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        rows = np.floor((points[:, 1] - self.origin[1]) / self.resolution).astype(np.int64)
        columns = np.floor((points[:, 0] - self.origin[0]) / self.resolution).astype(np.int64)
        height, width = self.occupied.shape
        return np.clip(rows, 0, height - 1), np.clip(columns, 0, width - 1)

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """x (columns,) and y (rows,) of the cell centres, m."""
        height, width = self.occupied.shape
        x = self.origin[0] + (np.arange(width) + 0.5) * self.resolution
        y = self.origin[1] + (np.arange(height) + 0.5) * self.resolution
        return x, y

    def occupied_at(self, x: float, y: float) -> bool:
        """Whether (x, y) m lies inside an obstacle's footprint."""
        rows, columns = self.cell_of(np.array([[x, y]]))
        return bool(self.occupied[rows[0], columns[0]])

    def free_near(
        self, point: tuple[float, float], radius: float = ROBOT_RADIUS, within: float = 0.6
    ) -> bool:
        """Whether a disc of `radius` fits within `within` m of `point` (a robot pressed
        against an obstacle has a free cell next to it; one wedged in has none)."""
        return self._graph(radius).nearest_free(point, max_distance=within) is not None

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Distance (m) from each point (N, 2) to the nearest footprint (0 inside one; inf in a
        world without obstacles), to within half a cell."""
        if not self.occupied.any():
            return np.full(len(np.atleast_2d(points)), math.inf)
        rows, columns = self.cell_of(points)
        return np.maximum(self.distance[rows, columns] - 0.5 * self.resolution, 0.0)

    @property
    def distance(self) -> np.ndarray:
        """Per cell, the distance (m) from its centre to the nearest occupied cell's centre."""
        if self._distance is None:
            self._distance = ndimage.distance_transform_edt(~self.occupied) * self.resolution
        return self._distance

    # --- paths ----------------------------------------------------------------------------
    def reachable(
        self,
        start: tuple[float, float],
        goal: tuple[float, float],
        radius: float = ROBOT_RADIUS,
        within: float = 0.5,
    ) -> bool:
        """Whether a disc of `radius` m can drive from `start` to within `within` m of `goal`
        without touching a footprint or leaving the world."""
        return math.isfinite(self.path_length(start, goal, radius, within))

    def path_length(
        self,
        start: tuple[float, float],
        goal: tuple[float, float],
        radius: float = ROBOT_RADIUS,
        within: float = 0.5,
    ) -> float:
        """Length (m) of the shortest collision-free path of a disc of `radius` from `start` to
        within `within` m of `goal`; math.inf when there is none. A start a little inside the
        margin (a robot that brushed an obstacle) leaves from the nearest free cell."""
        path = self.shortest_path(start, goal, radius, within)
        if path is None:
            return math.inf
        return float(np.sum(np.hypot(*np.diff(path, axis=0).T)))

    def shortest_path(
        self,
        start: tuple[float, float],
        goal: tuple[float, float],
        radius: float = ROBOT_RADIUS,
        within: float = 0.5,
    ) -> np.ndarray | None:
        """The path of `path_length` as (M, 2) points m from `start` (None when unreachable)."""
        graph = self._graph(radius)
        source = graph.nearest_free(start, max_distance=0.6)
        if source is None:
            return None
        targets = graph.cells_within(goal, within)
        if targets.size == 0:
            return None
        distances, predecessors = csgraph.dijkstra(
            graph.matrix, indices=source, return_predecessors=True, min_only=False
        )
        reached = targets[np.isfinite(distances[targets])]
        if reached.size == 0:
            return None
        target = int(reached[np.argmin(distances[reached])])
        cells = [target]
        while cells[-1] != source:
            cells.append(int(predecessors[cells[-1]]))
        points = graph.points[np.array(cells[::-1])]
        points = np.vstack([np.asarray(start, dtype=float), points[1:]])
        return self._pull_taut(points, radius)

    def _graph(self, radius: float) -> _FreeGraph:
        key = round(radius, 4)
        if key not in self._graphs:
            self._graphs[key] = _FreeGraph.build(self, radius)
        return self._graphs[key]

    def free(self, radius: float) -> np.ndarray:
        """Cells where a disc of `radius` m fits: clear of footprints and inside the world."""
        x, y = self.centres()
        inside = (np.abs(x)[None, :] <= self.bounds[0] - radius) & (
            np.abs(y)[:, None] <= self.bounds[1] - radius
        )
        return inside & (self.distance > radius + 0.5 * self.resolution)

    def _pull_taut(self, points: np.ndarray, radius: float) -> np.ndarray:
        """The grid path with every corner removed whose neighbours see each other (the disc
        stays in free cells along the straight line): an any-angle path."""
        if len(points) <= 2:
            return points
        free = self._graph(radius).free  # the fine grid the graph was built from
        kept = [0]
        index = 0
        while index < len(points) - 1:
            far = len(points) - 1
            while far > index + 1 and not self._line_free(points[index], points[far], free):
                far -= 1
            kept.append(far)
            index = far
        return points[kept]

    def _line_free(self, a: np.ndarray, b: np.ndarray, free: np.ndarray) -> bool:
        steps = max(2, int(math.ceil(math.hypot(*(b - a)) / (0.5 * self.resolution))) + 1)
        samples = a + np.linspace(0.0, 1.0, steps)[:, None] * (b - a)
        rows, columns = self.cell_of(samples)
        inner = free[rows[1:-1], columns[1:-1]]
        return bool(inner.all())


@dataclass
class _FreeGraph:
    """The free cells of one radius on the path grid, as a sparse graph (16-connected)."""

    matrix: sparse.csr_matrix
    free: np.ndarray  # the occupancy's own grid: where a disc of the radius fits
    points: np.ndarray  # (nodes, 2) m
    index: np.ndarray  # path-grid (rows, columns) -> node, -1 where not free
    step: float
    origin: tuple[float, float]

    @classmethod
    def build(cls, occupancy: Occupancy, radius: float) -> _FreeGraph:
        stride = max(1, int(round(_PATH_CELL_M / occupancy.resolution)))
        fine = occupancy.free(radius)
        free = fine[stride // 2 :: stride, stride // 2 :: stride]
        step = stride * occupancy.resolution
        x, y = occupancy.centres()
        xs, ys = x[stride // 2 :: stride], y[stride // 2 :: stride]
        index = np.full(free.shape, -1, dtype=np.int64)
        index[free] = np.arange(int(free.sum()))
        rows, columns = np.nonzero(free)
        points = np.column_stack([xs[columns], ys[rows]])
        sources, targets, weights = [], [], []
        moves = [(0, 1), (1, 0), (1, 1), (1, -1), (1, 2), (2, 1), (1, -2), (2, -1)]
        height, width = free.shape
        for d_row, d_column in moves:
            to_rows, to_columns = rows + d_row, columns + d_column
            inside = (to_rows >= 0) & (to_rows < height) & (to_columns >= 0) & (to_columns < width)
            ok = inside.copy()
            ok[inside] = free[to_rows[inside], to_columns[inside]]
            if abs(d_row) + abs(d_column) == 3:  # a knight's move: both cells it crosses free
                for c_row, c_column in _crossed(d_row, d_column):
                    mid_rows, mid_columns = rows + c_row, columns + c_column
                    valid = ok & (mid_rows >= 0) & (mid_rows < height)
                    valid &= (mid_columns >= 0) & (mid_columns < width)
                    ok[valid] = free[mid_rows[valid], mid_columns[valid]]
                    ok &= valid
            sources.append(index[rows[ok], columns[ok]])
            targets.append(index[to_rows[ok], to_columns[ok]])
            weights.append(np.full(int(ok.sum()), step * math.hypot(d_row, d_column)))
        nodes = len(points)
        matrix = sparse.coo_matrix(
            (np.concatenate(weights), (np.concatenate(sources), np.concatenate(targets))),
            shape=(nodes, nodes),
        ).tocsr()
        matrix = matrix.maximum(matrix.T)
        origin = (float(xs[0]) if len(xs) else 0.0, float(ys[0]) if len(ys) else 0.0)
        return cls(matrix, fine, points, index, step, origin)

    def nearest_free(self, point: tuple[float, float], max_distance: float) -> int | None:
        """The free node nearest `point` within max_distance m (None if none)."""
        if len(self.points) == 0:
            return None
        distances = np.hypot(*(self.points - np.asarray(point, dtype=float)).T)
        best = int(np.argmin(distances))
        return best if distances[best] <= max_distance + self.step else None

    def cells_within(self, point: tuple[float, float], within: float) -> np.ndarray:
        """Free nodes within `within` m of `point` (the nearest one if none is, but only
        closer than one path cell beyond `within`)."""
        if len(self.points) == 0:
            return np.zeros(0, dtype=np.int64)
        distances = np.hypot(*(self.points - np.asarray(point, dtype=float)).T)
        return np.flatnonzero(distances <= within)


def _crossed(d_row: int, d_column: int) -> tuple[tuple[int, int], tuple[int, int]]:
    """The two cells a knight's move (d_row, d_column) passes between."""
    if abs(d_row) == 2:
        half = int(math.copysign(1, d_row))
        return (half, 0), (half, d_column)
    half = int(math.copysign(1, d_column))
    return (0, half), (d_row, half)


# --- building the grid ------------------------------------------------------------------------
def world_occupancy(config: WorldConfig, resolution: float = 0.1) -> Occupancy:
    """The occupancy of a world description (composes and compiles it)."""
    world = build_world(config)
    model, semantics = world.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model_occupancy(world, model, data, semantics, resolution)


def model_occupancy(
    world: World,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    semantics: GeomSemantics,
    resolution: float = 0.1,
) -> Occupancy:
    """The occupancy of a compiled world (geom poses from `data`, kinematics current), up to
    the robot's height (read from its geoms) above the ground."""
    half_x, half_y = world.config.half_extent
    width, height = int(math.ceil(2 * half_x / resolution)), int(math.ceil(2 * half_y / resolution))
    origin = (-0.5 * width * resolution, -0.5 * height * resolution)
    occupied = np.zeros((height, width), dtype=bool)
    top = robot_height(model, data, semantics)
    x_centres = origin[0] + (np.arange(width) + 0.5) * resolution
    y_centres = origin[1] + (np.arange(height) + 0.5) * resolution
    for geom_id in np.flatnonzero(semantics.is_obstacle):
        reach = float(model.geom_rbound[geom_id])
        centre = data.geom_xpos[geom_id]
        if int(model.geom_type[geom_id]) == GEOM.mjGEOM_PLANE or reach <= 0:
            continue
        columns = _span(x_centres, centre[0] - reach, centre[0] + reach)
        rows = _span(y_centres, centre[1] - reach, centre[1] + reach)
        if columns.size == 0 or rows.size == 0:
            continue
        grid_x, grid_y = np.meshgrid(x_centres[columns], y_centres[rows])
        points = np.column_stack([grid_x.ravel(), grid_y.ravel()])
        low, high = vertical_interval(model, data, int(geom_id), points)
        ground = (
            np.zeros(len(points))
            if world.heights is None
            else world.heights.height_at(points[:, 0], points[:, 1])
        )
        hit = (low <= high) & (high >= ground + _GROUND_LEVEL_M) & (low <= ground + top)
        block = occupied[rows[0] : rows[-1] + 1, columns[0] : columns[-1] + 1]
        block |= hit.reshape(block.shape)
    occupied |= ditch_footprints(world, x_centres, y_centres)
    return Occupancy(occupied, origin, resolution, (half_x, half_y))


def ditch_footprints(world: World, x_centres: np.ndarray, y_centres: np.ndarray) -> np.ndarray:
    """Bool grid (rows y, columns x) of the cells whose centre lies in a ditch's rectangle:
    a drop the robot must not drive into (the carved terrain has no geom to intersect)."""
    inside = np.zeros((len(y_centres), len(x_centres)), dtype=bool)
    for ditch in world.obstacles:
        if ditch.type == "ditch":
            length, width, _ = ditch.extents
            centre = (ditch.x, ditch.y)
            x, y = x_centres[None, :], y_centres[:, None]
            inside |= inside_rectangle(x, y, centre, ditch.yaw, length, width)
    return inside


def _span(centres: np.ndarray, low: float, high: float) -> np.ndarray:
    return np.flatnonzero((centres >= low) & (centres <= high))


def _robot_colliders(model: mujoco.MjModel, semantics: GeomSemantics) -> np.ndarray:
    """The robot geoms that can touch an obstacle (contact bit 1): not its visual twins, not
    the wheels' terrain spheres (which touch only the heightfield)."""
    bits = (model.geom_contype | model.geom_conaffinity) & 1
    return np.flatnonzero(semantics.is_robot & (bits != 0))


def robot_height(model: mujoco.MjModel, data: mujoco.MjData, semantics: GeomSemantics) -> float:
    """Height (m) of the robot's highest colliding point above its lowest (kinematics
    current)."""
    tops, bottoms = [], []
    for geom_id in _robot_colliders(model, semantics):
        corners = _aabb_corners(model, data, int(geom_id))
        tops.append(corners[:, 2].max())
        bottoms.append(corners[:, 2].min())
    return float(max(tops) - min(bottoms)) if tops else 1.0


def robot_footprint(
    model: mujoco.MjModel, data: mujoco.MjData, semantics: GeomSemantics, body: str
) -> tuple[float, float, float, float]:
    """(back, front, right, left): the extent (m) of the robot's colliding geoms in the frame
    of `body` (its root), x forward and y left (kinematics current)."""
    body_id = model.body(body).id
    origin, rotation = data.xpos[body_id], data.xmat[body_id].reshape(3, 3)
    corners = [_aabb_corners(model, data, int(g)) for g in _robot_colliders(model, semantics)]
    local = (np.vstack(corners) - origin) @ rotation
    return (
        float(local[:, 0].min()),
        float(local[:, 0].max()),
        float(local[:, 1].min()),
        float(local[:, 1].max()),
    )


def _aabb_corners(model: mujoco.MjModel, data: mujoco.MjData, geom_id: int) -> np.ndarray:
    box = model.geom_aabb[geom_id]
    centre, half = box[:3], box[3:]
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    local = centre + signs * half
    rotation = data.geom_xmat[geom_id].reshape(3, 3)
    return data.geom_xpos[geom_id] + local @ rotation.T


def vertical_interval(
    model: mujoco.MjModel, data: mujoco.MjData, geom_id: int, points: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """For each (x, y) in points (N, 2), the world z interval [low, high] (m) where the vertical
    line through it is inside the geom (low > high where it misses)."""
    rotation = data.geom_xmat[geom_id].reshape(3, 3)
    centre = data.geom_xpos[geom_id]
    offsets = np.column_stack([points - centre[:2], np.full(len(points), -centre[2])])
    base = offsets @ rotation  # R^T (p(0) - c): the line at world z = 0, geom frame
    direction = rotation[2]  # R^T e_z
    size = model.geom_size[geom_id]
    kind = int(model.geom_type[geom_id])
    count = len(points)
    if kind == GEOM.mjGEOM_BOX:
        return _slabs(base, direction, size, count)
    if kind in (GEOM.mjGEOM_SPHERE, GEOM.mjGEOM_ELLIPSOID):
        radii = np.full(3, size[0]) if kind == GEOM.mjGEOM_SPHERE else size
        return _quadric(base / radii, direction / radii, count)
    if kind in (GEOM.mjGEOM_CYLINDER, GEOM.mjGEOM_CAPSULE):
        radius, half = size[0], size[1]
        scale = np.array([radius, radius, np.inf])
        low, high = _quadric(base / scale, direction / scale, count)  # the infinite tube
        caps = _slabs(base, direction, np.array([np.inf, np.inf, half]), count)
        low, high = np.maximum(low, caps[0]), np.minimum(high, caps[1])
        if kind == GEOM.mjGEOM_CAPSULE:
            for end in (-half, half):
                shifted = base - np.array([0.0, 0.0, end])
                sphere = _quadric(shifted / radius, direction / radius, count)
                low, high = _union_hull((low, high), sphere)
        return low, high
    if kind == GEOM.mjGEOM_MESH:
        return _convex_hull(model, int(model.geom_dataid[geom_id]), base, direction, count)
    return np.ones(count), np.zeros(count)  # heightfields and others: never obstacles here


def _slabs(
    base: np.ndarray, direction: np.ndarray, half: np.ndarray, count: int
) -> tuple[np.ndarray, np.ndarray]:
    low, high = np.full(count, -np.inf), np.full(count, np.inf)
    for axis in range(3):
        if not math.isfinite(half[axis]):
            continue
        if abs(direction[axis]) < 1e-12:
            outside = np.abs(base[:, axis]) > half[axis]
            low[outside], high[outside] = 1.0, 0.0
            continue
        a = (-half[axis] - base[:, axis]) / direction[axis]
        b = (half[axis] - base[:, axis]) / direction[axis]
        low, high = np.maximum(low, np.minimum(a, b)), np.minimum(high, np.maximum(a, b))
    empty = low > high
    low[empty], high[empty] = 1.0, 0.0
    return low, high


def _quadric(base: np.ndarray, direction: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """|base + z direction|^2 <= 1 per row: the z interval inside a unit sphere (a tube where
    a component was scaled by infinity to 0)."""
    a = float(direction @ direction)
    b = base @ direction
    c = np.einsum("ij,ij->i", base, base) - 1.0
    if a < 1e-12:  # the line runs along the tube: inside everywhere or nowhere
        inside = c <= 0
        return np.where(inside, -np.inf, 1.0), np.where(inside, np.inf, 0.0)
    discriminant = b * b - a * c
    root = np.sqrt(np.maximum(discriminant, 0.0))
    low, high = (-b - root) / a, (-b + root) / a
    miss = discriminant < 0
    low[miss], high[miss] = 1.0, 0.0
    return low, high


def _union_hull(
    first: tuple[np.ndarray, np.ndarray], second: tuple[np.ndarray, np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """The hull of two intervals per row (exact for the pieces of one convex shape)."""
    empty_first, empty_second = first[0] > first[1], second[0] > second[1]
    low = np.where(empty_first, second[0], np.where(empty_second, first[0], 0.0))
    high = np.where(empty_first, second[1], np.where(empty_second, first[1], 0.0))
    both = ~empty_first & ~empty_second
    low[both] = np.minimum(first[0][both], second[0][both])
    high[both] = np.maximum(first[1][both], second[1][both])
    return low, high


def _convex_hull(
    model: mujoco.MjModel, mesh_id: int, base: np.ndarray, direction: np.ndarray, count: int
) -> tuple[np.ndarray, np.ndarray]:
    start, number = model.mesh_vertadr[mesh_id], model.mesh_vertnum[mesh_id]
    vertices = np.asarray(model.mesh_vert[start : start + number], dtype=float)
    hull = ConvexHull(vertices)
    low, high = np.full(count, -np.inf), np.full(count, np.inf)
    for normal_x, normal_y, normal_z, offset in hull.equations:  # normal . q + offset <= 0
        normal = np.array([normal_x, normal_y, normal_z])
        rate = float(normal @ direction)
        value = base @ normal + offset
        if abs(rate) < 1e-12:
            outside = value > 0
            low[outside], high[outside] = 1.0, 0.0
        elif rate > 0:
            high = np.minimum(high, -value / rate)
        else:
            low = np.maximum(low, -value / rate)
    empty = low > high
    low[empty], high[empty] = 1.0, 0.0
    return low, high
