"""OSM XML parsing: roads, buildings, trees, parkings, errors; the authored campus extract."""

from __future__ import annotations

import importlib.util
import io
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np
import pytest

from husky_sim.errors import InputError
from husky_sim.geo import LocalFrame
from husky_sim.maps.osm import (
    DEFAULT_BUILDING_HEIGHT_M,
    METRES_PER_LEVEL,
    counter_clockwise,
    load_osm,
    parse_length,
    parse_osm_string,
)

ROOT = Path(__file__).resolve().parents[1]
CAMPUS = ROOT / "worlds" / "campus" / "campus.osm"
FRAME = LocalFrame()


def osm_from_local(nodes: dict[int, tuple[float, float]], ways, node_tags=None) -> str:
    """OSM XML from node positions in local metres; ways: (id, refs, tags)."""
    node_tags = node_tags or {}
    lines = ['<?xml version="1.0"?>', '<osm version="0.6">']
    for node_id, (x, y) in nodes.items():
        lat, lon = FRAME.to_latlon(x, y)
        tags = "".join(f'<tag k="{k}" v="{v}"/>' for k, v in node_tags.get(node_id, {}).items())
        lines.append(
            f'<node id="{node_id}" lat="{float(lat)!r}" lon="{float(lon)!r}">{tags}</node>'
        )
    for way_id, refs, tags in ways:
        body = "".join(f'<nd ref="{ref}"/>' for ref in refs)
        body += "".join(f'<tag k="{k}" v="{v}"/>' for k, v in tags.items())
        lines.append(f'<way id="{way_id}">{body}</way>')
    lines.append("</osm>")
    return "\n".join(lines)


def signed_area(polygon: np.ndarray) -> float:
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def test_tiny_map_features_in_local_metres() -> None:
    nodes = {1: (0.0, 0.0), 2: (50.0, 0.0), 3: (50.0, 40.0)}
    # A clockwise 20 x 10 m building with an entrance on its south wall.
    nodes |= {
        10: (10.0, 10.0),
        11: (10.0, 20.0),
        12: (30.0, 20.0),
        13: (30.0, 10.0),
        14: (20.0, 10.0),
    }
    nodes |= {20: (-30.0, -30.0), 21: (-10.0, -30.0), 22: (-10.0, -10.0), 23: (-30.0, -10.0)}
    nodes |= {30: (5.0, -5.0), 31: (-5.0, 5.0)}
    ways = [
        (100, [1, 2, 3], {"highway": "footway", "name": "Paseo", "width": "3.5 m"}),
        (101, [10, 11, 12, 13, 14, 10], {"building": "yes", "name": "Lab", "height": "12.5"}),
        (102, [20, 21, 22, 23, 20], {"building": "yes", "building:levels": "3"}),
        (103, [20, 21, 22, 20], {"amenity": "parking", "name": "P1"}),
        (104, [1, 3], {"highway": "proposed"}),
        (105, [1, 2, 3, 1], {"highway": "pedestrian", "area": "yes"}),
        (106, [1, 2, 3, 1], {"building": "shed"}),
    ]
    node_tags = {
        14: {"entrance": "main"},
        30: {"natural": "tree", "height": "8"},
        31: {"natural": "tree"},
    }
    osm_map = parse_osm_string(osm_from_local(nodes, ways, node_tags), FRAME)

    assert len(osm_map.roads) == 1  # proposed and area=yes highways are not roads
    road = osm_map.roads[0]
    assert (road.way_id, road.highway, road.name, road.oneway) == (100, "footway", "Paseo", False)
    assert road.width_m == pytest.approx(3.5)
    assert road.node_ids == (1, 2, 3)
    np.testing.assert_allclose(road.points, [[0, 0], [50, 0], [50, 40]], atol=1e-3)

    lab, levels, shed = osm_map.buildings
    assert lab.name == "Lab" and lab.height_m == pytest.approx(12.5)
    assert lab.footprint.shape == (5, 2)  # closing node dropped, entrance vertex kept
    assert signed_area(lab.footprint) == pytest.approx(200.0, rel=1e-6)  # counter-clockwise
    expected = np.array([nodes[n] for n in (10, 11, 12, 13, 14)])[::-1]
    np.testing.assert_allclose(lab.footprint, expected, atol=1e-3)
    np.testing.assert_allclose(lab.entrances, [[20.0, 10.0]], atol=1e-3)
    assert levels.name is None and levels.height_m == pytest.approx(3 * METRES_PER_LEVEL)
    assert levels.entrances.shape == (0, 2)
    assert shed.kind == "shed" and shed.height_m == DEFAULT_BUILDING_HEIGHT_M

    assert [(t.node_id, t.height_m) for t in osm_map.trees] == [(30, 8.0), (31, None)]
    assert (osm_map.trees[0].x, osm_map.trees[0].y) == pytest.approx((5.0, -5.0), abs=1e-3)
    assert osm_map.parkings[0].name == "P1"
    assert signed_area(osm_map.parkings[0].footprint) > 0
    assert osm_map.extent() == pytest.approx((-30.0, -30.0, 50.0, 40.0), abs=1e-3)


@pytest.mark.parametrize(
    ("tags", "oneway", "order"),
    [
        ({"oneway": "yes"}, True, (1, 2, 3)),
        ({"oneway": "-1"}, True, (3, 2, 1)),
        ({"oneway": "no"}, False, (1, 2, 3)),
        ({"junction": "roundabout"}, True, (1, 2, 3)),
        ({}, False, (1, 2, 3)),
    ],
)
def test_oneway_tags(tags: dict[str, str], oneway: bool, order: tuple[int, ...]) -> None:
    nodes = {1: (0.0, 0.0), 2: (10.0, 0.0), 3: (20.0, 0.0)}
    text = osm_from_local(nodes, [(7, [1, 2, 3], {"highway": "service", **tags})])
    road = parse_osm_string(text).roads[0]
    assert road.oneway is oneway and road.node_ids == order
    assert road.points[0, 0] == pytest.approx(nodes[order[0]][0], abs=1e-3)


def test_missing_node_references_are_dropped() -> None:
    text = osm_from_local(
        {1: (0.0, 0.0), 2: (10.0, 0.0)}, [(7, [1, 99, 2, 98], {"highway": "path"})]
    )
    assert parse_osm_string(text).roads[0].node_ids == (1, 2)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("<osm><node id='1' lat='38.2' lon='-0.6'></osm>", "malformed OSM XML"),
        ("", "malformed OSM XML"),
        ("<gpx><trk/></gpx>", "not OSM XML"),
        ("<osm><node id='1' lat='95' lon='0'/></osm>", "lat"),
        ("<osm><node id='x' lat='38' lon='0'/></osm>", "id"),
    ],
)
def test_bad_xml_is_one_line_input_error(text: str, message: str) -> None:
    with pytest.raises(InputError, match=message) as caught:
        parse_osm_string(text)
    assert "\n" not in str(caught.value)


def test_missing_file_is_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="OSM file not found"):
        load_osm(tmp_path / "nowhere.osm")


def test_building_by_name() -> None:
    nodes = {1: (0.0, 0.0), 2: (10.0, 0.0), 3: (10.0, 10.0)}
    ways = [
        (1, [1, 2, 3, 1], {"building": "yes", "name": "Altet"}),
        (2, [1, 3, 2, 1], {"building": "yes", "name": "Innova"}),
    ]
    osm_map = parse_osm_string(osm_from_local(nodes, ways))
    assert osm_map.building_by_name("  altet ").way_id == 1
    with pytest.raises(InputError, match=r"unknown building 'Quorum' \(known: Altet, Innova\)"):
        osm_map.building_by_name("Quorum")


def test_helpers() -> None:
    assert [parse_length(t) for t in ("12", "12.5 m", "7m", "tall", None)] == [
        12,
        12.5,
        7,
        None,
        None,
    ]
    square = np.array([[0, 0], [0, 1], [1, 1], [1, 0], [0, 0]], dtype=float)
    result = counter_clockwise(square)
    assert result.shape == (4, 2) and signed_area(result) == pytest.approx(1.0)


# --- the authored campus extract -----------------------------------------------------------


@pytest.fixture(scope="module")
def campus():
    return load_osm(CAMPUS, FRAME)


def test_campus_contents(campus) -> None:
    road_nodes = {node for road in campus.roads for node in road.node_ids}
    assert len(road_nodes) >= 60
    names = campus.building_names()
    assert {"Innova", "Altet"} <= set(names) and len(names) >= 6
    for building in campus.buildings:
        assert building.name and 3.0 <= building.height_m <= 40.0
        assert signed_area(building.footprint) > 100.0
    assert len(campus.trees) >= 5 and len(campus.parkings) >= 1
    x_min, y_min, x_max, y_max = campus.extent()
    assert max(-x_min, -y_min, x_max, y_max) <= 250.0


def test_campus_buildings_where_the_osm_says(campus) -> None:
    """Footprints equal the XML's own node coordinates, read here without the parser."""
    root = ElementTree.parse(CAMPUS).getroot()
    latlon = {n.get("id"): (float(n.get("lat")), float(n.get("lon"))) for n in root.iter("node")}
    checked = 0
    for way in root.iter("way"):
        tags = {t.get("k"): t.get("v") for t in way.iter("tag")}
        if "building" not in tags:
            continue
        refs = [nd.get("ref") for nd in way.iter("nd")][:-1]
        lat, lon = zip(*(latlon[ref] for ref in refs), strict=True)
        x, y = FRAME.to_local(np.array(lat), np.array(lon))
        expected = counter_clockwise(np.column_stack([x, y]))
        building = campus.building_by_name(tags["name"])
        np.testing.assert_allclose(building.footprint, expected, atol=1e-9)
        checked += 1
    assert checked == len(campus.buildings)
    innova = campus.building_by_name("Innova")
    assert innova.footprint.min(axis=0) == pytest.approx((-120.0, 12.0), abs=0.05)
    assert innova.footprint.max(axis=0) == pytest.approx((-55.0, 80.0), abs=0.05)
    assert innova.height_m == 12.0


def test_campus_roads_clear_of_buildings(campus) -> None:
    """Every road centreline passes at least 3 m from every building outline."""
    samples = np.vstack(
        [
            np.linspace(a, b, max(2, int(np.ceil(np.linalg.norm(b - a) / 0.25)) + 1))
            for road in campus.roads
            for a, b in zip(road.points[:-1], road.points[1:], strict=True)
        ]
    )
    for building in campus.buildings:
        polygon = building.footprint
        start, direction = polygon, np.roll(polygon, -1, axis=0) - polygon
        relative = samples[:, None, :] - start[None]
        t = np.clip(np.sum(relative * direction, axis=2) / np.sum(direction**2, axis=1), 0, 1)
        distance = np.linalg.norm(relative - t[..., None] * direction, axis=2).min()
        inside_box = np.all((samples > polygon.min(axis=0)) & (samples < polygon.max(axis=0)), 1)
        assert distance >= 3.0 and not inside_box.any(), building.name


def test_campus_file_is_reproducible() -> None:
    spec = importlib.util.spec_from_file_location(
        "make_campus_osm", ROOT / "scripts" / "make_campus_osm.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    buffer = io.BytesIO()
    module.build(FRAME).write(buffer, encoding="UTF-8", xml_declaration=True)
    assert buffer.getvalue() == CAMPUS.read_bytes()
