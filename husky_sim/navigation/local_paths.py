"""Cutting an RRT result into the local path the navigator follows.

`escape_path` picks a way out of a pocket from the search tree, `trim` drops the last metres of
a path to an unseen goal's nearest node (they end at the edge of what was seen), and `truncate`
keeps only the first metres of one (beyond them the ground was seen from afar, sparsely).
"""

from __future__ import annotations

import numpy as np

from husky_sim.planning.smoothing import arc_lengths


def escape_path(tree, goal, distance: float, fallback: np.ndarray) -> np.ndarray:
    """Root-to-node path of the start tree's node nearest `goal` among those at least
    `distance` from the root; `fallback` when the tree has no such node."""
    nodes, parents = tree.nodes, tree.parents
    rooted = np.zeros(len(nodes), dtype=bool)  # nodes of the tree grown from node 0
    rooted[0] = True
    for index in range(1, len(nodes)):  # parents precede children in both trees
        rooted[index] = parents[index] >= 0 and rooted[parents[index]]
    away = rooted & (np.hypot(*(nodes - nodes[0]).T) >= distance)
    if not away.any():
        return fallback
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
