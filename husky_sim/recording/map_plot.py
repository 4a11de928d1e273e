"""PNG of an OSM map (roads, buildings, parkings, trees), a planned global path and a driven track.

Drawn with matplotlib's object API on an Agg canvas (no pyplot, so no global figure state and
no display needed). Everything is in local ENU metres (x east, y north) of the map's frame.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from husky_sim.maps.osm import OsmMap
from husky_sim.planning.roadgraph import GlobalPath

_ROAD_WIDTH_PT = {"service": 3.0, "residential": 3.5, "pedestrian": 2.5}
_DEFAULT_ROAD_WIDTH_PT = 1.4


def plot_map(
    osm_map: OsmMap,
    out_path: str | Path,
    path: GlobalPath | None = None,
    track_xy: np.ndarray | None = None,
    title: str | None = None,
    label_buildings: bool = True,
    dpi: int = 150,
) -> Path:
    """Write a PNG of `osm_map`, optionally with `path` (blue) and a driven `track_xy` (red,
    (N, 2) local metres), and return its path. Buildings are labelled by name."""
    figure = Figure(figsize=(8.0, 7.0), dpi=dpi)
    FigureCanvasAgg(figure)
    axes = figure.add_subplot(1, 1, 1)
    _draw_areas(axes, osm_map, label_buildings)
    for road in osm_map.roads:
        width = _ROAD_WIDTH_PT.get(road.highway, _DEFAULT_ROAD_WIDTH_PT)
        axes.plot(
            road.points[:, 0],
            road.points[:, 1],
            color="0.55",
            linewidth=width,
            zorder=2,
            solid_capstyle="round",
        )
        if road.oneway:
            _draw_oneway_arrow(axes, road.points)
    if osm_map.trees:
        trees = np.array([[tree.x, tree.y] for tree in osm_map.trees])
        axes.scatter(trees[:, 0], trees[:, 1], s=14, color="forestgreen", zorder=3, label="tree")
    if path is not None:
        _draw_path(axes, path)
    if track_xy is not None and len(track_xy):
        track = np.asarray(track_xy, dtype=float).reshape(-1, 2)
        axes.plot(
            track[:, 0], track[:, 1], color="tab:red", linewidth=1.4, zorder=5, label="driven track"
        )
    axes.set_aspect("equal")
    axes.set_xlabel("x east (m)")
    axes.set_ylabel("y north (m)")
    axes.grid(True, linewidth=0.3, alpha=0.5)
    if title:
        axes.set_title(title)
    if axes.get_legend_handles_labels()[0]:
        axes.legend(loc="best", fontsize=8, framealpha=0.9)
    figure.tight_layout()
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out_path, format="png")
    return out_path


def _draw_areas(axes, osm_map: OsmMap, label_buildings: bool) -> None:
    for parking in osm_map.parkings:
        axes.add_patch(
            Polygon(
                parking.footprint,
                closed=True,
                facecolor="0.88",
                edgecolor="0.6",
                linewidth=0.6,
                hatch="..",
                zorder=1,
            )
        )
    for building in osm_map.buildings:
        axes.add_patch(
            Polygon(
                building.footprint,
                closed=True,
                facecolor="burlywood",
                edgecolor="saddlebrown",
                linewidth=0.8,
                zorder=1,
            )
        )
        if label_buildings and building.name:
            center = building.footprint.mean(axis=0)
            axes.text(
                center[0], center[1], building.name, fontsize=6, ha="center", va="center", zorder=6
            )
    extent = osm_map.extent()
    margin = 10.0
    axes.set_xlim(extent[0] - margin, extent[2] + margin)
    axes.set_ylim(extent[1] - margin, extent[3] + margin)


def _draw_oneway_arrow(axes, points: np.ndarray) -> None:
    middle = len(points) // 2
    start, end = points[max(middle - 1, 0)], points[min(middle, len(points) - 1)]
    if np.allclose(start, end):
        return
    axes.annotate(
        "",
        xy=end,
        xytext=start,
        zorder=3,
        arrowprops={"arrowstyle": "->", "color": "0.3", "linewidth": 1.0},
    )


def _draw_path(axes, path: GlobalPath) -> None:
    points = path.points_xy
    axes.plot(
        points[:, 0],
        points[:, 1],
        color="tab:blue",
        linewidth=2.6,
        zorder=4,
        label=f"global path ({path.length_m:.0f} m)",
    )
    axes.scatter(
        *path.origin.xy,
        s=50,
        marker="o",
        color="tab:blue",
        edgecolor="white",
        zorder=6,
        label="start",
    )
    axes.scatter(
        *path.goal.xy, s=80, marker="*", color="gold", edgecolor="black", zorder=6, label="goal"
    )
