"""Road graph: lengths in metres, one-way streets, snapping, Dijkstra, errors, the campus route."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from husky_sim.errors import InputError
from husky_sim.geo import LocalFrame
from husky_sim.maps.osm import load_osm, parse_osm_string
from husky_sim.planning.roadgraph import (
    RoadGraphConfig,
    build_road_graph,
    snap_target,
    write_path_csv,
)

CAMPUS = Path(__file__).resolve().parents[1] / "worlds" / "campus" / "campus.osm"
FRAME = LocalFrame()
FAR = 1e9  # a snap limit that never triggers
# Local metres -> lat/lon -> local metres through `utm`'s series loses up to ~0.1 mm.
ROUND_TRIP_M = 1e-3


def vincenty_m(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    """WGS84 geodesic distance (Vincenty's inverse formula), independent of utm."""
    a, f = 6378137.0, 1 / 298.257223563
    b = a * (1 - f)
    big_l = math.radians(lon2 - lon1)
    u1, u2 = (
        math.atan((1 - f) * math.tan(math.radians(lat1))),
        math.atan((1 - f) * math.tan(math.radians(lat2))),
    )
    lam = big_l
    for _ in range(200):
        sin_sigma = math.hypot(
            math.cos(u2) * math.sin(lam),
            math.cos(u1) * math.sin(u2) - math.sin(u1) * math.cos(u2) * math.cos(lam),
        )
        cos_sigma = math.sin(u1) * math.sin(u2) + math.cos(u1) * math.cos(u2) * math.cos(lam)
        sigma = math.atan2(sin_sigma, cos_sigma)
        sin_alpha = math.cos(u1) * math.cos(u2) * math.sin(lam) / sin_sigma
        cos2_alpha = 1 - sin_alpha**2
        cos_2sm = cos_sigma - 2 * math.sin(u1) * math.sin(u2) / cos2_alpha
        c = f / 16 * cos2_alpha * (4 + f * (4 - 3 * cos2_alpha))
        previous = lam
        lam = big_l + (1 - c) * f * sin_alpha * (
            sigma + c * sin_sigma * (cos_2sm + c * cos_sigma * (-1 + 2 * cos_2sm**2))
        )
        if abs(lam - previous) < 1e-13:
            break
    u_sq = cos2_alpha * (a**2 - b**2) / b**2
    big_a = 1 + u_sq / 16384 * (4096 + u_sq * (-768 + u_sq * (320 - 175 * u_sq)))
    big_b = u_sq / 1024 * (256 + u_sq * (-128 + u_sq * (74 - 47 * u_sq)))
    delta = (
        big_b
        * sin_sigma
        * (
            cos_2sm
            + big_b
            / 4
            * (
                cos_sigma * (-1 + 2 * cos_2sm**2)
                - big_b / 6 * cos_2sm * (-3 + 4 * sin_sigma**2) * (-3 + 4 * cos_2sm**2)
            )
        )
    )
    return b * big_a * (sigma - delta)


def osm_from_local(nodes: dict[int, tuple[float, float]], ways, node_tags=None) -> str:
    """OSM XML from node positions in local metres; ways: (id, refs, tags)."""
    lines = ["<osm>"]
    for node_id, (x, y) in nodes.items():
        lat, lon = FRAME.to_latlon(x, y)
        tags = "".join(
            f'<tag k="{k}" v="{v}"/>' for k, v in (node_tags or {}).get(node_id, {}).items()
        )
        lines.append(
            f'<node id="{node_id}" lat="{float(lat)!r}" lon="{float(lon)!r}">{tags}</node>'
        )
    for way_id, refs, tags in ways:
        body = "".join(f'<nd ref="{r}"/>' for r in refs)
        body += "".join(f'<tag k="{k}" v="{v}"/>' for k, v in tags.items())
        lines.append(f'<way id="{way_id}">{body}</way>')
    return "\n".join([*lines, "</osm>"])


def graph_of(nodes, ways):
    return build_road_graph(parse_osm_string(osm_from_local(nodes, ways), FRAME))


# A square block, 100 m a side, with a one-way diagonal shortcut from 1 to 3.
SQUARE = {1: (0.0, 0.0), 2: (100.0, 0.0), 3: (100.0, 100.0), 4: (0.0, 100.0)}
SQUARE_WAYS = [
    (10, [1, 2, 3], {"highway": "footway"}),
    (11, [3, 4, 1], {"highway": "footway"}),
    (12, [1, 3], {"highway": "service", "oneway": "yes"}),
]


def test_edge_lengths_match_the_geodesic() -> None:
    text = """<osm>
      <node id="1" lat="38.274883" lon="-0.685636"/>
      <node id="2" lat="38.276683" lon="-0.685636"/>
      <node id="3" lat="38.276683" lon="-0.682636"/>
      <node id="4" lat="38.272883" lon="-0.688636"/>
      <way id="9"><nd ref="1"/><nd ref="2"/><nd ref="3"/><nd ref="4"/>
        <tag k="highway" v="path"/></way>
    </osm>"""
    road_graph = build_road_graph(parse_osm_string(text, FRAME))
    graph = road_graph.graph
    for a, b in ((1, 2), (2, 3), (3, 4)):
        expected = vincenty_m(
            graph.nodes[a]["lat"],
            graph.nodes[a]["lon"],
            graph.nodes[b]["lat"],
            graph.nodes[b]["lon"],
        )
        assert expected > 190.0
        assert graph.edges[a, b]["length_m"] == pytest.approx(expected, rel=0.005)
        assert graph.edges[b, a]["length_m"] == graph.edges[a, b]["length_m"]
    # The UTM scale factor here (2.3 degrees from the zone's meridian) is about 1.0001.
    assert graph.edges[1, 2]["length_m"] == pytest.approx(
        vincenty_m(38.274883, -0.685636, 38.276683, -0.685636), rel=5e-4
    )


def test_oneway_edges_and_detour() -> None:
    road_graph = graph_of(SQUARE, SQUARE_WAYS)
    graph = road_graph.graph
    assert graph.has_edge(1, 3) and not graph.has_edge(3, 1)
    assert graph.has_edge(1, 2) and graph.has_edge(2, 1)
    forward = road_graph.shortest_path(SQUARE[1], SQUARE[3], FAR)
    backward = road_graph.shortest_path(SQUARE[3], SQUARE[1], FAR)
    assert forward.length_m == pytest.approx(100 * math.sqrt(2), abs=ROUND_TRIP_M)
    assert forward.node_ids == (1, 3) and forward.node_count == 2
    assert backward.length_m == pytest.approx(200.0, abs=ROUND_TRIP_M)
    assert backward.node_count == 3


def test_snapping_splits_the_nearest_edge() -> None:
    road_graph = graph_of(SQUARE, SQUARE_WAYS[:2])
    # 4 m south of the bottom edge at x = 30; 6 m east of the right edge at y = 80.
    path = road_graph.shortest_path((30.0, -4.0), (106.0, 80.0), max_snap_distance_m=10.0)
    assert path.origin.xy == pytest.approx((30.0, 0.0), abs=ROUND_TRIP_M)
    assert path.origin.distance_m == pytest.approx(4.0, abs=ROUND_TRIP_M)
    assert path.goal.xy == pytest.approx((100.0, 80.0), abs=ROUND_TRIP_M)
    assert path.length_m == pytest.approx(70.0 + 80.0, abs=ROUND_TRIP_M)
    np.testing.assert_allclose(path.points_xy, [[30, 0], [100, 0], [100, 80]], atol=ROUND_TRIP_M)
    assert path.node_ids == ("origin", 2, "goal")
    lat, lon = FRAME.to_latlon(30.0, 0.0)
    assert path.latlon[0] == pytest.approx((float(lat), float(lon)), abs=1e-9)
    # A nearest-node planner would have started at node 1, 30 m behind the robot.
    assert path.length_m < graph_nx_node_length(road_graph, 1, 3)


def graph_nx_node_length(road_graph, a: int, b: int) -> float:
    return nx.dijkstra_path_length(road_graph.graph, a, b, weight="length_m")


def test_origin_and_goal_on_the_same_edge() -> None:
    road_graph = graph_of(SQUARE, SQUARE_WAYS[:2])
    path = road_graph.shortest_path((20.0, 1.0), (70.0, -1.0), FAR)
    assert path.length_m == pytest.approx(50.0, abs=ROUND_TRIP_M) and path.node_ids == (
        "origin",
        "goal",
    )
    reverse = road_graph.shortest_path((70.0, -1.0), (20.0, 1.0), FAR)
    assert reverse.length_m == pytest.approx(50.0, abs=ROUND_TRIP_M)
    same = road_graph.shortest_path((40.0, 2.0), (40.0, -2.0), FAR)
    assert same.length_m == pytest.approx(0.0, abs=ROUND_TRIP_M) and same.node_count == 2
    # On a one-way street the way back is the long way round the block.
    one_way = graph_of(SQUARE, [(10, [1, 2, 3, 4, 1], {"highway": "service", "oneway": "yes"})])
    assert one_way.shortest_path((70.0, 0.0), (20.0, 0.0), FAR).length_m == pytest.approx(350.0)


def test_point_at_a_node_snaps_to_the_node() -> None:
    road_graph = graph_of(SQUARE, SQUARE_WAYS[:2])
    path = road_graph.shortest_path((100.004, 0.0), (0.0, 100.0), FAR)
    assert path.node_ids[0] == 2 and path.length_m == pytest.approx(200.0, abs=0.02)


def test_too_far_from_any_road() -> None:
    road_graph = graph_of(SQUARE, SQUARE_WAYS[:2])
    max_snap = RoadGraphConfig().max_snap_distance_m
    with pytest.raises(
        InputError, match=r"goal \(50.0, 160.0\) m: nearest road is 60.0 m away"
    ) as caught:
        road_graph.shortest_path((50.0, 0.0), (50.0, 160.0), max_snap)
    assert "max_snap_distance_m = 30" in str(caught.value)
    with pytest.raises(InputError, match="origin"):
        road_graph.shortest_path((float("nan"), 0.0), (50.0, 0.0), max_snap)


def test_disconnected_origin_and_goal() -> None:
    nodes = {1: (0.0, 0.0), 2: (50.0, 0.0), 3: (0.0, 20.0), 4: (50.0, 20.0)}
    ways = [(1, [1, 2], {"highway": "path"}), (2, [3, 4], {"highway": "path"})]
    with pytest.raises(InputError, match="not reachable from origin") as caught:
        graph_of(nodes, ways).shortest_path((10.0, 1.0), (10.0, 19.0), FAR)
    assert "\n" not in str(caught.value)


def test_no_highway_ways() -> None:
    text = osm_from_local(SQUARE, [(1, [1, 2, 3, 4, 1], {"building": "yes"})])
    with pytest.raises(InputError, match="no highway ways"):
        build_road_graph(parse_osm_string(text))


def test_malformed_xml_file(tmp_path: Path) -> None:
    broken = tmp_path / "broken.osm"
    broken.write_text("<osm><node id='1' lat='38' lon='0'><way></osm>")
    with pytest.raises(InputError, match=r"broken.osm: malformed OSM XML: mismatched tag"):
        load_osm(broken)


HALL = {10: (30.0, 30.0), 11: (70.0, 30.0), 12: (70.0, 60.0), 13: (30.0, 60.0), 14: (30.0, 45.0)}
HALL_WAY = (3, [10, 11, 12, 13, 14, 10], {"building": "yes", "name": "Hall"})


def test_access_point_nearest_to_the_outline() -> None:
    # A road along y = 0 and a spur ending 5 m short of the middle of the hall's south wall.
    nodes = {1: (0.0, 0.0), 2: (100.0, 0.0), 3: (50.0, 25.0), **HALL}
    ways = [(1, [1, 2], {"highway": "path"}), (2, [2, 3], {"highway": "path"}), HALL_WAY]
    osm_map = parse_osm_string(osm_from_local(nodes, ways))
    road_graph = build_road_graph(osm_map)
    hall = osm_map.building_by_name("Hall")
    access = road_graph.access_point(hall, 30.0)
    assert access.xy == pytest.approx((50.0, 25.0), abs=1e-3)
    assert access.distance_m == pytest.approx(5.0, abs=1e-3)
    with pytest.raises(InputError, match="building 'Hall': nearest road is 5.0 m away"):
        road_graph.access_point(hall, 2.0)


def test_access_point_uses_the_entrance() -> None:
    nodes = {1: (0.0, 0.0), 2: (100.0, 0.0), **HALL}
    text = osm_from_local(
        nodes, [(1, [1, 2], {"highway": "path"}), HALL_WAY], {14: {"entrance": "main"}}
    )
    osm_map = parse_osm_string(text)
    hall = osm_map.building_by_name("Hall")
    np.testing.assert_allclose(hall.entrances, [[30.0, 45.0]], atol=1e-3)
    access = build_road_graph(osm_map).access_point(hall, 50.0)
    # The entrance on the west wall wins over the south wall, which is nearer the road.
    assert access.xy == pytest.approx((30.0, 0.0), abs=1e-3)
    assert access.distance_m == pytest.approx(45.0, abs=1e-3)


# --- the campus --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def campus():
    osm_map = load_osm(CAMPUS, FRAME)
    return osm_map, build_road_graph(osm_map)


def test_innova_to_altet(campus, tmp_path: Path) -> None:
    osm_map, road_graph = campus
    origin = road_graph.access_point(osm_map.building_by_name("Innova"), 30.0)
    goal = road_graph.access_point(osm_map.building_by_name("Altet"), 30.0)
    path = road_graph.path_between(origin, goal)
    assert path.length_m == pytest.approx(250.0, rel=0.15)
    steps = np.linalg.norm(np.diff(path.points_xy, axis=0), axis=1)
    assert steps.max() <= 12.0 + 1e-6  # intermediate way nodes are kept
    assert steps.sum() == pytest.approx(path.length_m, rel=1e-9)
    x, y = FRAME.to_local(path.latlon[:, 0], path.latlon[:, 1])
    np.testing.assert_allclose(np.column_stack([x, y]), path.points_xy, atol=1e-3)

    written = write_path_csv(path, tmp_path / "out" / "global_path.csv")
    with written.open(newline="") as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == ["latitude", "longitude"] and len(rows) == path.node_count + 1
    np.testing.assert_allclose(np.array(rows[1:], dtype=float), path.latlon, atol=1e-8)


def test_snap_target_by_name_or_coordinates(campus) -> None:
    osm_map, road_graph = campus
    by_name = snap_target(road_graph, osm_map, "innova", 30.0, "origin")
    assert by_name.xy == pytest.approx((-100.0, 0.0), abs=0.02)  # below its south entrance
    by_xy = snap_target(road_graph, osm_map, (-100.0, 5.0), 30.0, "origin")
    assert by_xy.xy == pytest.approx((-100.0, 0.0), abs=0.02)
    assert by_xy.distance_m == pytest.approx(5.0, abs=0.02)
    with pytest.raises(InputError, match=r"^goal: unknown building 'Nowhere' \(known: Altamira, "):
        snap_target(road_graph, osm_map, "Nowhere", 30.0, "goal")


@pytest.mark.parametrize(
    ("start", "end"), [("Rectorado", "Polideportivo"), ("La Galia", "Vinalopó")]
)
def test_more_building_pairs(campus, start: str, end: str) -> None:
    osm_map, road_graph = campus
    a = road_graph.access_point(osm_map.building_by_name(start), 30.0)
    b = road_graph.access_point(osm_map.building_by_name(end), 30.0)
    path = road_graph.path_between(a, b)
    assert 150.0 < path.length_m < 500.0
    assert path.length_m >= np.linalg.norm(b.xy - a.xy) - 1e-6


@settings(max_examples=40, deadline=None)
@given(
    st.tuples(st.floats(-230, 230), st.floats(-210, 190)),
    st.tuples(st.floats(-230, 230), st.floats(-210, 190)),
)
def test_campus_paths_are_consistent(campus, origin, goal) -> None:
    _, road_graph = campus
    path = road_graph.shortest_path(origin, goal, 60.0)
    straight = float(np.linalg.norm(path.goal.xy - path.origin.xy))
    assert path.length_m >= straight - 1e-6
    assert np.linalg.norm(np.diff(path.points_xy, axis=0), axis=1).sum() == pytest.approx(
        path.length_m, abs=1e-6
    )
    assert path.points_xy[0] == pytest.approx(path.origin.xy) and path.points_xy[
        -1
    ] == pytest.approx(path.goal.xy)
