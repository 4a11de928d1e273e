"""course.png: a course from above (world frame, ENU metres) on an Agg canvas (no pyplot).

Obstacle footprints as the sweep figures draw them (husky_sim.sweep_figures.draw_obstacles), the
route (dashed), each leg's shortest collision-free path on the ground truth (green), the
waypoints with their 0.5 m reach circles and numbers, the start and its heading, and each
feature's kind at its centre.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from husky_sim.courses.generator import REACH_WITHIN_M, Course
from husky_sim.recording.outputs import atomic_write_bytes

_LABELS = {
    "rock": "rock",
    "box": "crate",
    "wall": "wall",
    "hiding_wall": "hiding wall",
    "u_trap": "U trap",
    "tree_row": "tree row",
    "tree_stand": "tree stand",
    "car_row": "cars",
    "narrow_gap": "narrow gap",
    "goal_by_obstacle": "goal by obstacle",
}


def course_figure(course: Course, path: Path) -> Path:
    """Draw the course into `path` (PNG, written atomically); returns `path`."""
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Rectangle

    from husky_sim.sim.world import PlacedObstacle
    from husky_sim.sweep_figures import draw_obstacles

    figure = Figure(figsize=(8, 8), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.add_subplot()
    half_x, half_y = course.world.half_extent
    axes.add_patch(
        Rectangle((-half_x, -half_y), 2 * half_x, 2 * half_y, fill=False, edgecolor="grey")
    )
    placed = [
        PlacedObstacle(item.type, item.pos[0], item.pos[1], item.yaw, item.extents)
        for item in course.world.obstacles
    ]
    draw_obstacles(axes, placed)
    route = np.array([(course.start.x, course.start.y), *course.waypoints])
    axes.plot(route[:, 0], route[:, 1], "--", color="steelblue", linewidth=1.2, label="route")
    if course.occupancy is not None:
        for index, leg in enumerate(course.legs):
            shortest = course.occupancy.shortest_path(leg.start, leg.goal, within=REACH_WITHIN_M)
            if shortest is not None:
                axes.plot(
                    shortest[:, 0],
                    shortest[:, 1],
                    color="forestgreen",
                    linewidth=1.0,
                    label="shortest free path" if index == 0 else None,
                )
    for number, (x, y) in enumerate(course.waypoints, start=1):
        axes.add_patch(Circle((x, y), REACH_WITHIN_M, fill=False, edgecolor="navy"))
        axes.annotate(str(number), (x, y), xytext=(4, 4), textcoords="offset points", fontsize=9)
    start = course.start
    axes.plot([start.x], [start.y], marker="o", color="crimson", label="start")
    axes.arrow(
        start.x, start.y, 2.0 * math.cos(start.yaw), 2.0 * math.sin(start.yaw),
        color="crimson", width=0.12, length_includes_head=True,
    )  # fmt: skip
    for feature in course.features:
        axes.annotate(
            _LABELS[feature.kind],
            feature.centre,
            fontsize=7,
            color="dimgrey",
            ha="center",
            va="center",
        )
    terrain = course.world.terrain
    ground = (
        "flat ground"
        if terrain.type == "flat"
        else f"fractal ground {terrain.amplitude:.2f} m, roughness {terrain.roughness:.2f}"
    )
    axes.set_title(
        f"{course.name}: {len(course.waypoints)} waypoints, {course.shortest_length_m:.1f} m "
        f"shortest, {len(course.world.obstacles)} obstacles, {ground}",
        fontsize=9,
    )
    axes.set_xlim(-half_x - 1, half_x + 1)
    axes.set_ylim(-half_y - 1, half_y + 1)
    axes.set_aspect("equal")
    axes.set_xlabel("x east (m)")
    axes.set_ylabel("y north (m)")
    axes.legend(loc="upper right", fontsize=8)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110)
    atomic_write_bytes(path, buffer.getvalue())
    return path
