"""World description: terrain, obstacles, seeded scatter and geo-reference (YAML sections)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from husky_sim.config import constrained, from_mapping, load_yaml
from husky_sim.errors import InputError
from husky_sim.geo import DEFAULT_REFERENCE_LAT, DEFAULT_REFERENCE_LON

ObstacleType = Literal[
    "wall",
    "building",
    "tree",
    "car",
    "rock",
    "box",
    "ramp",
    "bush",
    "hedge",
    "tall_grass",
    "curb",
    "ditch",
]

# Full extents (m) used when an obstacle gives no size. Meaning per type:
#   wall, building, box, car, ramp: [length (x), width (y), height (z)]
#   bush, hedge, tall_grass, curb: [length (x), width (y), height (z)]
#   ditch: [length (x), width (y), depth (z, below the terrain)]
#   tree: [trunk diameter, crown diameter, total height];  rock: ellipsoid [x, y, z] extents
DEFAULT_SIZES: dict[str, tuple[float, float, float]] = {
    "wall": (6.0, 0.3, 2.0),
    "building": (12.0, 10.0, 8.0),
    "tree": (0.35, 3.0, 6.0),
    "car": (4.4, 1.8, 1.5),  # a typical compact car
    "rock": (0.8, 0.6, 0.5),
    "box": (1.0, 1.0, 1.0),
    "ramp": (4.0, 2.0, 0.8),
    "bush": (1.6, 1.3, 1.1),
    "hedge": (8.0, 1.0, 1.6),
    "tall_grass": (4.0, 3.0, 0.6),
    "curb": (6.0, 0.3, 0.15),
    "ditch": (8.0, 1.5, 0.6),
}

# Largest third extent (m) per type where a bound keeps the type what it claims to be: grass
# the robot can drive through, a curb that is a step (not a wall), a ditch it could not climb
# out of anyway (deeper changes nothing but the heightfield's span).
MAX_HEIGHTS: dict[str, float] = {"tall_grass": 2.0, "curb": 0.5, "ditch": 3.0}


def check_extents(type_name: str, extents: tuple[float, ...] | None, field_name: str) -> None:
    """Raise InputError (one line, naming `field_name`) when `extents` break the bound of
    MAX_HEIGHTS for `type_name`; None (the type default) always passes."""
    bound = MAX_HEIGHTS.get(type_name)
    if extents is None or bound is None or extents[2] <= bound:
        return
    what = "depth" if type_name == "ditch" else "height"
    raise InputError(
        f"{field_name}: a {type_name}'s {what} (third value) must be at most {bound:g} m, "
        f"got {list(extents)}"
    )


@dataclass(frozen=True)
class ReferenceConfig:
    """Geo-reference of the local origin (WGS84 degrees); default the thesis' base station."""

    latitude: float = constrained(DEFAULT_REFERENCE_LAT, min=-80.0, max=84.0)
    longitude: float = constrained(DEFAULT_REFERENCE_LON, min=-180.0, max=180.0)


@dataclass(frozen=True)
class TerrainConfig:
    """Ground: a flat plane, a seeded fractal heightfield, or a heightfield read from a file.

    `amplitude` is the peak-to-peak height (m) of a fractal or PNG heightfield; an .npy file holds
    heights in metres. `roughness` is the spectral exponent of the fractal (higher = smoother).
    """

    type: str = constrained("flat", choices=("flat", "fractal", "file"))
    resolution: float = constrained(0.25, positive=True)  # m per heightfield cell
    amplitude: float = constrained(0.3, nonnegative=True)  # m
    roughness: float = constrained(2.2, min=0.5, max=4.0)
    file: str = ""
    surface: str = constrained("grass", choices=("ground", "grass", "road"))
    friction: float = constrained(1.0, positive=True)


@dataclass(frozen=True)
class ObstacleConfig:
    """One obstacle: class, position (m, local ENU), heading (deg in YAML) and full extents (m)."""

    type: ObstacleType
    pos: tuple[float, ...] = constrained(length=2)
    yaw: float = constrained(0.0, unit="deg")
    size: tuple[float, ...] | None = constrained(None, positive=True, length=3)

    def __post_init__(self) -> None:
        check_extents(self.type, self.size, "size")

    @property
    def extents(self) -> tuple[float, float, float]:
        """Full extents, the type default when the YAML gives none."""
        return self.size if self.size is not None else DEFAULT_SIZES[self.type]  # type: ignore[return-value]


@dataclass(frozen=True)
class ScatterConfig:
    """Obstacles of one type scattered uniformly in a region, sizes uniform in [min, max].

    Positions avoid the world's keep-out circles and each other (`spacing`, m between centres).
    """

    type: ObstacleType
    count: int = constrained(10, nonnegative=True)
    region: tuple[float, ...] = constrained(
        (-20.0, -20.0, 20.0, 20.0), length=4
    )  # xmin ymin xmax ymax
    size_min: tuple[float, ...] | None = constrained(None, positive=True, length=3)
    size_max: tuple[float, ...] | None = constrained(None, positive=True, length=3)
    spacing: float = constrained(1.0, nonnegative=True)

    def __post_init__(self) -> None:
        check_extents(self.type, self.size_min, "size_min")
        check_extents(self.type, self.size_max, "size_max")


@dataclass(frozen=True)
class WorldConfig:
    """A world: square extent (m, centred on the origin), terrain, obstacles, scatter, reference."""

    name: str = "world"
    size: tuple[float, ...] = constrained((60.0, 60.0), positive=True, length=2)  # m, x and y
    seed: int = constrained(0, nonnegative=True)
    reference: ReferenceConfig = ReferenceConfig()
    terrain: TerrainConfig = TerrainConfig()
    obstacles: tuple[ObstacleConfig, ...] = ()
    scatter: tuple[ScatterConfig, ...] = ()
    keepout: tuple[tuple[float, ...], ...] = ()  # [x, y, radius] circles kept free of scatter
    osm: str = ""  # OpenStreetMap extract (relative to the YAML) adding buildings, roads, trees
    base_dir: str = ""  # folder relative file paths resolve against (set by the loader)

    def __post_init__(self) -> None:
        half_x, half_y = self.size[0] / 2.0, self.size[1] / 2.0
        for index, obstacle in enumerate(self.obstacles):
            x, y = obstacle.pos
            if abs(x) > half_x or abs(y) > half_y:
                raise InputError(
                    f"obstacles[{index}].pos: expected a point inside the world "
                    f"(|x| <= {half_x:g}, |y| <= {half_y:g}), got [{x:g}, {y:g}]"
                )
            if obstacle.type == "ditch" and min(obstacle.extents[:2]) < 2 * self.terrain.resolution:
                raise InputError(
                    f"obstacles[{index}].size: a ditch's length and width must be at least two "
                    f"terrain cells ({2 * self.terrain.resolution:g} m), "
                    f"got {list(obstacle.extents)}"
                )
        for index, circle in enumerate(self.keepout):
            if len(circle) != 3 or circle[2] <= 0:
                raise InputError(
                    f"keepout[{index}]: expected [x, y, radius > 0], got {list(circle)}"
                )
        for index, scatter in enumerate(self.scatter):
            xmin, ymin, xmax, ymax = scatter.region
            if not (xmin < xmax and ymin < ymax):
                raise InputError(
                    f"scatter[{index}].region: expected [xmin, ymin, xmax, ymax] with min < max, "
                    f"got {list(scatter.region)}"
                )
            smallest = scatter.size_min or DEFAULT_SIZES[scatter.type]
            if scatter.type == "ditch" and min(smallest[:2]) < 2 * self.terrain.resolution:
                raise InputError(
                    f"scatter[{index}].size_min: a ditch's length and width must be at least "
                    f"two terrain cells ({2 * self.terrain.resolution:g} m), got {list(smallest)}"
                )
        if self.osm and not self.osm.endswith(".osm"):
            raise InputError(f"osm: expected an .osm file, got {self.osm!r}")
        if self.terrain.type == "file" and not self.terrain.file:
            raise InputError("terrain.file: required when terrain.type is 'file'")

    @property
    def half_extent(self) -> tuple[float, float]:
        """Half the world size in x and y (m)."""
        return self.size[0] / 2.0, self.size[1] / 2.0

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        """Whether (x, y) lies inside the world, at least `margin` from its edge."""
        half_x, half_y = self.half_extent
        return abs(x) <= half_x - margin and abs(y) <= half_y - margin


def load_world(path: str | Path) -> WorldConfig:
    """Read a world YAML file into a validated WorldConfig."""
    path = Path(path)
    mapping = load_yaml(path)
    return world_from_mapping(mapping, source=str(path), base_dir=path.parent)


def world_from_mapping(
    mapping: dict, source: str = "", where: str = "", base_dir: Path | None = None
) -> WorldConfig:
    """Build a WorldConfig from a parsed mapping; `where` prefixes field paths in messages."""
    world = from_mapping(WorldConfig, mapping, where=where, source=source)
    if base_dir is not None and not world.base_dir:
        world = _with_base_dir(world, str(base_dir))
    return world


def _with_base_dir(world: WorldConfig, base_dir: str) -> WorldConfig:
    from dataclasses import replace

    return replace(world, base_dir=base_dir)


def jittered(
    world: WorldConfig, rng: np.random.Generator, shift_m: float = 0.5, turn_deg: float = 10.0
) -> WorldConfig:
    """A seeded variant of `world`: every placed obstacle moved by up to `shift_m` in x and y
    and turned by up to `turn_deg` (uniform), kept inside the world, and a new scatter seed."""
    from dataclasses import replace

    half_x, half_y = world.half_extent
    obstacles = []
    for obstacle in world.obstacles:
        dx, dy, turn = rng.uniform(-1.0, 1.0, 3)
        x = float(np.clip(obstacle.pos[0] + shift_m * dx, -half_x, half_x))
        y = float(np.clip(obstacle.pos[1] + shift_m * dy, -half_y, half_y))
        yaw = obstacle.yaw + math.radians(turn_deg) * float(turn)
        obstacles.append(replace(obstacle, pos=(x, y), yaw=yaw))
    return replace(world, obstacles=tuple(obstacles), seed=int(rng.integers(2**31)))
