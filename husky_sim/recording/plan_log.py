"""A navigator plan in the rerun recording: the RRT tree, the smoothed path, the goal and the
classified cloud it was planned on (traversable green, obstacle red; 1 point in 4)."""

from __future__ import annotations

import numpy as np


def log_plan(recorder, record) -> None:
    """Log a navigator PlanRecord (its cloud only when it kept one) through `recorder`."""
    if not recorder.enabled:
        return
    import rerun as rr

    if record.result is not None and len(record.result.tree.nodes) > 1:
        edges = record.result.tree.edges()
        lifted = np.concatenate([edges, np.full(edges.shape[:2] + (1,), 0.1)], axis=2)
        recorder.log(
            "world/plan/rrt/tree", rr.LineStrips3D(lifted, colors=[[150, 150, 255]], radii=0.01)
        )
    path = np.column_stack([record.path, np.full(len(record.path), 0.15)])
    recorder.log("world/plan/rrt/path", rr.LineStrips3D([path], colors=[[255, 0, 200]], radii=0.04))
    recorder.log(
        "world/plan/goal", rr.Points3D([[*record.goal, 0.3]], radii=0.25, colors=[[255, 0, 0]])
    )
    if record.traversable is not None:
        points = np.vstack([record.traversable[::4], record.obstacles[::4]])
        colors = np.vstack(
            [
                np.tile([60, 200, 60], (len(record.traversable[::4]), 1)),
                np.tile([220, 50, 50], (len(record.obstacles[::4]), 1)),
            ]
        )
        recorder.log(
            "world/plan/cloud", rr.Points3D(points, colors=colors.astype(np.uint8), radii=0.03)
        )
