"""OpenStreetMap XML -> frozen dataclasses in local ENU metres (roads, buildings, trees, parkings).

The file is read with the standard library's streaming parser
(`xml.etree.ElementTree.iterparse`): every element is cleared once handled, so memory holds only
node coordinates and the ways we keep, not the whole tree. `osmium` would be faster on
country-sized extracts, but a campus extract is a few hundred kilobytes and the stdlib parser
adds no dependency. Relations (multipolygon buildings) are not read; nothing on the campus uses
them. Nothing here touches the network.

Frames: every `points`/`footprint` array is (N, 2) local ENU metres (x east, y north) about the
`LocalFrame` passed in; `latlon` arrays are (N, 2) WGS84 degrees (latitude, longitude).
"""

from __future__ import annotations

import io
import math
import re
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np

from husky_sim.errors import InputError
from husky_sim.geo import LocalFrame

# Height of one storey, used when a building gives `building:levels` but no `height` (m).
METRES_PER_LEVEL = 3.0
# Height of a building with neither `height` nor `building:levels` (m).
DEFAULT_BUILDING_HEIGHT_M = 6.0
# `highway` values that are not (yet, or any more) a way anyone can drive or walk.
NON_ROUTABLE_HIGHWAYS = frozenset({"proposed", "construction", "abandoned", "razed", "disused"})
_ONEWAY_FORWARD = frozenset({"yes", "true", "1"})
_ONEWAY_BACKWARD = frozenset({"-1", "reverse"})
_NUMBER = re.compile(r"^\s*([0-9]+(?:\.[0-9]+)?)\s*(m|metres|meters)?\s*$")


@dataclass(frozen=True, eq=False)
class Road:
    """One `highway` way, in travel order (a `oneway=-1` way is stored reversed, as `oneway`).

    points: (N, 2) local metres; latlon: (N, 2) degrees; width_m: the `width` tag, or None.
    """

    way_id: int
    highway: str
    name: str | None
    oneway: bool
    width_m: float | None
    node_ids: tuple[int, ...]
    points: np.ndarray
    latlon: np.ndarray


@dataclass(frozen=True, eq=False)
class Building:
    """A closed `building=*` way. footprint: (N, 2) local metres, counter-clockwise, not closed
    (the first vertex is not repeated). entrances: (K, 2) local metres of `entrance=*` nodes on
    the outline (K may be 0). height_m from `height`, else `building:levels` x 3 m, else 6 m."""

    way_id: int
    name: str | None
    kind: str
    height_m: float
    footprint: np.ndarray
    entrances: np.ndarray


@dataclass(frozen=True)
class Tree:
    """A `natural=tree` node: local metres; height_m from the `height` tag, or None."""

    node_id: int
    x: float
    y: float
    height_m: float | None


@dataclass(frozen=True, eq=False)
class Parking:
    """A closed `amenity=parking` way. footprint: (N, 2) local metres, counter-clockwise."""

    way_id: int
    name: str | None
    footprint: np.ndarray


@dataclass(frozen=True, eq=False)
class OsmMap:
    """Everything read from one OSM file, in the local frame `frame`; `source` names the file."""

    frame: LocalFrame
    roads: tuple[Road, ...]
    buildings: tuple[Building, ...]
    trees: tuple[Tree, ...]
    parkings: tuple[Parking, ...]
    source: str = ""

    def building_names(self) -> tuple[str, ...]:
        """Sorted names of the named buildings."""
        return tuple(sorted(b.name for b in self.buildings if b.name))

    def building_by_name(self, name: str, what: str = "building") -> Building:
        """The building called `name` (case and surrounding blanks ignored); else InputError
        listing the known names. `what` names the field in the message ("goal", "origin")."""
        wanted = name.strip().casefold()
        for building in self.buildings:
            if building.name and building.name.casefold() == wanted:
                return building
        known = ", ".join(self.building_names()) or "none"
        raise InputError(f"{what}: unknown building {name!r} (known: {known})")

    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) local metres over roads, buildings, trees and parkings."""
        arrays = [road.points for road in self.roads]
        arrays += [b.footprint for b in self.buildings] + [p.footprint for p in self.parkings]
        arrays += [np.array([[tree.x, tree.y]]) for tree in self.trees]
        if not arrays:
            return (0.0, 0.0, 0.0, 0.0)
        stacked = np.vstack(arrays)
        x_min, y_min = stacked.min(axis=0)
        x_max, y_max = stacked.max(axis=0)
        return (float(x_min), float(y_min), float(x_max), float(y_max))


def parse_length(text: str | None) -> float | None:
    """Metres from an OSM length tag ("12", "12.5 m"); None when absent or not a plain number."""
    if text is None:
        return None
    match = _NUMBER.match(text)
    return float(match.group(1)) if match else None


def counter_clockwise(polygon: np.ndarray) -> np.ndarray:
    """The (N, 2) polygon without a repeated closing vertex, ordered counter-clockwise."""
    if len(polygon) > 1 and np.allclose(polygon[0], polygon[-1]):
        polygon = polygon[:-1]
    x, y = polygon[:, 0], polygon[:, 1]
    signed_area = 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    return polygon[::-1].copy() if signed_area < 0.0 else polygon.copy()


def load_osm(path: str | Path, frame: LocalFrame | None = None) -> OsmMap:
    """Read an OSM XML file into an `OsmMap` in `frame` (default: the thesis reference)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: OSM file not found")
    with path.open("rb") as handle:
        return _parse(handle, frame or LocalFrame(), str(path))


def parse_osm_string(text: str | bytes, frame: LocalFrame | None = None) -> OsmMap:
    """Parse OSM XML held in memory (tests, small extracts)."""
    data = text.encode("utf-8") if isinstance(text, str) else text
    return _parse(io.BytesIO(data), frame or LocalFrame(), "<osm string>")


def _parse(handle: BinaryIO, frame: LocalFrame, source: str) -> OsmMap:
    node_latlon: dict[int, tuple[float, float]] = {}
    tagged_nodes: dict[int, dict[str, str]] = {}
    ways: list[tuple[int, list[int], dict[str, str]]] = []
    root: ElementTree.Element | None = None
    try:
        for event, element in ElementTree.iterparse(handle, events=("start", "end")):
            if event == "start":
                if root is None:
                    root = element
                    if element.tag != "osm":
                        raise InputError(f"{source}: not OSM XML (root element <{element.tag}>)")
                continue
            if element.tag == "node":
                node_id = _integer(element, "id", source)
                latitude = _coordinate(element, "lat", source)
                node_latlon[node_id] = (latitude, _coordinate(element, "lon", source))
                tags = _tags(element)
                if tags.get("natural") == "tree" or "entrance" in tags:
                    tagged_nodes[node_id] = tags
            elif element.tag == "way":
                tags = _tags(element)
                if _wanted_way(tags):
                    refs = [_integer(nd, "ref", source) for nd in element.iter("nd")]
                    ways.append((_integer(element, "id", source), refs, tags))
            else:
                continue
            # Drop the handled element from the tree so memory stays flat on large files.
            root.clear()  # type: ignore[union-attr]
    except ElementTree.ParseError as error:
        raise InputError(f"{source}: malformed OSM XML: {error}") from None
    return _assemble(frame, node_latlon, tagged_nodes, ways, source)


def _integer(element: ElementTree.Element, key: str, source: str) -> int:
    value = element.get(key)
    try:
        return int(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(
            f"{source}: <{element.tag}> {key}: expected an integer, got {value!r}"
        ) from None


def _coordinate(element: ElementTree.Element, key: str, source: str) -> float:
    value = element.get(key)
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        number = math.nan
    limit = 90.0 if key == "lat" else 180.0
    if not (math.isfinite(number) and -limit <= number <= limit):
        node = element.get("id")
        raise InputError(
            f"{source}: node {node} {key}: expected degrees in ±{limit:g}, got {value!r}"
        )
    return number


def _tags(element: ElementTree.Element) -> dict[str, str]:
    return {tag.get("k", ""): tag.get("v", "") for tag in element.iter("tag")}


def _wanted_way(tags: dict[str, str]) -> bool:
    return "highway" in tags or "building" in tags or tags.get("amenity") == "parking"


def _assemble(
    frame: LocalFrame,
    node_latlon: dict[int, tuple[float, float]],
    tagged_nodes: dict[int, dict[str, str]],
    ways: list[tuple[int, list[int], dict[str, str]]],
    source: str,
) -> OsmMap:
    ids = np.fromiter(node_latlon, dtype=np.int64, count=len(node_latlon))
    latlon = np.array(list(node_latlon.values()), dtype=float).reshape(-1, 2)
    if len(ids):
        x, y = frame.to_local(latlon[:, 0], latlon[:, 1])
        local = np.column_stack([np.atleast_1d(x), np.atleast_1d(y)])
    else:
        local = np.zeros((0, 2))
    row_of = {int(node_id): row for row, node_id in enumerate(ids)}

    roads: list[Road] = []
    buildings: list[Building] = []
    parkings: list[Parking] = []
    for way_id, refs, tags in ways:
        # Extracts clipped at a bounding box reference nodes they do not contain: drop those.
        refs = [ref for ref in refs if ref in row_of]
        refs = [ref for index, ref in enumerate(refs) if index == 0 or ref != refs[index - 1]]
        rows = [row_of[ref] for ref in refs]
        closed = len(refs) >= 4 and refs[0] == refs[-1]
        if _is_road(tags) and len(refs) >= 2:
            roads.append(_road(way_id, refs, tags, local[rows], latlon[rows]))
        if "building" in tags and closed:
            entrances = [
                row_of[ref] for ref in refs[:-1] if "entrance" in tagged_nodes.get(ref, {})
            ]
            buildings.append(
                Building(
                    way_id=way_id,
                    name=tags.get("name"),
                    kind=tags["building"],
                    height_m=_building_height(tags),
                    footprint=counter_clockwise(local[rows]),
                    entrances=local[entrances].reshape(-1, 2),
                )
            )
        if tags.get("amenity") == "parking" and closed:
            parkings.append(Parking(way_id, tags.get("name"), counter_clockwise(local[rows])))

    trees = tuple(
        Tree(
            node_id=node_id,
            x=float(local[row_of[node_id], 0]),
            y=float(local[row_of[node_id], 1]),
            height_m=parse_length(tags.get("height")),
        )
        for node_id, tags in tagged_nodes.items()
        if tags.get("natural") == "tree"
    )
    return OsmMap(frame, tuple(roads), tuple(buildings), trees, tuple(parkings), source)


def _is_entrance(tagged_nodes: dict[int, dict[str, str]], node_id: int) -> bool:
    return "entrance" in tagged_nodes.get(node_id, {})


def _is_road(tags: dict[str, str]) -> bool:
    return (
        "highway" in tags
        and tags["highway"] not in NON_ROUTABLE_HIGHWAYS
        and tags.get("area") != "yes"
    )


def _road(
    way_id: int, refs: list[int], tags: dict[str, str], points: np.ndarray, latlon: np.ndarray
) -> Road:
    oneway_tag = tags.get("oneway", "").strip().lower()
    oneway = oneway_tag in _ONEWAY_FORWARD or oneway_tag in _ONEWAY_BACKWARD
    if tags.get("junction") in ("roundabout", "circular") and oneway_tag != "no":
        oneway = True
    if oneway_tag in _ONEWAY_BACKWARD:
        refs, points, latlon = refs[::-1], points[::-1], latlon[::-1]
    return Road(
        way_id=way_id,
        highway=tags["highway"],
        name=tags.get("name"),
        oneway=oneway,
        width_m=parse_length(tags.get("width")),
        node_ids=tuple(refs),
        points=points.copy(),
        latlon=latlon.copy(),
    )


def _building_height(tags: dict[str, str]) -> float:
    height = parse_length(tags.get("height"))
    if height is not None and height > 0.0:
        return height
    levels = parse_length(tags.get("building:levels"))
    if levels is not None and levels > 0.0:
        return levels * METRES_PER_LEVEL
    return DEFAULT_BUILDING_HEIGHT_M
