"""World -> MJCF: the Husky dropped into terrain and obstacles, every geom with a semantic class.

Composition uses `mujoco.MjSpec` rather than `dm_control.mjcf`: the robot file keeps its own
compiler/option/defaults, the world adds static geoms to the worldbody, and compilation needs no
XML round trip (dm_control.mjcf re-serialises to XML and is several times slower to build a world
with hundreds of obstacles).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from husky_sim.errors import InputError
from husky_sim.geo import LocalFrame
from husky_sim.maps.osm import load_osm
from husky_sim.sim.husky import HUSKY_XML, ROOT_BODY
from husky_sim.sim.osm_world import add_osm_features, campus_world_config
from husky_sim.sim.semantics import CLASS_IDS, TRAVERSABLE_CLASSES, GeomSemantics
from husky_sim.sim.terrain import HeightGrid, carve_ditches, flat_height_grid, make_height_grid
from husky_sim.sim.vegetation import (
    add_bush,
    add_curb,
    add_ditch_marker,
    add_hedge,
    add_tall_grass,
    rgba,
    yaw_quat,
)
from husky_sim.sim.world_config import ObstacleConfig, WorldConfig

GEOM = mujoco.mjtGeom
# The heightfield's contact bit (contype 2, conaffinity 0): only geoms with bit 2 in their
# conaffinity touch it, i.e. the Husky's hull and its wheels' terrain spheres, never the wheels'
# ellipsoids (assets/husky/README.md, "Contact").
HEIGHTFIELD_CONTYPE = 2


@dataclass(frozen=True)
class PlacedObstacle:
    """An obstacle as built: type, centre (m, local ENU), yaw (rad) and full extents (m)."""

    type: str
    x: float
    y: float
    yaw: float
    extents: tuple[float, float, float]

    @property
    def footprint_radius(self) -> float:
        """Radius (m) of a circle around the footprint other obstacles keep clear of: a tree's
        trunk, nothing for tall grass (rocks and bushes may stand in it), else the whole
        footprint (a ditch's included)."""
        if self.type == "tree":
            return self.extents[0] / 2.0
        if self.type == "tall_grass":
            return 0.0
        return self.outline_radius

    @property
    def outline_radius(self) -> float:
        """Radius (m) of a circle around the whole [length, width] outline (any type)."""
        return 0.5 * math.hypot(self.extents[0], self.extents[1])


@dataclass
class World:
    """A composed world: the MjSpec with robot + world, and what each world geom is."""

    config: WorldConfig
    spec: mujoco.MjSpec
    geom_classes: dict[str, tuple[str, bool]]  # geom name -> (class, traversable)
    heights: HeightGrid | None
    obstacles: tuple[PlacedObstacle, ...]

    def ground_height(self, x: float, y: float) -> float:
        """Terrain height (m) at local (x, y); 0 on a flat world."""
        return 0.0 if self.heights is None else float(self.heights.height_at(x, y))

    def compile(self) -> tuple[mujoco.MjModel, GeomSemantics]:
        """Compile the spec and build the per-geom semantic table."""
        model = self.spec.compile()
        return model, semantics_of(model, self.geom_classes)


def semantics_of(model: mujoco.MjModel, geom_classes: dict[str, tuple[str, bool]]) -> GeomSemantics:
    """Class ids and traversable flags per geom; robot geoms are class `robot`."""
    robot_root = model.body(ROOT_BODY).id
    class_ids = np.zeros(model.ngeom, dtype=np.int16)
    traversable = np.zeros(model.ngeom, dtype=bool)
    for geom_id in range(model.ngeom):
        body_id = model.geom_bodyid[geom_id]
        if model.body_rootid[body_id] == robot_root:
            class_ids[geom_id] = CLASS_IDS["robot"]
            continue
        name = model.geom(geom_id).name
        class_name, is_traversable = geom_classes.get(name, ("unknown", False))
        class_ids[geom_id] = CLASS_IDS[class_name]
        traversable[geom_id] = is_traversable
    return GeomSemantics(class_id=class_ids, traversable=traversable)


def build_world(config: WorldConfig) -> World:
    """Compose the Husky and the world described by `config` (deterministic for config.seed)."""
    spec = mujoco.MjSpec.from_file(str(HUSKY_XML))
    spec.modelname = config.name
    builder = _Builder(spec)
    placed = [_place(obstacle) for obstacle in config.obstacles]
    for index in range(len(config.scatter)):
        placed.extend(
            _scatter(config, index, placed, np.random.default_rng([config.seed, 1, index]))
        )
    half_x, half_y = config.half_extent
    rng = np.random.default_rng([config.seed, 0])
    heights = make_height_grid(config.terrain, half_x, half_y, config.base_dir, rng)
    ditches = [(o.x, o.y, o.yaw, o.extents) for o in placed if o.type == "ditch"]
    if ditches:
        if heights is None:  # a plane cannot be carved
            heights = flat_height_grid(half_x, half_y, config.terrain.resolution)
        heights = carve_ditches(heights, ditches)
    _add_environment(spec, config)
    builder.add_terrain(config, heights)
    world = World(config, spec, builder.geom_classes, heights, tuple(placed))
    for index, obstacle in enumerate(placed):
        shape_rng = np.random.default_rng([config.seed, 2, index])
        builder.add_obstacle(index, obstacle, world.ground_height, shape_rng)
    if config.osm:
        _add_osm(config, builder, world)
    return world


def build_osm_world(osm_path: str | Path, margin_m: float = 20.0):
    """The Husky in a flat world built from the OSM file at `osm_path` (default frame: the
    thesis reference). Returns (World, OsmMap)."""
    osm_map = load_osm(osm_path)
    world = build_world(campus_world_config(osm_map, margin_m, Path(osm_path).stem))
    add_osm_features(world.spec, world.geom_classes, osm_map, world.ground_height)
    return world, osm_map


def _add_osm(config: WorldConfig, builder: _Builder, world: World) -> None:
    """Buildings, roads, parkings and trees of the world's OSM extract."""
    path = Path(config.osm)
    if not path.is_absolute():
        path = Path(config.base_dir) / path
    if not path.is_file():
        raise InputError(f"osm: file not found: {config.osm}")
    frame = LocalFrame(config.reference.latitude, config.reference.longitude)
    add_osm_features(builder.spec, builder.geom_classes, load_osm(path, frame), world.ground_height)


def _place(obstacle: ObstacleConfig) -> PlacedObstacle:
    x, y = obstacle.pos
    return PlacedObstacle(obstacle.type, float(x), float(y), obstacle.yaw, obstacle.extents)


def _scatter(
    config: WorldConfig, index: int, placed: list[PlacedObstacle], rng: np.random.Generator
) -> list[PlacedObstacle]:
    """Rejection-sample `count` obstacles clear of keep-out circles and of each other.

    Tall grass keeps no other type out (and no other type keeps it out): grass patches keep
    their spacing from each other only, outline to outline, and their centres off keep-outs.
    """
    scatter = config.scatter[index]
    xmin, ymin, xmax, ymax = scatter.region
    low = np.array(scatter.size_min or ObstacleConfig(type=scatter.type, pos=(0, 0)).extents)
    high = np.array(scatter.size_max or low)
    high = np.maximum(high, low)
    result: list[PlacedObstacle] = []
    others = list(placed)
    grass = scatter.type == "tall_grass"
    attempts = 0
    while len(result) < scatter.count and attempts < 200 * max(scatter.count, 1):
        attempts += 1
        x, y = rng.uniform(xmin, xmax), rng.uniform(ymin, ymax)
        extents = tuple(float(v) for v in rng.uniform(low, high))
        candidate = PlacedObstacle(
            scatter.type, float(x), float(y), float(rng.uniform(-np.pi, np.pi)), extents
        )  # type: ignore[arg-type]
        radius = candidate.footprint_radius
        if not config.contains(x, y, margin=candidate.outline_radius if grass else radius):
            continue
        if any(math.hypot(x - cx, y - cy) < r + radius for cx, cy, r in config.keepout):
            continue
        if any(
            math.hypot(x - o.x, y - o.y)
            < _spacing_radius(o) + _spacing_radius(candidate) + scatter.spacing
            for o in others
            if (o.type == "tall_grass") == grass
        ):
            continue
        result.append(candidate)
        others.append(candidate)
    return result


def _spacing_radius(obstacle: PlacedObstacle) -> float:
    """The circle scatter keeps apart: the footprint, or a grass patch's outline."""
    return obstacle.outline_radius if obstacle.type == "tall_grass" else obstacle.footprint_radius


def _add_environment(spec: mujoco.MjSpec, config: WorldConfig) -> None:
    """Sky, light and render extents (nothing that collides)."""
    spec.add_texture(
        name="sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.55, 0.7, 0.9],
        rgb2=[0.1, 0.2, 0.35],
        width=256,
        height=1536,
    )
    spec.worldbody.add_light(
        pos=[0, 0, 50], dir=[0.3, 0.2, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    )
    spec.visual.map.zfar = 200.0
    spec.stat.extent = float(max(config.size))


_VEGETATION = {"bush": add_bush, "hedge": add_hedge}  # the seeded shapes


class _Builder:
    """Adds named, classified geoms to the spec's worldbody."""

    def __init__(self, spec: mujoco.MjSpec) -> None:
        self.spec = spec
        self.geom_classes: dict[str, tuple[str, bool]] = {}

    def geom(self, name: str, class_name: str, **attributes) -> None:
        traversable = class_name in TRAVERSABLE_CLASSES
        attributes.setdefault("rgba", rgba(class_name))
        # As stiff as the wheel contacts (solref time constant = 2 physics steps).
        attributes.setdefault("solref", [0.004, 1.0])
        self.spec.worldbody.add_geom(name=name, **attributes)
        self.geom_classes[name] = (class_name, traversable)

    def add_terrain(self, config: WorldConfig, heights: HeightGrid | None) -> None:
        half_x, half_y = config.half_extent
        surface = config.terrain.surface
        friction = [config.terrain.friction, 0.005, 0.0001]
        if heights is None:
            self.geom(
                "terrain",
                surface,
                type=GEOM.mjGEOM_PLANE,
                size=[half_x, half_y, 0.1],
                friction=friction,
            )
            return
        low, high = float(heights.heights.min()), float(heights.heights.max())
        span = max(high - low, 1e-6)
        rows, cols = heights.shape
        normalised = ((heights.heights - low) / span).astype(np.float32).ravel()
        self.spec.add_hfield(
            name="terrain",
            size=[half_x, half_y, span, 0.5],
            nrow=rows,
            ncol=cols,
            userdata=normalised.tolist(),
        )
        self.geom(
            "terrain",
            surface,
            type=GEOM.mjGEOM_HFIELD,
            hfieldname="terrain",
            pos=[0, 0, low],
            friction=friction,
            contype=HEIGHTFIELD_CONTYPE,
            conaffinity=0,
        )

    def add_obstacle(
        self,
        index: int,
        obstacle: PlacedObstacle,
        ground_at: Callable[[float, float], float],
        rng: np.random.Generator,
    ) -> None:
        """The geoms of one obstacle, named `obstacle_<index:03d>_<type>` (parts add a
        suffix); `ground_at` is the terrain height (m) at local (x, y), `rng` shapes bushes
        and hedges. A ditch is carved into the terrain; it adds only its invisible marker."""
        name = f"obstacle_{index:03d}_{obstacle.type}"
        length, width, height = obstacle.extents
        quat = yaw_quat(obstacle.yaw)
        sink = 0.1  # bury the base so that no gap opens on uneven terrain
        x, y = obstacle.x, obstacle.y
        ground = ground_at(x, y)
        if obstacle.type in _VEGETATION:
            _VEGETATION[obstacle.type](self.geom, name, obstacle, ground_at, rng)
        elif obstacle.type == "curb":
            add_curb(self.geom, name, obstacle, ground_at)
        elif obstacle.type == "tall_grass":
            add_tall_grass(self.geom, name, obstacle, ground_at)
        elif obstacle.type == "ditch":
            add_ditch_marker(self.geom, name, obstacle, ground_at)
        elif obstacle.type in ("wall", "building", "box"):
            self.geom(
                name,
                obstacle.type,
                type=GEOM.mjGEOM_BOX,
                size=[length / 2, width / 2, (height + sink) / 2],
                pos=[x, y, ground + (height - sink) / 2],
                quat=quat,
            )
        elif obstacle.type == "tree":
            self._tree(name, obstacle, ground)
        elif obstacle.type == "car":
            self._car(name, obstacle, ground)
        elif obstacle.type == "rock":
            self.geom(
                name,
                "rock",
                type=GEOM.mjGEOM_ELLIPSOID,
                size=[length / 2, width / 2, height / 2],
                pos=[x, y, ground + 0.3 * height],
                quat=quat,
            )
        elif obstacle.type == "ramp":
            self._ramp(name, obstacle, ground)
        else:  # pragma: no cover - ObstacleType is a closed Literal
            raise ValueError(obstacle.type)

    def _tree(self, name: str, tree: PlacedObstacle, ground: float) -> None:
        trunk_diameter, crown_diameter, height = tree.extents
        trunk_height = 0.55 * height
        self.geom(
            f"{name}_trunk",
            "tree",
            type=GEOM.mjGEOM_CYLINDER,
            size=[trunk_diameter / 2, (trunk_height + 0.1) / 2],
            pos=[tree.x, tree.y, ground + (trunk_height - 0.1) / 2],
            rgba=[0.4, 0.28, 0.15, 1],
        )
        crown_half_height = 0.5 * (height - 0.35 * height)
        self.geom(
            f"{name}_crown",
            "tree",
            type=GEOM.mjGEOM_ELLIPSOID,
            size=[crown_diameter / 2, crown_diameter / 2, crown_half_height],
            pos=[tree.x, tree.y, ground + height - crown_half_height],
        )

    def _car(self, name: str, car: PlacedObstacle, ground: float) -> None:
        length, width, height = car.extents
        quat = yaw_quat(car.yaw)
        cos, sin = math.cos(car.yaw), math.sin(car.yaw)

        def at(dx: float, dy: float, z: float) -> list[float]:
            return [car.x + cos * dx - sin * dy, car.y + sin * dx + cos * dy, ground + z]

        clearance, body_top = 0.18, 0.55 * height
        self.geom(
            f"{name}_body",
            "car",
            type=GEOM.mjGEOM_BOX,
            size=[length / 2, width / 2, (body_top - clearance) / 2],
            pos=at(0, 0, (body_top + clearance) / 2),
            quat=quat,
        )
        self.geom(
            f"{name}_cabin",
            "car",
            type=GEOM.mjGEOM_BOX,
            size=[0.28 * length, 0.45 * width, (height - body_top) / 2],
            pos=at(-0.05 * length, 0, (height + body_top) / 2),
            quat=quat,
            rgba=[0.3, 0.35, 0.45, 1],
        )
        wheel_radius = 0.32
        wheel_quat = np.zeros(4)
        axle = [math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0]  # cylinder axis -> y
        mujoco.mju_mulQuat(wheel_quat, np.array(quat), np.array(axle))
        for side in (-1, 1):
            for end in (-1, 1):
                self.geom(
                    f"{name}_wheel_{'f' if end > 0 else 'r'}{'l' if side > 0 else 'r'}",
                    "car",
                    type=GEOM.mjGEOM_CYLINDER,
                    size=[wheel_radius, 0.1],
                    pos=at(end * 0.32 * length, side * (width / 2 - 0.1), wheel_radius),
                    quat=wheel_quat.tolist(),
                    rgba=[0.05, 0.05, 0.05, 1],
                )

    def _ramp(self, name: str, ramp: PlacedObstacle, ground: float) -> None:
        """A wedge rising along the ramp's +x from the ground to `height` (a convex mesh)."""
        length, width, height = ramp.extents
        half_l, half_w = length / 2, width / 2
        vertices = [
            [-half_l, -half_w, -0.1],
            [half_l, -half_w, -0.1],
            [half_l, -half_w, height],
            [-half_l, half_w, -0.1],
            [half_l, half_w, -0.1],
            [half_l, half_w, height],
            [-half_l, -half_w, 0.0],
            [-half_l, half_w, 0.0],
        ]
        self.spec.add_mesh(name=f"{name}_mesh", uservert=np.ravel(vertices).tolist())
        self.geom(
            name,
            "ground",
            type=GEOM.mjGEOM_MESH,
            meshname=f"{name}_mesh",
            pos=[ramp.x, ramp.y, ground],
            quat=yaw_quat(ramp.yaw),
            rgba=rgba("ground"),
        )
