"""RRT local planner over point clouds in the ground plane (thesis section 8.2), pure and seeded.

The tree grows from the start over the traversable cloud: every node and every edge (sampled every
`edge_resolution`) must have a traversable point within `epsilon` and no obstacle point within
`robot_radius` (`CloudMap` states the exact rule and its downsampling). Targets are drawn from the
traversable cloud (one point per 0.2 m cell, so sampling is uniform over seen ground rather than
dense next to the LiDAR), or are the goal with probability `goal_bias`; the tree steps at most
epsilon toward them. After every extension the planner tries to connect the new node straight to
the goal (the thesis' variant). `mode="connect"` grows a second tree from the goal and joins the
two (RRT-Connect); with a goal that is not itself valid it falls back to the single tree.

Cases the navigator acts on (`RrtResult`):
  - goal_collision: an obstacle point within obstacle_radius (robot_radius + <= 4 cm, see
    `CloudMap`) of the goal; no search is made, path = [start] (skip the waypoint);
  - goal_reached: path ends at the goal, or at a node within goal_tolerance of it;
  - otherwise path ends at the tree node nearest the goal (go there, re-plan). This is the rule
    whenever the goal is not on seen ground (goal_visible False), and also beyond about 10 m of
    a single OS1-128 scan from 0.7 m: its ground rings lie more than 2 * epsilon apart there.
The start: support is waived within epsilon of it, and a start inside the obstacle margin (the
robot brushed past something) may only move away: within robot_radius of it a point is accepted
when no closer to an obstacle than the start itself (`start_escape`).

Speed: the single-tree search is one compiled loop (map_kernels.grow_tree) over the map's compiled
queries; RRT-Connect stays in Python over the same queries.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from husky_sim.planning import map_kernels
from husky_sim.planning.cloud_map import CloudMap, StartRule, as_point, start_fields
from husky_sim.planning.planner_config import RrtConfig  # re-exported


@dataclass(frozen=True)
class RrtTree:
    """The explored tree(s) for display: nodes (M, 2) world xy, parents (M,), -1 for a root."""

    nodes: np.ndarray
    parents: np.ndarray

    def edges(self) -> np.ndarray:
        """Line segments (E, 2, 2): [parent xy, child xy] for every non-root node."""
        children = np.flatnonzero(self.parents >= 0)
        return np.stack([self.nodes[self.parents[children]], self.nodes[children]], axis=1)


@dataclass(frozen=True)
class RrtResult:
    """One plan. `path` (N, 2) world xy runs from the start to the goal when `goal_reached`, else
    to the tree node nearest the goal; it is [start] alone when `goal_collision`."""

    goal_collision: bool
    goal_reached: bool
    path: np.ndarray
    tree: RrtTree
    nodes_used: int
    iterations: int
    time_s: float  # wall time of the whole call, map building included
    start_clearance: float  # m to the nearest obstacle point (inf without obstacles)
    start_escape: bool  # the start was inside the margin and the relaxed rule applied
    goal_visible: bool  # the goal itself is valid (seen ground, clear)
    cloud_map: CloudMap = field(repr=False, compare=False)  # reuse it to smooth the path


def build_cloud_map(
    traversable: np.ndarray,
    obstacles: np.ndarray,
    config: RrtConfig,
    include: tuple[np.ndarray, ...] = (),
) -> CloudMap:
    """The validity map of two (N, 3) world-frame clouds for `config`."""
    return CloudMap(
        traversable,
        obstacles,
        support_radius=config.epsilon,
        robot_radius=config.robot_radius,
        edge_resolution=config.edge_resolution,
        grid_resolution=config.grid_resolution,
        obstacle_voxel=config.obstacle_voxel,
        include=include,
    )


def plan_rrt(
    start: np.ndarray,
    goal: np.ndarray,
    traversable: np.ndarray,
    obstacles: np.ndarray,
    rng: np.random.Generator,
    config: RrtConfig = RrtConfig(),  # noqa: B008 - frozen, immutable
) -> RrtResult:
    """Plan from `start` to `goal` (world xy, m) over traversable / obstacle clouds (N, 3)."""
    began = time.perf_counter()
    start_xy, goal_xy = as_point(start, "start"), as_point(goal, "goal")
    cloud_map = build_cloud_map(traversable, obstacles, config, include=(start_xy, goal_xy))
    return plan_rrt_on_map(start_xy, goal_xy, cloud_map, rng, config, began=began)


def plan_rrt_on_map(
    start: np.ndarray,
    goal: np.ndarray,
    cloud_map: CloudMap,
    rng: np.random.Generator,
    config: RrtConfig = RrtConfig(),  # noqa: B008 - frozen, immutable
    began: float | None = None,
) -> RrtResult:
    """Plan on a prebuilt map (from `build_cloud_map` with the same config)."""
    began = time.perf_counter() if began is None else began
    if not isinstance(rng, np.random.Generator):
        raise TypeError("rng: expected a numpy.random.Generator")
    start, goal = as_point(start, "start"), as_point(goal, "goal")
    rule = cloud_map.start_rule(start)
    start_clearance = float(cloud_map.clearance(start)[0])
    goal_collision = float(cloud_map.clearance(goal)[0]) <= cloud_map.obstacle_radius
    goal_visible = not goal_collision and bool(cloud_map.valid(goal, rule)[0])
    trees = [_Tree(start, config.max_nodes + 1)]
    path, reached, iterations = None, False, 0
    if not goal_collision and np.hypot(*(goal - start)) <= config.goal_tolerance:
        path, reached = start[None, :], True  # already there
    elif rule is None:
        path = start[None, :]  # the start lies beyond the grid: > 10 m from any seen ground
    elif not goal_collision and config.mode == "connect" and goal_visible:
        trees.append(_Tree(goal, config.max_nodes + 1))
        path, iterations = _grow_connect(trees, cloud_map, rng, config, rule)
        reached = path is not None
    elif not goal_collision:
        end, reached, iterations = _grow(trees[0], goal, goal_visible, cloud_map, rng, config, rule)
        path = trees[0].path_to(end) if reached else None
    if path is None:
        path = trees[0].path_to(trees[0].nearest(goal[0], goal[1]))
    return RrtResult(
        goal_collision=goal_collision,
        goal_reached=reached,
        path=path,
        tree=_merge(trees),
        nodes_used=sum(tree.size for tree in trees),
        iterations=iterations,
        time_s=time.perf_counter() - began,
        start_clearance=start_clearance,
        start_escape=rule is not None and rule.clearance is not None,
        goal_visible=goal_visible,
        cloud_map=cloud_map,
    )


class _Tree:
    """Preallocated node arrays with brute-force nearest search (about 10 us at 1000 nodes)."""

    def __init__(self, root: np.ndarray, capacity: int) -> None:
        self.xs = np.empty(capacity)
        self.ys = np.empty(capacity)
        self.parents = np.empty(capacity, dtype=np.intp)
        self.xs[0], self.ys[0], self.parents[0] = root[0], root[1], -1
        self.x_list, self.y_list = [float(root[0])], [float(root[1])]  # fast scalar access
        self.size = 1

    def add(self, x: float, y: float, parent: int) -> int:
        index = self.size
        self.xs[index], self.ys[index], self.parents[index] = x, y, parent
        self.x_list.append(float(x))
        self.y_list.append(float(y))
        self.size += 1
        return index

    def truncate(self, size: int) -> None:
        """Drop every node from index `size` on."""
        self.size = size
        del self.x_list[size:], self.y_list[size:]

    def point(self, index: int) -> np.ndarray:
        return np.array([self.xs[index], self.ys[index]])

    def nearest(self, x: float, y: float) -> int:
        dx = self.xs[: self.size] - x
        dy = self.ys[: self.size] - y
        return int(np.argmin(dx * dx + dy * dy))

    def path_to(self, index: int) -> np.ndarray:
        chain = []
        while index >= 0:
            chain.append(index)
            index = int(self.parents[index])
        chain.reverse()
        return np.column_stack([self.xs[chain], self.ys[chain]])


class _TargetStream:
    """One target at a time from blocks drawn up front (numpy calls cost more than the draws)."""

    def __init__(self, rng: np.random.Generator, points: np.ndarray, goal_bias: float) -> None:
        self.rng, self.points, self.goal_bias = rng, points, goal_bias
        self.queue: list[tuple[float, bool]] = []

    def next(self, goal: tuple[float, float]) -> tuple[float, float]:
        """A traversable point, or `goal` with probability goal_bias."""
        if not self.queue:
            picks = self.points[(self.rng.random(64) * len(self.points)).astype(np.intp)]
            use_goal = self.rng.random(64) < self.goal_bias
            self.queue = list(zip(picks.tolist(), use_goal.tolist(), strict=True))[::-1]
        point, use_goal = self.queue.pop()
        return goal if use_goal else (point[0], point[1])


def _extend(
    tree: _Tree,
    near: int,
    target: tuple[float, float],
    cloud_map: CloudMap,
    step: float,
    rule: StartRule | None,
) -> int:
    """Step from node `near` toward `target`; the new node's index, or -1 if blocked."""
    x, y = tree.x_list[near], tree.y_list[near]
    dx, dy = target[0] - x, target[1] - y
    length = math.hypot(dx, dy)
    if length < 1e-9:
        return -1
    scale = min(1.0, step / length)
    new = (x + dx * scale, y + dy * scale)
    if not cloud_map.segment_valid((x, y), new, rule):
        return -1
    return tree.add(new[0], new[1], near)


def _grow(
    tree: _Tree,
    goal: np.ndarray,
    goal_visible: bool,
    cloud_map: CloudMap,
    rng: np.random.Generator,
    config: RrtConfig,
    rule: StartRule | None,
) -> tuple[int, bool, int]:
    """Single-tree RRT with goal connection (map_kernels.grow_tree): (end, reached, iterations).

    All max_iterations targets are drawn up front (two uniform draws each: goal or not, which
    traversable point), so the random stream consumed never depends on the tree.
    """
    count = config.max_iterations
    use_goal = rng.random(count) < config.goal_bias
    points = cloud_map.traversable_points
    # Scaled uniforms, not rng.integers: the latter costs ~40 us a call here.
    targets = points[(rng.random(count) * len(points)).astype(np.intp)]
    targets[use_goal] = goal
    size, end, reached, iterations = map_kernels.grow_tree(
        tree.xs,
        tree.ys,
        tree.parents,
        np.ascontiguousarray(targets),
        float(goal[0]),
        float(goal[1]),
        config.connect_to_goal and goal_visible,
        config.epsilon,
        config.goal_tolerance,
        config.max_nodes,
        cloud_map.edge_resolution,
        cloud_map.grid_fields,
        start_fields(rule),
    )
    tree.size = size
    tree.x_list, tree.y_list = tree.xs[:size].tolist(), tree.ys[:size].tolist()
    return end, reached, iterations


def _grow_connect(
    trees: list[_Tree],
    cloud_map: CloudMap,
    rng: np.random.Generator,
    config: RrtConfig,
    rule: StartRule | None,
) -> tuple[np.ndarray | None, int]:
    """RRT-Connect: trees[0] from the start, trees[1] from the goal, taking turns to extend
    toward a target while the other greedily connects toward the new node, in steps of epsilon
    along the valid part of the straight line. Returns (path or None, iterations)."""
    if cloud_map.segment_valid(trees[0].point(0), trees[1].point(0), rule):
        trees[1].add(trees[0].xs[0], trees[0].ys[0], 0)
        return _joined_path(trees, 0, trees[1].size - 1), 0
    stream = _TargetStream(rng, cloud_map.traversable_points, config.goal_bias)
    for iteration in range(1, config.max_iterations + 1):
        grow, other = trees[(iteration - 1) % 2], trees[iteration % 2]
        target = stream.next((other.x_list[0], other.y_list[0]))
        near = grow.nearest(target[0], target[1])
        new = _extend(grow, near, target, cloud_map, config.epsilon, rule)
        if new < 0:
            continue
        point = (grow.x_list[new], grow.y_list[new])
        joined = _connect(other, point, cloud_map, config, rule, trees)
        if joined >= 0:
            start_node, goal_node = (new, joined) if grow is trees[0] else (joined, new)
            return _joined_path(trees, start_node, goal_node), iteration
        if trees[0].size + trees[1].size >= config.max_nodes:
            return None, iteration
    return None, config.max_iterations


def _connect(
    tree: _Tree,
    point: tuple[float, float],
    cloud_map: CloudMap,
    config: RrtConfig,
    rule: StartRule | None,
    trees: list[_Tree],
) -> int:
    """Extend `tree` toward `point` in steps of epsilon until it gets there (the node holding
    `point`) or is blocked or out of nodes (-1)."""
    near = tree.nearest(point[0], point[1])
    while trees[0].size + trees[1].size < config.max_nodes:
        x, y = tree.x_list[near], tree.y_list[near]
        dx, dy = point[0] - x, point[1] - y
        length = math.hypot(dx, dy)
        arrived = length <= config.epsilon
        scale = 1.0 if arrived else config.epsilon / length
        new = (x + dx * scale, y + dy * scale)
        if not cloud_map.segment_valid((x, y), new, rule):
            return -1
        near = tree.add(new[0], new[1], near)
        if arrived:
            return near
    return -1


def _joined_path(trees: list[_Tree], start_node: int, goal_node: int) -> np.ndarray:
    """Start-tree chain to `start_node`, then the goal-tree chain from `goal_node` back to the
    goal; both nodes hold the same point, which appears once."""
    return np.vstack([trees[0].path_to(start_node), trees[1].path_to(goal_node)[::-1][1:]])


def _merge(trees: list[_Tree]) -> RrtTree:
    nodes, parents, offset = [], [], 0
    for tree in trees:
        nodes.append(np.column_stack([tree.xs[: tree.size], tree.ys[: tree.size]]))
        own = tree.parents[: tree.size].copy()
        own[own >= 0] += offset
        parents.append(own)
        offset += tree.size
    return RrtTree(np.vstack(nodes), np.concatenate(parents))
