"""The MuJoCo world built from the campus OSM file: buildings, roads, parkings and trees."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from husky_sim.maps.osm import load_osm
from husky_sim.sim.osm_world import campus_world_config, convex_pieces
from husky_sim.sim.semantics import CLASS_IDS
from husky_sim.sim.world import build_osm_world
from husky_sim.sim.world_config import load_world

CAMPUS = Path(__file__).resolve().parents[1] / "worlds" / "campus" / "campus.osm"
RAY_START_Z = 60.0  # m, above every campus building


@pytest.fixture(scope="module")
def campus():
    world, osm_map = build_osm_world(CAMPUS)
    model, semantics = world.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return world, osm_map, model, data, semantics


def _ray_down(model: mujoco.MjModel, data: mujoco.MjData, x: float, y: float) -> tuple[str, float]:
    """Name of the first geom hit straight down from (x, y, RAY_START_Z) and its height (m)."""
    geom_id = np.array([-1], dtype=np.int32)
    distance = mujoco.mj_ray(
        model, data, np.array([x, y, RAY_START_Z]), np.array([0.0, 0.0, -1.0]), None, 1, -1, geom_id
    )
    assert geom_id[0] >= 0, f"ray at ({x}, {y}) hit nothing"
    return model.geom(int(geom_id[0])).name, RAY_START_Z - distance


def _polygon_area(points: np.ndarray) -> float:
    x, y = points[:, 0], points[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def test_concave_polygon_is_cut_into_convex_pieces_that_tile_it() -> None:
    # An L-shape (one reflex corner at (2, 2)), given clockwise.
    shape = np.array([[0, 0], [4, 0], [4, 2], [2, 2], [2, 4], [0, 4]], dtype=float)[::-1]
    pieces = convex_pieces(shape)
    assert len(pieces) == 2  # Hertel-Mehlhorn merges the 4 ear triangles into 2 convex pieces
    areas = [_polygon_area(shape[piece]) for piece in pieces]
    assert all(area > 0 for area in areas)  # counter-clockwise
    assert sum(areas) == pytest.approx(12.0, abs=1e-9)
    for piece in pieces:
        points = shape[piece]
        edges = np.roll(points, -1, axis=0) - points
        turns = edges[:, 0] * np.roll(edges[:, 1], -1) - edges[:, 1] * np.roll(edges[:, 0], -1)
        assert np.all(turns >= -1e-9)  # convex


def test_world_config_covers_the_map() -> None:
    osm_map = load_osm(CAMPUS)
    config = campus_world_config(osm_map, margin_m=20.0)
    x_min, y_min, x_max, y_max = osm_map.extent()
    half_x, half_y = config.half_extent
    assert half_x == pytest.approx(max(-x_min, x_max) + 20.0)
    assert half_y == pytest.approx(max(-y_min, y_max) + 20.0)
    assert (config.reference.latitude, config.reference.longitude) == (
        osm_map.frame.latitude,
        osm_map.frame.longitude,
    )
    assert config.terrain.type == "flat" and config.terrain.surface == "grass"


def test_every_building_stands_on_its_footprint(campus) -> None:
    world, osm_map, model, data, semantics = campus
    for building in osm_map.buildings:
        prefix = f"osm_building_{building.way_id}_"
        names = [name for name in world.geom_classes if name.startswith(prefix)]
        assert names, building.name
        assert all(world.geom_classes[name] == ("building", False) for name in names)
        # Inside every convex piece (the vertex mean of a concave footprint may lie outside).
        for piece in convex_pieces(building.footprint):
            hit, top = _ray_down(model, data, *building.footprint[piece].mean(axis=0))
            assert hit.startswith(prefix), (building.name, hit)
            assert top == pytest.approx(building.height_m, abs=1e-6)
        # 2 m outside the middle of every wall: no building there.
        corners = building.footprint
        for start, end in zip(corners, np.roll(corners, -1, axis=0), strict=True):
            edge = end - start
            outward = np.array([edge[1], -edge[0]]) / np.linalg.norm(edge)  # CCW -> right side
            hit, top = _ray_down(model, data, *(0.5 * (start + end) + 2.0 * outward))
            assert not hit.startswith("osm_building_"), (building.name, hit)
            assert top <= 0.02 + 1e-6


def test_innova_centroid_inside_its_geoms_extent(campus) -> None:
    world, osm_map, model, data, semantics = campus
    innova = osm_map.building_by_name("Innova")
    prefix = f"osm_building_{innova.way_id}_"
    low, high = np.full(2, np.inf), np.full(2, -np.inf)
    for geom_id in range(model.ngeom):
        if not model.geom(geom_id).name.startswith(prefix):
            continue
        assert semantics.class_id[geom_id] == CLASS_IDS["building"]
        assert not semantics.traversable[geom_id]
        mesh = model.geom_dataid[geom_id]
        start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        local = model.mesh_vert[start : start + count]
        vertices = local @ data.geom_xmat[geom_id].reshape(3, 3).T + data.geom_xpos[geom_id]
        low = np.minimum(low, vertices[:, :2].min(axis=0))
        high = np.maximum(high, vertices[:, :2].max(axis=0))
    np.testing.assert_allclose(low, innova.footprint.min(axis=0), atol=1e-6)
    np.testing.assert_allclose(high, innova.footprint.max(axis=0), atol=1e-6)
    centroid = innova.footprint.mean(axis=0)
    assert np.all(low < centroid) and np.all(centroid < high)


def test_roads_are_traversable_road_ground(campus) -> None:
    world, osm_map, model, data, semantics = campus
    roads = [name for name in world.geom_classes if name.startswith("osm_road_")]
    segments = sum(len(road.points) - 1 for road in osm_map.roads)
    assert len(roads) == segments
    assert all(world.geom_classes[name] == ("road", True) for name in roads)
    road_ids = [model.geom(name).id for name in roads]
    assert np.all(semantics.class_id[road_ids] == CLASS_IDS["road"])
    assert np.all(semantics.traversable[road_ids])
    for road in osm_map.roads[:5]:
        middle = 0.5 * (road.points[0] + road.points[1])
        hit, top = _ray_down(model, data, *middle)
        assert world.geom_classes[hit] == ("road", True)
        assert top == pytest.approx(0.02, abs=1e-6)  # lies on the flat ground
    parkings = [name for name in world.geom_classes if name.startswith("osm_parking_")]
    assert len(parkings) >= len(osm_map.parkings)
    assert all(world.geom_classes[name] == ("road", True) for name in parkings)


def test_trees_are_obstacles(campus) -> None:
    world, osm_map, model, data, semantics = campus
    trees = [name for name in world.geom_classes if name.startswith("osm_tree_")]
    assert len(trees) == 2 * len(osm_map.trees)  # trunk + crown
    assert all(world.geom_classes[name] == ("tree", False) for name in trees)
    tree = osm_map.trees[0]
    hit, top = _ray_down(model, data, tree.x, tree.y)
    assert hit == f"osm_tree_{tree.node_id}_crown"
    assert top == pytest.approx(tree.height_m or 6.0, abs=1e-6)


def test_campus_yaml_matches_the_osm_world() -> None:
    config = load_world(CAMPUS.with_name("campus.yaml"))
    expected = campus_world_config(load_osm(CAMPUS), margin_m=20.0)
    assert config.size == pytest.approx(expected.size, abs=0.05)
    assert config.reference == expected.reference
    assert config.terrain == expected.terrain
