"""Write worlds/campus/campus.osm: a hand-made OSM extract modelled on the UMH Elche campus.

The layout is authored in local ENU metres (x east, y north) about the thesis reference
(38.274883, -0.685636) and converted to WGS84 with `husky_sim.geo.LocalFrame`; it is not an
OpenStreetMap export. Output is deterministic (fixed ids, fixed tree jitter seed), so running
this again reproduces the committed file byte for byte. The script refuses to write a layout
whose road centrelines pass closer than 3 m to a building or whose trees stand on a road.

Usage: python scripts/make_campus_osm.py [--out worlds/campus/campus.osm]
"""

from __future__ import annotations

import argparse
import math
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np

from husky_sim.geo import LocalFrame

NODE_SPACING_M = 12.0  # the longest gap between consecutive way nodes
ROAD_CLEARANCE_M = 3.0  # road centreline to building outline
TREE_CLEARANCE_M = 2.5  # tree to road centreline
Point = tuple[float, float]


def _ring(center: Point, radius: float, sides: int) -> list[Point]:
    angles = [2.0 * math.pi * index / sides for index in range(sides + 1)]
    return [(center[0] + radius * math.cos(a), center[1] + radius * math.sin(a)) for a in angles]


def roads() -> list[tuple[dict[str, str], list[Point]]]:
    """(tags, key points): key points include every junction, so crossing ways share nodes."""
    grid_x = [-220.0, -130.0, -40.0, 50.0, 140.0, 220.0]
    service = {"highway": "service", "width": "6"}
    footway = {"highway": "footway", "width": "3"}
    layout = [
        (
            {**service, "name": "Avenida de la Universidad"},
            [
                (-240.0, 180.0),
                *[(x, 180.0) for x in grid_x[:5]],
                (160.0, 180.0),
                (205.0, 180.0),
                (220.0, 180.0),
                (240.0, 180.0),
            ],
        ),
        ({**service, "name": "Calle Oeste"}, [(-220.0, y) for y in (180, 95, 0, -100, -200)]),
        ({**service, "name": "Calle Este"}, [(220.0, y) for y in (180, 95, 0, -100, -200)]),
        ({**service, "name": "Calle Sur"}, [(x, -200.0) for x in grid_x]),
        ({**footway, "width": "4", "name": "Paseo Norte"}, [(x, 95.0) for x in grid_x]),
        ({**footway, "width": "4", "name": "Paseo Sur"}, [(x, -100.0) for x in grid_x]),
        (
            {"highway": "pedestrian", "width": "8", "name": "Paseo Central"},
            [(-220.0, 0.0), (-130.0, 0.0), (-40.0, 0.0), (30.0, 0.0)],
        ),
        (
            {"highway": "pedestrian", "width": "8", "name": "Paseo Central"},
            [(70.0, 0.0), (140.0, 0.0), (220.0, 0.0)],
        ),
        ({**footway, "width": "4", "name": "Plaza del Campus"}, _ring((50.0, 0.0), 20.0, 24)),
        ({"highway": "path", "width": "2.5"}, [(-130.0, -100.0), (-40.0, 0.0)]),
        (
            {"highway": "service", "service": "parking_aisle", "oneway": "yes", "width": "4"},
            [(160.0, 180.0), (160.0, 110.0), (205.0, 110.0), (205.0, 180.0)],
        ),
        (footway, [(50.0, 180.0), (50.0, 95.0), (50.0, 20.0)]),
        (footway, [(50.0, -20.0), (50.0, -100.0), (50.0, -200.0)]),
    ]
    for x in (-130.0, -40.0, 140.0):
        layout.append((footway, [(x, y) for y in (180.0, 95.0, 0.0, -100.0, -200.0)]))
    return layout


def _rectangle(x0: float, y0: float, x1: float, y1: float) -> list[Point]:
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]


def _rotated_rectangle(center: Point, size: Point, angle_deg: float) -> list[Point]:
    cos, sin = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    corners = [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)]
    return [
        (
            center[0] + cos * u * size[0] - sin * v * size[1],
            center[1] + sin * u * size[0] + cos * v * size[1],
        )
        for u, v in corners
    ]


def buildings() -> list[tuple[dict[str, str], list[Point], Point | None]]:
    """(tags, outline, entrance or None); an entrance is inserted into the outline edge it
    lies on. Outlines are given in either winding, as OSM allows."""
    quorum = [
        (-118.0, 108.0),
        (-52.0, 108.0),
        (-52.0, 130.0),
        (-95.0, 130.0),
        (-95.0, 168.0),
        (-118.0, 168.0),
    ]
    helike = [
        (80.0, 15.0),
        (128.0, 15.0),
        (128.0, 80.0),
        (112.0, 80.0),
        (112.0, 40.0),
        (96.0, 40.0),
        (96.0, 80.0),
        (80.0, 80.0),
    ]
    return [
        ({"name": "Innova", "height": "12"}, _rectangle(-120, 12, -55, 80), (-100.0, 12.0)),
        ({"name": "Altet", "height": "15"}, _rectangle(75, -85, 135, -10)[::-1], (125.0, -10.0)),
        ({"name": "Rectorado", "height": "18"}, _rectangle(-205, 108, -145, 165), (-175.0, 108.0)),
        ({"name": "Quorum III", "building:levels": "4"}, quorum, None),
        ({"name": "Altamira", "height": "14"}, _rotated_rectangle((5, 137), (50, 30), 15), None),
        (
            {"name": "Torrevaillo", "building:levels": "3"},
            _rectangle(62, 110, 128, 165),
            (95.0, 165.0),
        ),
        (
            {"name": "La Galia", "building:levels": "2"},
            _rectangle(-205, 15, -145, 80),
            (-145.0, 47.0),
        ),
        ({"name": "Atzavares", "building:levels": "3"}, _rectangle(-28, 15, 18, 80), None),
        ({"name": "Helike", "building:levels": "5"}, helike, (104.0, 15.0)),
        ({"name": "Vinalopó", "height": "20"}, _rectangle(152, 12, 208, 83), (152.0, 50.0)),
        (
            {"name": "Marie Curie", "building:levels": "3"},
            _rectangle(-75, -90, -50, -50),
            (-62.0, -90.0),
        ),
        ({"name": "Arenals", "height": "10"}, _rectangle(-28, -85, 22, -15), (-28.0, -50.0)),
        ({"name": "Torreblanca", "building:levels": "4"}, _rectangle(152, -85, 208, -15), None),
        (
            {"name": "Polideportivo", "height": "11", "building": "sports_hall"},
            _rectangle(-28, -188, 38, -112),
            (5.0, -112.0),
        ),
        ({"name": "La Dama", "height": "9"}, _rectangle(152, -188, 208, -112), (152.0, -150.0)),
    ]


def parkings() -> list[tuple[str, list[Point]]]:
    return [
        ("Aparcamiento Norte", _rectangle(168, 118, 197, 172)),
        ("Aparcamiento Oeste", _rectangle(-208, -88, -142, -12)),
        ("Aparcamiento Sur", _rectangle(62, -188, 128, -112)),
    ]


def trees() -> list[tuple[Point, dict[str, str]]]:
    """Palms along the central and northern avenues (Elche's palm groves) and broadleaved trees
    in a jittered grove; every third tree has no height tag."""
    positions: list[Point] = [(x, -6.0) for x in (-210, -190, -170, -150, -110, -90, -70, 0, 20)]
    positions += [(x, 6.0) for x in (80, 100, 120, 160, 180, 200)]
    positions += [(x, 187.0) for x in range(-225, 226, 25)]
    generator = np.random.default_rng(2023)
    grove = [
        (x + generator.uniform(-4, 4), y + generator.uniform(-4, 4))
        for x in (-200.0, -175.0, -150.0)
        for y in (-180.0, -150.0, -120.0)
    ]
    positions += grove + [(-100.0, -160.0), (-70.0, -130.0), (-85.0, -185.0)]
    result = []
    for index, (x, y) in enumerate(positions):
        palm = index < len(positions) - len(grove) - 3
        tags = {"natural": "tree"}
        tags.update(
            {"genus": "Phoenix", "leaf_type": "broadleaved"}
            if palm
            else {"leaf_type": "broadleaved"}
        )
        if index % 3 != 2:
            tags["height"] = "9" if palm else "6.5"
        result.append(((round(float(x), 2), round(float(y), 2)), tags))
    return result


def _densify(points: list[Point]) -> list[Point]:
    dense = [points[0]]
    for start, end in zip(points[:-1], points[1:], strict=True):
        pieces = max(1, math.ceil(math.dist(start, end) / NODE_SPACING_M))
        for step in range(1, pieces + 1):
            t = step / pieces
            dense.append((start[0] + t * (end[0] - start[0]), start[1] + t * (end[1] - start[1])))
    return dense


def _insert_entrance(outline: list[Point], entrance: Point) -> tuple[list[Point], int]:
    for index, start in enumerate(outline):
        end = outline[(index + 1) % len(outline)]
        cross = (end[0] - start[0]) * (entrance[1] - start[1]) - (end[1] - start[1]) * (
            entrance[0] - start[0]
        )
        inside = min(start[0], end[0]) <= entrance[0] <= max(start[0], end[0]) and min(
            start[1], end[1]
        ) <= entrance[1] <= max(start[1], end[1])
        if abs(cross) < 1e-6 and inside:
            return outline[: index + 1] + [entrance] + outline[index + 1 :], index + 1
    raise ValueError(f"entrance {entrance} is not on its building outline")


def _distance_to_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """(K,) distance (m) from (K, 2) points to a polygon: 0 inside, else to the outline."""
    start, end = polygon[None], np.roll(polygon, -1, axis=0)[None]
    direction = end - start
    relative = points[:, None, :] - start
    t = np.clip(np.sum(relative * direction, axis=2) / np.sum(direction**2, axis=2), 0.0, 1.0)
    outline = np.linalg.norm(relative - t[..., None] * direction, axis=2).min(axis=1)
    straddles = (start[..., 1] > points[:, None, 1]) != (end[..., 1] > points[:, None, 1])
    safe_dy = np.where(direction[..., 1] == 0.0, 1.0, direction[..., 1])
    x_cross = start[..., 0] + (points[:, None, 1] - start[..., 1]) * direction[..., 0] / safe_dy
    inside = np.count_nonzero(straddles & (points[:, None, 0] < x_cross), axis=1) % 2 == 1
    return np.where(inside, 0.0, outline)


def check_layout() -> None:
    """Raise ValueError where a road passes within 3 m of a building or a tree blocks a road."""
    outlines = [np.array(outline, dtype=float) for _, outline, _ in buildings()]
    samples = []
    for _, points in roads():
        for start, end in zip(points[:-1], points[1:], strict=True):
            count = max(2, math.ceil(math.dist(start, end) / 0.25) + 1)
            samples.append(np.linspace(start, end, count))
    road_samples = np.vstack(samples)
    for (tags, _, _), outline in zip(buildings(), outlines, strict=True):
        nearest = float(_distance_to_polygon(road_samples, outline).min())
        if nearest < ROAD_CLEARANCE_M:
            raise ValueError(f"{tags['name']}: a road passes {nearest:.2f} m from it")
    tree_points = np.array([point for point, _ in trees()], dtype=float)
    for x, y in tree_points:
        if np.min(np.linalg.norm(road_samples - (x, y), axis=1)) < TREE_CLEARANCE_M:
            raise ValueError(f"tree at ({x}, {y}) stands on a road")
    for outline in outlines:
        if np.any(_distance_to_polygon(tree_points, outline) < 1.0):
            raise ValueError("a tree stands in or against a building")


class _Writer:
    """Assigns negative ids (the OSM convention for objects not from the database) and shares
    one node between ways that meet at the same point."""

    def __init__(self, frame: LocalFrame) -> None:
        self.frame = frame
        self.nodes: dict[tuple[float, float], tuple[int, dict[str, str]]] = {}
        self.ways: list[tuple[int, list[int], dict[str, str]]] = []

    def node(self, point: Point, tags: dict[str, str] | None = None) -> int:
        key = (round(point[0], 3), round(point[1], 3))
        if key not in self.nodes:
            self.nodes[key] = (-(len(self.nodes) + 1), dict(tags or {}))
        elif tags:
            self.nodes[key][1].update(tags)
        return self.nodes[key][0]

    def way(self, refs: list[int], tags: dict[str, str]) -> None:
        self.ways.append((-(len(self.ways) + 1), refs, tags))

    def document(self) -> ElementTree.ElementTree:
        root = ElementTree.Element("osm", version="0.6", generator="scripts/make_campus_osm.py")
        keys = list(self.nodes)
        lat, lon = self.frame.to_latlon(
            np.array([k[0] for k in keys]), np.array([k[1] for k in keys])
        )
        ElementTree.SubElement(
            root,
            "bounds",
            minlat=f"{lat.min():.7f}",
            minlon=f"{lon.min():.7f}",
            maxlat=f"{lat.max():.7f}",
            maxlon=f"{lon.max():.7f}",
        )
        for key, latitude, longitude in zip(keys, lat, lon, strict=True):
            node_id, tags = self.nodes[key]
            element = ElementTree.SubElement(
                root,
                "node",
                id=str(node_id),
                version="1",
                lat=f"{latitude:.7f}",
                lon=f"{longitude:.7f}",
            )
            for name, value in tags.items():
                ElementTree.SubElement(element, "tag", k=name, v=value)
        for way_id, refs, tags in self.ways:
            element = ElementTree.SubElement(root, "way", id=str(way_id), version="1")
            for ref in refs:
                ElementTree.SubElement(element, "nd", ref=str(ref))
            for name, value in tags.items():
                ElementTree.SubElement(element, "tag", k=name, v=value)
        ElementTree.indent(root)
        return ElementTree.ElementTree(root)


def build(frame: LocalFrame) -> ElementTree.ElementTree:
    """The campus as an OSM XML document in `frame`."""
    check_layout()
    writer = _Writer(frame)
    for tags, points in roads():
        writer.way([writer.node(p) for p in _densify(points)], tags)
    for tags, outline, entrance in buildings():
        if entrance is not None:
            outline, entrance_index = _insert_entrance(outline, entrance)
        refs = [writer.node(p) for p in outline]
        if entrance is not None:
            writer.node(outline[entrance_index], {"entrance": "main"})
        writer.way(refs + refs[:1], {"building": "university", **tags})
    for name, outline in parkings():
        refs = [writer.node(p) for p in outline]
        writer.way(refs + refs[:1], {"amenity": "parking", "parking": "surface", "name": name})
    for point, tags in trees():
        writer.node(point, tags)
    return writer.document()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("worlds/campus/campus.osm"))
    arguments = parser.parse_args()
    arguments.out.parent.mkdir(parents=True, exist_ok=True)
    build(LocalFrame()).write(arguments.out, encoding="UTF-8", xml_declaration=True)
    print(f"wrote {arguments.out}")


if __name__ == "__main__":
    main()
