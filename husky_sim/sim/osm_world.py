"""OSM map -> MuJoCo geoms: extruded buildings, flat roads and parkings, trees (class per geom).

Buildings are solid prisms of their real footprint. A footprint (possibly concave) is cut into
convex pieces by ear clipping followed by Hertel-Mehlhorn merging (drop a diagonal whenever the
two pieces it separates stay convex), and every piece becomes one convex mesh geom extruded to
the building's height. Per-edge walls were the alternative; they need a separate roof, leave a
hollow inside the robot could end up in after a bad snap, and a roof box over a concave footprint
would cover the courtyard. Convex meshes are exact for MuJoCo's collider (it uses the convex
hull of a mesh) and for its ray casts, so the LiDAR and the GNSS sky model see the real outline.

Roads and footways are thin `road` boxes (0.02 m) along each segment, stretched by half the road
width at both ends so consecutive segments overlap at the joints. Parkings are thin `road`
prisms. Trees are a trunk cylinder plus a crown ellipsoid, as the YAML `tree` obstacles.

Frames: everything in local ENU metres (x east, y north, z up) of the map's frame, which must be
the world's reference. `ground_height(x, y)` (m) lifts features onto uneven terrain.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable

import mujoco
import numpy as np

from husky_sim.maps.osm import Building, OsmMap
from husky_sim.sim.semantics import CLASS_COLORS, GROUND_CLASSES
from husky_sim.sim.world_config import DEFAULT_SIZES, ReferenceConfig, TerrainConfig, WorldConfig

GEOM = mujoco.mjtGeom
GroundHeight = Callable[[float, float], float]

ROAD_THICKNESS_M = 0.02
PARKING_THICKNESS_M = 0.015  # just below the road top, so overlaps do not flicker when drawn
DEFAULT_ROAD_WIDTH_M = 3.0
DEFAULT_TREE_HEIGHT_M = DEFAULT_SIZES["tree"][2]
BUILDING_SINK_M = 0.1  # buildings start this far below the lowest ground under them
_SOLREF = [0.004, 1.0]  # as stiff as the wheel contacts, like the world builder's geoms
_AREA_EPSILON_M2 = 1e-9


def add_osm_features(
    spec: mujoco.MjSpec,
    geom_classes: dict[str, tuple[str, bool]],
    osm_map: OsmMap,
    ground_height: GroundHeight = lambda x, y: 0.0,
) -> None:
    """Add the buildings, roads, parkings and trees of `osm_map` to `spec.worldbody`.

    Every geom is named `osm_...` and registered in `geom_classes` as (class, traversable).
    """
    for building in osm_map.buildings:
        _add_building(spec, geom_classes, building, ground_height)
    for road in osm_map.roads:
        width = road.width_m if road.width_m and road.width_m > 0 else DEFAULT_ROAD_WIDTH_M
        for index in range(len(road.points) - 1):
            name = f"osm_road_{road.way_id}_{index:03d}"
            _add_road_segment(
                spec,
                geom_classes,
                name,
                road.points[index],
                road.points[index + 1],
                width,
                ground_height,
            )
    for parking in osm_map.parkings:
        base = min(ground_height(float(x), float(y)) for x, y in parking.footprint)
        for index, piece in enumerate(convex_pieces(parking.footprint)):
            _add_prism(
                spec,
                geom_classes,
                f"osm_parking_{parking.way_id}_p{index:02d}",
                "road",
                parking.footprint[piece],
                base,
                base + PARKING_THICKNESS_M,
            )
    for tree in osm_map.trees:
        _add_tree(spec, geom_classes, tree.node_id, tree.x, tree.y, tree.height_m, ground_height)


def campus_world_config(
    osm_map: OsmMap, margin_m: float = 20.0, name: str = "campus"
) -> WorldConfig:
    """A flat grass world centred on the map's reference that holds all of `osm_map` plus
    `margin_m` (m) on every side; its reference is the map's frame."""
    x_min, y_min, x_max, y_max = osm_map.extent()
    size_x = 2.0 * (max(abs(x_min), abs(x_max)) + margin_m)
    size_y = 2.0 * (max(abs(y_min), abs(y_max)) + margin_m)
    return WorldConfig(
        name=name,
        size=(size_x, size_y),
        reference=ReferenceConfig(osm_map.frame.latitude, osm_map.frame.longitude),
        terrain=TerrainConfig(type="flat", surface="grass"),
    )


def convex_pieces(polygon: np.ndarray) -> list[list[int]]:
    """Indices into the simple (N, 2) polygon `polygon` (either orientation) of convex pieces,
    each counter-clockwise, that tile it: ear clipping, then Hertel-Mehlhorn merging."""
    polygon = np.asarray(polygon, dtype=float)
    order = list(range(len(polygon)))
    if _signed_area(polygon) < 0.0:
        order.reverse()
    pieces = [list(triangle) for triangle in _ear_clip(polygon, order)]
    merged = True
    while merged:
        merged = False
        for first in range(len(pieces)):
            for second in range(first + 1, len(pieces)):
                union = _merge(pieces[first], pieces[second])
                if union is not None and _is_convex(polygon[union]):
                    pieces[first] = union
                    del pieces[second]
                    merged = True
                    break
            if merged:
                break
    return pieces


def _ear_clip(polygon: np.ndarray, order: list[int]) -> list[tuple[int, int, int]]:
    """Triangles (counter-clockwise index triples) of the polygon visited in `order` (CCW)."""
    remaining = [i for i in order]
    triangles: list[tuple[int, int, int]] = []
    while len(remaining) > 3:
        count = len(remaining)
        for position in range(count):
            a, b, c = (remaining[(position + k) % count] for k in (-1, 0, 1))
            if _cross(polygon[a], polygon[b], polygon[c]) <= _AREA_EPSILON_M2:
                continue  # reflex or collinear corner: not an ear
            others = (v for v in remaining if v not in (a, b, c))
            if any(_in_triangle(polygon[v], polygon[a], polygon[b], polygon[c]) for v in others):
                continue
            triangles.append((a, b, c))
            del remaining[position]
            break
        else:  # degenerate (collinear) leftovers: drop the flattest corner and go on
            flattest = min(
                range(count),
                key=lambda p: abs(
                    _cross(*(polygon[remaining[(p + k) % count]] for k in (-1, 0, 1)))
                ),
            )
            del remaining[flattest]
    if len(remaining) == 3 and _cross(*(polygon[v] for v in remaining)) > _AREA_EPSILON_M2:
        triangles.append(tuple(remaining))  # type: ignore[arg-type]
    return triangles


def _merge(first: list[int], second: list[int]) -> list[int] | None:
    """The union of two CCW pieces sharing an edge (a->b in `first`, b->a in `second`)."""
    for i in range(len(first)):
        a, b = first[i], first[(i + 1) % len(first)]
        for j in range(len(second)):
            if second[j] == b and second[(j + 1) % len(second)] == a:
                rest = [second[(j + 2 + k) % len(second)] for k in range(len(second) - 2)]
                return first[: i + 1] + rest + first[i + 1 :]
    return None


def _is_convex(points: np.ndarray) -> bool:
    count = len(points)
    return all(
        _cross(points[k - 1], points[k], points[(k + 1) % count]) >= -_AREA_EPSILON_M2
        for k in range(count)
    )


def _cross(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """Twice the signed area of triangle a, b, c (positive when counter-clockwise)."""
    return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))


def _in_triangle(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> bool:
    return _cross(a, b, p) >= 0.0 and _cross(b, c, p) >= 0.0 and _cross(c, a, p) >= 0.0


def _signed_area(polygon: np.ndarray) -> float:
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _slug(text: str | None) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", text or "unnamed").strip("_").lower() or "unnamed"


def _rgba(class_name: str) -> list[float]:
    red, green, blue = CLASS_COLORS[class_name]
    return [red / 255.0, green / 255.0, blue / 255.0, 1.0]


def _geom(spec: mujoco.MjSpec, geom_classes: dict, name: str, class_name: str, **attributes):
    attributes.setdefault("rgba", _rgba(class_name))
    attributes.setdefault("solref", _SOLREF)
    spec.worldbody.add_geom(name=name, **attributes)
    geom_classes[name] = (class_name, class_name in GROUND_CLASSES)


def _add_prism(
    spec: mujoco.MjSpec,
    geom_classes: dict,
    name: str,
    class_name: str,
    outline: np.ndarray,
    bottom: float,
    top: float,
) -> None:
    """A convex mesh geom: the convex (K, 2) `outline` (local m) from z = bottom to z = top."""
    centre = outline.mean(axis=0)
    flat = outline - centre
    vertices = np.vstack([np.column_stack([flat, np.full(len(flat), z)]) for z in (bottom, top)])
    spec.add_mesh(name=f"{name}_mesh", uservert=vertices.ravel().tolist())
    _geom(
        spec,
        geom_classes,
        name,
        class_name,
        type=GEOM.mjGEOM_MESH,
        meshname=f"{name}_mesh",
        pos=[centre[0], centre[1], 0.0],
    )


def _add_building(
    spec: mujoco.MjSpec, geom_classes: dict, building: Building, ground_height: GroundHeight
) -> None:
    footprint = building.footprint
    base = min(ground_height(float(x), float(y)) for x, y in footprint)
    prefix = f"osm_building_{building.way_id}_{_slug(building.name)}"
    for index, piece in enumerate(convex_pieces(footprint)):
        _add_prism(
            spec,
            geom_classes,
            f"{prefix}_p{index:02d}",
            "building",
            footprint[piece],
            base - BUILDING_SINK_M,
            base + building.height_m,
        )


def _add_road_segment(
    spec: mujoco.MjSpec,
    geom_classes: dict,
    name: str,
    start: np.ndarray,
    end: np.ndarray,
    width: float,
    ground_height: GroundHeight,
) -> None:
    """A flat box of `width` (m) from `start` to `end` (local m), stretched by width / 2 at
    both ends, tilted to follow the ground between its ends."""
    delta = end - start
    length = float(np.hypot(*delta))
    if length <= 1e-6:
        return
    z_start = ground_height(float(start[0]), float(start[1]))
    z_end = ground_height(float(end[0]), float(end[1]))
    yaw = math.atan2(delta[1], delta[0])
    pitch = -math.atan2(z_end - z_start, length)  # positive pitch about y lowers +x
    quat = np.zeros(4)
    yaw_quat = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    pitch_quat = np.array([math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0])
    mujoco.mju_mulQuat(quat, yaw_quat, pitch_quat)
    middle = 0.5 * (start + end)
    half_length = 0.5 * math.hypot(length, z_end - z_start) + 0.5 * width
    _geom(
        spec,
        geom_classes,
        name,
        "road",
        type=GEOM.mjGEOM_BOX,
        size=[half_length, 0.5 * width, 0.5 * ROAD_THICKNESS_M],
        pos=[middle[0], middle[1], 0.5 * (z_start + z_end) + 0.5 * ROAD_THICKNESS_M],
        quat=quat.tolist(),
    )


def _add_tree(
    spec: mujoco.MjSpec,
    geom_classes: dict,
    node_id: int,
    x: float,
    y: float,
    height_m: float | None,
    ground_height: GroundHeight,
) -> None:
    """Trunk cylinder and crown ellipsoid; proportions of the YAML `tree` obstacle, scaled to
    the tree's `height` tag (default 6 m)."""
    height = height_m if height_m and height_m > 0 else DEFAULT_TREE_HEIGHT_M
    trunk_diameter, crown_diameter, default_height = DEFAULT_SIZES["tree"]
    crown_diameter *= height / default_height
    ground = ground_height(x, y)
    trunk_height = 0.55 * height
    _geom(
        spec,
        geom_classes,
        f"osm_tree_{node_id}_trunk",
        "tree",
        type=GEOM.mjGEOM_CYLINDER,
        size=[trunk_diameter / 2, (trunk_height + 0.1) / 2],
        pos=[x, y, ground + (trunk_height - 0.1) / 2],
        rgba=[0.4, 0.28, 0.15, 1.0],
    )
    crown_half_height = 0.5 * 0.65 * height
    _geom(
        spec,
        geom_classes,
        f"osm_tree_{node_id}_crown",
        "tree",
        type=GEOM.mjGEOM_ELLIPSOID,
        size=[crown_diameter / 2, crown_diameter / 2, crown_half_height],
        pos=[x, y, ground + height - crown_half_height],
    )
