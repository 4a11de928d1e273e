"""Road graph from OSM `highway` ways; snapping; Dijkstra shortest path by length (section 6.2).

Graph: a `networkx.DiGraph` whose nodes are OSM node ids (attributes `x`, `y` local ENU metres,
`lat`, `lon` degrees) and whose edges join consecutive nodes of a way, in both directions
unless the way is one-way. Every intermediate way node is kept (the thesis loaded its graph
with `simplify=False`), so a path follows the real geometry and every edge is one straight
segment. Edge weight `length_m` is the straight-line length in the local UTM-based frame,
which differs from the geodesic length by the UTM scale factor (under 0.05 % on the campus).

Snapping: origin and goal go to the nearest point on the nearest edge, not to the nearest
node. On a graph with long edges the nearest node can lie tens of metres away, or behind the
robot, so the path would start by driving back to it; projecting onto the edge and splitting
that edge virtually (two temporary edges with the exact partial lengths, on a copy of the graph)
makes the path start where the robot already is and makes the reported length the true
length. A point within `_ENDPOINT_TOLERANCE_M` (1 cm) of a node snaps to that node.
"""

from __future__ import annotations

import csv
from collections.abc import Hashable
from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path

import networkx as nx
import numpy as np

from husky_sim.config import constrained
from husky_sim.errors import InputError
from husky_sim.geo import LocalFrame
from husky_sim.maps.osm import Building, OsmMap

_ENDPOINT_TOLERANCE_M = 0.01
_WEIGHT = "length_m"


@dataclass(frozen=True)
class RoadGraphConfig:
    """Global-planner settings. max_snap_distance_m: farthest a start or goal may be from a
    road (m); farther is an input error rather than a path that starts off-road."""

    max_snap_distance_m: float = constrained(30.0, positive=True)


@dataclass(frozen=True, eq=False)
class SnappedPoint:
    """`query_xy` (local m) moved onto the road: `xy` lies on segment `segment` (an index into
    `RoadGraph.segment_nodes`) at `fraction` (0 at its first node, 1 at its second), and
    `distance_m` = |xy - query_xy|. For a building's access point, `query_xy` is the point of
    the building (entrance or outline) nearest the road."""

    query_xy: np.ndarray
    xy: np.ndarray
    distance_m: float
    segment: int
    fraction: float


@dataclass(frozen=True, eq=False)
class GlobalPath:
    """A shortest path from `origin.xy` to `goal.xy` over the roads.

    points_xy: (N, 2) local metres; latlon: (N, 2) degrees (latitude, longitude); node_ids: the
    graph nodes passed, with "origin"/"goal" for virtual split points; length_m: along the path.
    """

    points_xy: np.ndarray
    latlon: np.ndarray
    node_ids: tuple[Hashable, ...]
    length_m: float
    origin: SnappedPoint
    goal: SnappedPoint

    @property
    def node_count(self) -> int:
        """Number of points (graph nodes, virtual ones included) on the path."""
        return len(self.node_ids)


@dataclass(frozen=True, eq=False)
class RoadGraph:
    """The directed road graph and its segments as arrays for vectorised snapping.

    segment_nodes: (M, 2) node ids of each undirected segment; segment_start / segment_end:
    (M, 2) local metres; forward / backward: (M,) bool, travel allowed first->second /
    second->first.
    """

    graph: nx.DiGraph
    frame: LocalFrame
    segment_nodes: np.ndarray
    segment_start: np.ndarray
    segment_end: np.ndarray
    forward: np.ndarray
    backward: np.ndarray

    def snap(self, xy, max_snap_distance_m: float, what: str = "point") -> SnappedPoint:
        """The nearest point on any road to `xy` (local m); InputError when farther than
        `max_snap_distance_m`. `what` names the point in the message ("origin", "goal")."""
        query = np.asarray(xy, dtype=float).reshape(2)
        if not np.all(np.isfinite(query)):
            raise InputError(f"{what}: expected finite local x, y in metres, got {query.tolist()}")
        direction = self.segment_end - self.segment_start
        squared = np.einsum("ij,ij->i", direction, direction)
        along = np.einsum("ij,ij->i", query - self.segment_start, direction)
        fraction = np.clip(
            np.divide(along, squared, out=np.zeros_like(along), where=squared > 0), 0, 1
        )
        projected = self.segment_start + fraction[:, None] * direction
        distances = np.linalg.norm(projected - query, axis=1)
        best = int(np.argmin(distances))
        # Within a centimetre of a node the point is the node: no sliver edges, exact ends.
        length = float(np.sqrt(squared[best]))
        if fraction[best] * length <= _ENDPOINT_TOLERANCE_M:
            fraction[best], projected[best] = 0.0, self.segment_start[best]
        elif (1.0 - fraction[best]) * length <= _ENDPOINT_TOLERANCE_M:
            fraction[best], projected[best] = 1.0, self.segment_end[best]
        distances[best] = float(np.linalg.norm(projected[best] - query))
        if distances[best] > max_snap_distance_m:
            raise InputError(
                f"{what} ({query[0]:.1f}, {query[1]:.1f}) m: nearest road is"
                f" {distances[best]:.1f} m away, more than max_snap_distance_m ="
                f" {max_snap_distance_m:g}"
            )
        return SnappedPoint(
            query, projected[best], float(distances[best]), best, float(fraction[best])
        )

    def access_point(self, building: Building, max_snap_distance_m: float) -> SnappedPoint:
        """The road point where a trip to `building` ends: the road point nearest to one of its
        `entrance` nodes if it has any, else the road point nearest to its footprint outline."""
        name = building.name or f"way {building.way_id}"
        sources = building.entrances if len(building.entrances) else building.footprint
        candidates = [self.snap(point, np.inf) for point in sources]
        if not len(building.entrances):
            # Between a road and an outline that do not cross, the closest pair of points has
            # a vertex of one of them; the outline's vertices are snapped above, so here every
            # road node is measured against the outline.
            node_xy = np.vstack([self.segment_start, self.segment_end])
            distance, outline_xy = _nearest_on_outline(node_xy, building.footprint)
            row = int(np.argmin(distance))
            on_road = self.snap(node_xy[row], np.inf)
            candidates.append(
                SnappedPoint(
                    outline_xy[row],
                    on_road.xy,
                    float(distance[row]),
                    on_road.segment,
                    on_road.fraction,
                )
            )
        best = min(candidates, key=lambda snapped: snapped.distance_m)
        if best.distance_m > max_snap_distance_m:
            raise InputError(
                f"building {name!r}: nearest road is {best.distance_m:.1f} m away, more than"
                f" max_snap_distance_m = {max_snap_distance_m:g}"
            )
        return best

    def shortest_path(self, origin_xy, goal_xy, max_snap_distance_m: float) -> GlobalPath:
        """Dijkstra by length from the road point nearest `origin_xy` to the one nearest
        `goal_xy` (local m); InputError when either is off the map or no path joins them."""
        origin = self.snap(origin_xy, max_snap_distance_m, "origin")
        goal = self.snap(goal_xy, max_snap_distance_m, "goal")
        return self.path_between(origin, goal)

    def path_between(self, origin: SnappedPoint, goal: SnappedPoint) -> GlobalPath:
        """Dijkstra by length between two already snapped road points."""
        graph, origin_node, goal_node = self._split(origin, goal)
        try:
            nodes = nx.dijkstra_path(graph, origin_node, goal_node, weight=_WEIGHT)
        except nx.NetworkXNoPath:
            start, end = origin.query_xy, goal.query_xy
            raise InputError(
                f"goal ({end[0]:.1f}, {end[1]:.1f}) m: not reachable from origin"
                f" ({start[0]:.1f}, {start[1]:.1f}) m over the road graph (disconnected roads,"
                " or one-way streets the wrong way)"
            ) from None
        points = np.array([[graph.nodes[n]["x"], graph.nodes[n]["y"]] for n in nodes], dtype=float)
        latlon = np.array([[graph.nodes[n]["lat"], graph.nodes[n]["lon"]] for n in nodes])
        length = sum(graph.edges[a, b][_WEIGHT] for a, b in pairwise(nodes))
        return GlobalPath(points, latlon, tuple(nodes), float(length), origin, goal)

    def _split(
        self, origin: SnappedPoint, goal: SnappedPoint
    ) -> tuple[nx.DiGraph, Hashable, Hashable]:
        """A copy of the graph with origin and goal inserted into their segments."""
        graph = self.graph.copy()
        placed: dict[str, Hashable] = {}
        on_segment: dict[int, list[tuple[float, Hashable]]] = {}
        for label, snapped in (("origin", origin), ("goal", goal)):
            first, second = (int(n) for n in self.segment_nodes[snapped.segment])
            if snapped.fraction == 0.0:
                placed[label] = first
            elif snapped.fraction == 1.0:
                placed[label] = second
            else:
                placed[label] = label
                latitude, longitude = self.frame.to_latlon(*snapped.xy)
                graph.add_node(
                    label,
                    x=float(snapped.xy[0]),
                    y=float(snapped.xy[1]),
                    lat=float(latitude),
                    lon=float(longitude),
                )
                along = snapped.fraction * self._segment_length(snapped.segment)
                on_segment.setdefault(snapped.segment, []).append((along, label))
        for segment, inserted in on_segment.items():
            self._chain(graph, segment, sorted(inserted, key=lambda item: item[0]))
        return graph, placed["origin"], placed["goal"]

    def _segment_length(self, segment: int) -> float:
        return float(np.linalg.norm(self.segment_end[segment] - self.segment_start[segment]))

    def _chain(
        self, graph: nx.DiGraph, segment: int, inserted: list[tuple[float, Hashable]]
    ) -> None:
        first, second = (int(n) for n in self.segment_nodes[segment])
        length = self._segment_length(segment)
        stops = [(0.0, first), *inserted, (length, second)]
        for (along_a, node_a), (along_b, node_b) in pairwise(stops):
            if self.forward[segment]:
                graph.add_edge(node_a, node_b, **{_WEIGHT: along_b - along_a})
            if self.backward[segment]:
                graph.add_edge(node_b, node_a, **{_WEIGHT: along_b - along_a})


def _nearest_on_outline(points: np.ndarray, polygon: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For (K, 2) points: (K,) distance (m) to the closed polygon's outline (not its inside)
    and (K, 2) the nearest outline points."""
    start = polygon
    direction = np.roll(polygon, -1, axis=0) - start
    squared = np.maximum(np.einsum("ij,ij->i", direction, direction), 1e-12)
    relative = points[:, None, :] - start[None, :, :]
    fraction = np.clip(np.einsum("kij,ij->ki", relative, direction) / squared, 0.0, 1.0)
    nearest = start[None] + fraction[..., None] * direction[None]
    distance = np.linalg.norm(points[:, None, :] - nearest, axis=2)
    edge = np.argmin(distance, axis=1)
    rows = np.arange(len(points))
    return distance[rows, edge], nearest[rows, edge]


def snap_target(
    road_graph: RoadGraph,
    osm_map: OsmMap,
    target: str | tuple[float, float] | np.ndarray,
    max_snap_distance_m: float,
    what: str,
) -> SnappedPoint:
    """A start or goal on the roads: a building name (its `access_point`) or local (x, y) m.
    `what` ("origin", "goal") names it in error messages."""
    if isinstance(target, str):
        building = osm_map.building_by_name(target, what)
        return road_graph.access_point(building, max_snap_distance_m)
    return road_graph.snap(target, max_snap_distance_m, what)


def build_road_graph(osm_map: OsmMap) -> RoadGraph:
    """The road graph of every `highway` way in `osm_map`; InputError when it has none."""
    if not osm_map.roads:
        where = f"{osm_map.source}: " if osm_map.source else ""
        raise InputError(f"{where}no highway ways (roads, paths, footways) in the OSM data")
    graph = nx.DiGraph()
    segments: dict[frozenset[int], int] = {}
    nodes, starts, ends, forward, backward = [], [], [], [], []
    for road in osm_map.roads:
        for node_id, (x, y), (lat, lon) in zip(
            road.node_ids, road.points, road.latlon, strict=True
        ):
            graph.add_node(node_id, x=float(x), y=float(y), lat=float(lat), lon=float(lon))
        for index in range(len(road.node_ids) - 1):
            a, b = road.node_ids[index], road.node_ids[index + 1]
            length = float(np.linalg.norm(road.points[index + 1] - road.points[index]))
            attributes = {_WEIGHT: length, "way_id": road.way_id, "highway": road.highway}
            graph.add_edge(a, b, **attributes)
            if not road.oneway:
                graph.add_edge(b, a, **attributes)
            key = frozenset((a, b))
            if key not in segments:
                segments[key] = len(nodes)
                nodes.append((a, b))
                starts.append(road.points[index])
                ends.append(road.points[index + 1])
                forward.append(False)
                backward.append(False)
            row = segments[key]
            same_order = nodes[row][0] == a
            forward[row] = forward[row] or same_order or not road.oneway
            backward[row] = backward[row] or not same_order or not road.oneway
    return RoadGraph(
        graph=graph,
        frame=osm_map.frame,
        segment_nodes=np.array(nodes, dtype=np.int64).reshape(-1, 2),
        segment_start=np.array(starts, dtype=float).reshape(-1, 2),
        segment_end=np.array(ends, dtype=float).reshape(-1, 2),
        forward=np.array(forward, dtype=bool),
        backward=np.array(backward, dtype=bool),
    )


def write_path_csv(path: GlobalPath, file: str | Path) -> Path:
    """Write the path's points as CSV with a `latitude,longitude` header (degrees, 9 decimals,
    about 0.1 mm), the route format the thesis recorded and the route follower reads."""
    file = Path(file)
    file.parent.mkdir(parents=True, exist_ok=True)
    with file.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(["latitude", "longitude"])
        for latitude, longitude in path.latlon:
            writer.writerow([f"{latitude:.9f}", f"{longitude:.9f}"])
    return file
