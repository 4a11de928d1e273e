"""Path smoothing for RRT paths: greedy shortcuts, then an optional B-spline, never into obstacles.

1. Shortcut: from each kept vertex jump to the farthest later vertex that the straight segment
   reaches validly (the `CloudMap` rule: support and clearance, sampled every edge_resolution).
2. Spline (optional): resample the shortcut polyline every `spacing` metres and fit a smoothing
   B-spline of degree min(3, points - 1), so 2- and 3-point paths work (the thesis' smoother failed
   there with "m > k must hold"); its RMS deviation from the polyline is about `tolerance`.
   Every spline segment is checked; where one is invalid, the polyline points replace the spline
   over that stretch (widened until the joins are valid too), and if that fails the polyline is
   returned. The output thus never leaves what the planner accepted: each of its segments is valid
   or lies on a segment of the input path.

All coordinates are world-frame xy in metres. The first point is the robot and gets the
planner's start rule (`CloudMap.start_rule`: no support needed right there, and a start inside
the obstacle margin may only move away).
"""

from __future__ import annotations

import numpy as np
from scipy import interpolate

from husky_sim.errors import InputError
from husky_sim.planning.cloud_map import CloudMap, StartRule
from husky_sim.planning.planner_config import SmoothingConfig  # re-exported


def smooth_path(
    path: np.ndarray,
    cloud_map: CloudMap,
    config: SmoothingConfig = SmoothingConfig(),  # noqa: B008 - frozen, immutable
) -> np.ndarray:
    """Smoothed copy (K, 2) of `path` (N, 2 or 3); the first and last points are kept exactly."""
    points = _as_path(path)
    if len(points) < 2:
        return points
    rule = cloud_map.start_rule(points[0])
    vertices = shortcut(points, cloud_map, rule) if config.shortcut else points
    if not config.spline:
        return vertices
    polyline = resample(vertices, config.spacing)
    if len(vertices) == 2:
        return polyline  # a straight line is already smooth
    curve = _fit_spline(polyline, config.tolerance)
    if curve is None:
        return polyline
    return _repair(curve, polyline, cloud_map, rule, config.repair_rounds)


def shortcut(points: np.ndarray, cloud_map: CloudMap, rule: StartRule | None = None) -> np.ndarray:
    """Greedy shortcuts: keep a vertex, jump to the farthest vertex reachable in a straight line.

    All candidate segments from one vertex are checked in one vectorised call; a failing
    candidate falls back to the next vertex of the input path, which is kept as it was."""
    kept = [0]
    last = len(points) - 1
    while kept[-1] < last:
        here = kept[-1]
        candidates = np.arange(last, here + 1, -1)  # farthest first; here + 1 needs no check
        if len(candidates):
            valid = cloud_map.segments_valid(
                np.broadcast_to(points[here], (len(candidates), 2)), points[candidates], rule
            )
            reachable = candidates[valid]
            kept.append(int(reachable[0]) if len(reachable) else here + 1)
        else:
            kept.append(here + 1)
    return points[kept]


def resample(vertices: np.ndarray, spacing: float) -> np.ndarray:
    """Points along the polyline at most `spacing` apart, every vertex included."""
    pieces = [vertices[:1]]
    for start, end in zip(vertices[:-1], vertices[1:], strict=True):
        count = max(1, int(np.ceil(np.hypot(*(end - start)) / spacing)))
        fractions = np.arange(1, count + 1) / count
        pieces.append(start + fractions[:, None] * (end - start))
    return np.vstack(pieces)


def arc_lengths(path: np.ndarray) -> np.ndarray:
    """Distance (m) along the polyline (N, 2) from its first point to each of its points."""
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path[:, :2], axis=0).T))])


def decimate(
    path: np.ndarray, spacing: float, cloud_map: CloudMap, rule: StartRule | None = None
) -> np.ndarray:
    """The path's vertices about `spacing` metres of arc apart, for a tracker to aim along.

    Keeps the first vertex at or past every multiple of `spacing` along the path, and both
    ends. A chord between two kept vertices that is not valid on `cloud_map` (a bend cut
    through an obstacle's margin) gets every vertex between them back, so the decimated path
    stays where the planner said the robot may go.
    """
    points = _as_path(path)
    if len(points) <= 2:
        return points
    bucket = np.floor(arc_lengths(points) / spacing)
    kept = np.flatnonzero(np.diff(bucket, prepend=-1.0) > 0)
    kept = np.unique(np.append(kept, len(points) - 1))
    if rule is None:
        rule = cloud_map.start_rule(points[0])
    valid = cloud_map.segments_valid(points[kept[:-1]], points[kept[1:]], rule)
    for first, last in zip(kept[:-1][~valid], kept[1:][~valid], strict=True):
        kept = np.union1d(kept, np.arange(first, last))
    return points[kept]


def _as_path(path: np.ndarray) -> np.ndarray:
    array = np.asarray(path, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] < 2 or len(array) == 0:
        raise InputError(f"path: expected an (N, 2) array with N >= 1, got shape {array.shape}")
    if not np.isfinite(array[:, :2]).all():
        raise InputError("path: NaN or infinite coordinates")
    points = array[:, :2]
    step = np.hypot(*np.diff(points, axis=0).T)
    return np.vstack([points[:1], points[1:][step > 1e-9]])  # no zero-length segments


def _fit_spline(polyline: np.ndarray, tolerance: float) -> np.ndarray | None:
    """Smoothing B-spline through the polyline, evaluated at its own arc-length parameters, with
    the end points pinned; None when scipy cannot fit it."""
    count = len(polyline)
    if count < 3:
        return None
    arc = arc_lengths(polyline)
    parameter = arc / arc[-1]
    degree = min(3, count - 1)  # splprep needs more points than the degree
    weights = np.ones(count)
    weights[[0, -1]] = 100.0  # hold the ends: the robot and the goal do not move
    try:
        knots, _ = interpolate.splprep(
            polyline.T, w=weights, u=parameter, k=degree, s=count * tolerance**2, quiet=1
        )
    except (ValueError, TypeError):
        return None
    curve = np.column_stack(interpolate.splev(parameter, knots))
    curve[0], curve[-1] = polyline[0], polyline[-1]
    return curve if np.isfinite(curve).all() else None


def _repair(
    curve: np.ndarray,
    polyline: np.ndarray,
    cloud_map: CloudMap,
    rule: StartRule | None,
    rounds: int,
) -> np.ndarray:
    """Replace invalid stretches of the spline with the polyline points they came from, blended
    over `_BLEND` points each side; widen and retry, or give the polyline up after `rounds`."""
    core = np.zeros(len(curve), dtype=bool)
    result = curve
    for _ in range(rounds + 1):
        weight = _blend_weights(core)
        result = (1 - weight)[:, None] * curve + weight[:, None] * polyline
        proven = (weight[:-1] == 1) & (weight[1:] == 1)  # polyline pieces need no proof
        bad = ~cloud_map.segments_valid(result[:-1], result[1:], rule) & ~proven
        if not bad.any():
            return result
        core[:-1] |= bad
        core[1:] |= bad
        core = np.convolve(core, np.ones(5), mode="same") > 0  # widen by two points each side
    return polyline


_BLEND = 3  # points over which a replaced stretch fades back into the spline


def _blend_weights(core: np.ndarray) -> np.ndarray:
    """1 on `core`, falling linearly to 0 over _BLEND points on each side."""
    if not core.any():
        return np.zeros(len(core))
    index = np.arange(len(core), dtype=float)
    before = np.maximum.accumulate(np.where(core, index, -np.inf))
    after = np.minimum.accumulate(np.where(core, index, np.inf)[::-1])[::-1]
    distance = np.minimum(index - before, after - index)
    return np.clip(1 - distance / (_BLEND + 1), 0.0, 1.0)
