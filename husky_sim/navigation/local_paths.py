"""Cutting an RRT result into the local path the navigator follows.

`local_path` classifies a plan (reached / not reached / unreachable) and makes its path:
`escape_path` picks a way out of a pocket from the search tree, `trim` drops the last metres of
a path to an unseen goal's nearest node (they end at the edge of what was seen), and `truncate`
keeps only the first metres of one (beyond them the ground was seen from afar, sparsely).
`path_side` and `cost_to_goal` let continuous mode keep to the side its detour takes, and
`cut_at` gives the stretch of a path it re-checks.
"""

from __future__ import annotations

import numpy as np

from husky_sim.navigation.mission_config import NavigatorConfig
from husky_sim.planning.cloud_map import CloudMap
from husky_sim.planning.rrt import RrtResult
from husky_sim.planning.smoothing import arc_lengths, decimate, smooth_path


def local_path(
    result: RrtResult,
    start: tuple[float, float],
    goal: tuple[float, float],
    cloud_map: CloudMap,
    config: NavigatorConfig,
    escape: bool,
    committed: bool = False,
    looked_from: np.ndarray | None = None,
) -> tuple[str, np.ndarray]:
    """The plan's case (`reached`, `not_reached`, `unreachable`) and the path (K, 2) m, world
    frame, from `start` that the robot follows: the smoothed, decimated RRT path; to the node
    nearest an unseen goal (`escape`: among those escape_distance_m away, from the start and,
    where the tree has such nodes, from every point in `looked_from`), less its last
    trim_unreached_m (and at most max_unreached_path_m long in stop_and_plan, or when
    `committed`: followed to its end unchecked); only the start when the goal is inside an
    obstacle."""
    if result.goal_collision:
        return "unreachable", np.array([start])
    case = "reached" if result.goal_reached else "not_reached"
    path = result.path
    if case == "not_reached" and escape:
        path = escape_path(result.tree, goal, config.escape_distance_m, path, looked_from)
    if case == "not_reached":
        path = trim(path, config.trim_unreached_m)
        if config.mode == "stop_and_plan" or committed:
            path = truncate(path, config.max_unreached_path_m)
    if len(path) >= 2:
        path = smooth_path(path, cloud_map, config.smoothing)
        path = decimate(path, config.path_spacing_m, cloud_map)
    return case, path


def escape_path(
    tree, goal, distance: float, fallback: np.ndarray, looked_from: np.ndarray | None = None
) -> np.ndarray:
    """Root-to-node path of the start tree's node nearest `goal` among those at least
    `distance` from the root; `fallback` when the tree has no such node. `looked_from` (K, 2):
    where this visit planned before; nodes `distance` from all of them go first, so that a
    robot along a wide obstacle (a row of parked cars) moves on toward its ends instead of
    back to where it already looked."""
    nodes, parents = tree.nodes, tree.parents
    rooted = np.zeros(len(nodes), dtype=bool)  # nodes of the tree grown from node 0
    rooted[0] = True
    for index in range(1, len(nodes)):  # parents precede children in both trees
        rooted[index] = parents[index] >= 0 and rooted[parents[index]]
    away = rooted & (np.hypot(*(nodes - nodes[0]).T) >= distance)
    if not away.any():
        return fallback
    if looked_from is not None and len(looked_from):
        offsets = nodes[:, None, :] - np.asarray(looked_from)[None, :, :]  # (nodes, looks, 2)
        gaps = np.hypot(offsets[..., 0], offsets[..., 1]).min(axis=1)
        unseen = away & (gaps >= distance)
        if unseen.any():
            away = unseen
    candidates = np.flatnonzero(away)
    index = int(candidates[np.argmin(np.hypot(*(nodes[candidates] - np.asarray(goal)).T))])
    chain = []
    while index >= 0:
        chain.append(index)
        index = int(parents[index])
    return nodes[chain[::-1]]


def truncate(path: np.ndarray, length: float) -> np.ndarray:
    """The path's first `length` metres (its vertices up to there, the start always kept)."""
    if len(path) <= 2:
        return path
    keep = arc_lengths(path) <= length
    keep[:2] = True
    return path[keep]


def trim(path: np.ndarray, length: float) -> np.ndarray:
    """The path less its last `length` metres (at least the start and one more point kept)."""
    if len(path) <= 2 or length <= 0:
        return path
    along = arc_lengths(path)
    keep = along[-1] - along >= length
    keep[:2] = True
    return path[keep]


def path_side(
    path: np.ndarray, start: tuple[float, float], goal: tuple[float, float], min_offset: float
) -> int:
    """Which side of the line start -> goal the path (K, 2) m passes: +1 left, -1 right, by the
    sign of its point farthest from the line; 0 when that point is nearer than `min_offset` (m)
    (a straight path takes no side) or the goal is at the start."""
    along = np.asarray(goal, dtype=float) - np.asarray(start, dtype=float)
    length = float(np.hypot(*along))
    if len(path) < 2 or length < 1e-9:
        return 0
    offsets = (along[0] * (path[:, 1] - start[1]) - along[1] * (path[:, 0] - start[0])) / length
    farthest = float(offsets[int(np.argmax(np.abs(offsets)))])
    if abs(farthest) < min_offset:
        return 0
    return 1 if farthest > 0 else -1


def cost_to_goal(path: np.ndarray, goal: tuple[float, float]) -> float:
    """A path's length (m) plus the straight line from its end to the goal: what it takes to
    the goal at least (all of it for a path that ends there)."""
    end = path[-1]
    return float(arc_lengths(path)[-1]) + float(np.hypot(goal[0] - end[0], goal[1] - end[1]))


def cut_at(path: np.ndarray, length: float) -> np.ndarray:
    """The path's (K, 2) first `length` metres, ending exactly there (the whole path when it is
    shorter)."""
    along = arc_lengths(path)
    if along[-1] <= length:
        return path
    last = int(np.searchsorted(along, length, side="right"))  # first vertex beyond `length`
    share = (length - along[last - 1]) / (along[last] - along[last - 1])
    end = path[last - 1] + share * (path[last] - path[last - 1])
    return np.vstack([path[:last], end])
