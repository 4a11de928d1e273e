"""Simulation-labelled LiDAR datasets for traversability: random seeded worlds, scans of
randomised LiDARs (model, mount height, range noise, dropout: DatasetConfig).

Every world is drawn from one child seed of the dataset seed (`world_seeds`): terrain flat or
fractal (peak-to-peak amplitude and spectral roughness varied), a grass, road or ground surface,
and scatter of every obstacle class (walls, buildings, trees, cars, rocks, boxes) at varied
sizes and densities, plus ramps whose slopes straddle the 20 deg ground-truth limit; optionally
vegetation (bushes, hedges, tall grass hiding rocks) and ground features (curbs, ditches). The
robot is posed along a random drivable line, at random free spots and close to obstacles; from
each pose the LiDAR casts one full sweep and labels every point: traversable = a ground-class
geom (terrain or ramp) whose slope is within `max_slope` (the LiDAR's own ground truth: a ramp's
face, or the terrain smoothed at robot scale, `LidarConfig.slope_scale_m`), or a return from
tall grass (porous: husky_sim.sensors.tall_grass), else not.

On disk, one compressed shard per world (`world_0003.npz`) holding its scans concatenated:

    xyz             float32 (N, 3)  m, sensor frame at the point's firing time
    traversable     bool (N,)       ground truth
    label           int16 (N,)      semantic class id (semantics.CLASS_NAMES)
    ring            uint16 (N,)     beam index, 0 = highest
    scan_offsets    int64 (S + 1,)  scan s is rows scan_offsets[s]:scan_offsets[s + 1]
    poses           float64 (S, 3)  robot start pose x, y (m, local ENU), yaw (rad)
    sensor_position float64 (S, 3), sensor_rotation float64 (S, 3, 3): world-from-sensor
    sensor          str (S,)        LiDAR model of each scan (lidar_models; absent: OS1-128)
    mount_height    float64 (S,)    m, the sensor above the ground at rest (absent: 0.7)
    world_seed      int64 ()        the seed the world was drawn from

and `manifest.json`: dataset seed, config, per-shard world seeds and counts, class balance.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from husky_sim.config import constrained
from husky_sim.errors import InputError
from husky_sim.progress import progress_bar
from husky_sim.sim.semantics import CLASS_NAMES
from husky_sim.sim.world_config import ObstacleConfig, ScatterConfig, TerrainConfig, WorldConfig

MANIFEST = "manifest.json"
DATASET_FORMAT = "husky-sim-traversability-dataset-1"
_OBSTACLE_SIZES: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    # Full extents (min, max), meaning per type as world_config.DEFAULT_SIZES.
    "wall": ((2.0, 0.2, 0.5), (10.0, 0.5, 3.0)),
    "building": ((5.0, 5.0, 3.0), (14.0, 12.0, 10.0)),
    "tree": ((0.15, 1.0, 2.0), (0.6, 4.0, 9.0)),
    "car": ((3.6, 1.6, 1.3), (5.0, 2.0, 1.9)),
    "rock": ((0.2, 0.2, 0.15), (1.8, 1.5, 1.2)),
    "box": ((0.3, 0.3, 0.2), (2.0, 2.0, 1.5)),
}
_MAX_COUNT = {"wall": 6, "building": 3, "tree": 14, "car": 5, "rock": 18, "box": 10}


@dataclass(frozen=True)
class DatasetConfig:
    """What to generate: worlds x scans, the LiDAR (model, mount, noise, dropout), the worlds'
    size and vegetation, and the label limit.

    Every scan draws its own sensor from `sensors` (uniformly), its mount height uniformly in
    `mount_height` (m above the ground, at the default x = 0.2 m on the robot's axis), a
    multiplier of the model's range noise in `noise_scale` and a dropout fraction in `dropout`.
    The defaults are the single OS1-128 at 0.7 m the first datasets used. `columns` applies to
    the Ouster models; the Velodyne models take their own (lidar_models).
    """

    worlds: int = constrained(40, positive=True)
    scans_per_world: int = constrained(4, positive=True)
    seed: int = constrained(0, nonnegative=True)
    columns: int = constrained(1024, choices=(512, 1024, 2048))
    world_size: float = constrained(50.0, min=20.0, max=200.0)  # m, square side
    max_slope: float = constrained(math.radians(20.0), unit="deg", min=1.0, max=89.0)  # rad
    sensors: tuple[str, ...] = ("OS1-128",)
    mount_height: tuple[float, ...] = constrained((0.7, 0.7), min=0.2, max=3.0, length=2)  # m
    noise_scale: tuple[float, ...] = constrained((1.0, 1.0), min=0.0, max=10.0, length=2)
    dropout: tuple[float, ...] = constrained((0.0, 0.0), min=0.0, max=0.9, length=2)
    vegetation: bool = False  # bushes, hedges, tall grass (rocks in it), curbs and ditches

    def __post_init__(self) -> None:
        from husky_sim.sensors.lidar_models import lidar_model

        if self.columns not in (512, 1024, 2048):
            raise InputError(f"columns: expected 512, 1024 or 2048, got {self.columns}")
        if not self.sensors:
            raise InputError("sensors: expected at least one LiDAR model, got none")
        for name in self.sensors:
            try:
                lidar_model(name)
            except InputError as error:
                raise InputError(f"sensors: {error}") from None
        limits = {"mount_height": (0.2, 3.0), "noise_scale": (0.0, 10.0), "dropout": (0.0, 0.9)}
        for field, (least, most) in limits.items():
            low, high = getattr(self, field)
            if not (least <= low <= most and least <= high <= most):
                raise InputError(
                    f"{field}: expected values in [{least:g}, {most:g}], got [{low:g}, {high:g}]"
                )
            if low > high:
                raise InputError(
                    f"{field}: expected [min, max] with min <= max, got [{low}, {high}]"
                )


def world_seeds(config: DatasetConfig) -> list[int]:
    """The world seed of every world (deterministic in the dataset seed, distinct per index)."""
    sequence = np.random.SeedSequence([config.seed, 6])
    return [int(state.generate_state(1)[0]) for state in sequence.spawn(config.worlds)]


def random_world(world_seed: int, size: float = 50.0, vegetation: bool = False) -> WorldConfig:
    """A random world (terrain, surface, scatter of every class, ramps) drawn from `world_seed`;
    with `vegetation`, also bushes, hedges, tall grass with rocks hidden in it, curbs and
    ditches (`vegetation_obstacles`, from a stream of its own: the rest of the world is the
    same with or without)."""
    rng = np.random.default_rng([world_seed, 0])
    half = size / 2.0
    flat = rng.random() < 0.3
    terrain = TerrainConfig(
        type="flat" if flat else "fractal",
        amplitude=float(rng.uniform(0.2, 1.6)),
        roughness=float(rng.uniform(2.0, 3.4)),
        surface=str(rng.choice(("grass", "road", "ground"))),
    )
    region = (-half, -half, half, half)
    density = rng.uniform(0.2, 1.0)  # one knob for the whole world: sparse to cluttered
    scatter = []
    for kind, (low, high) in _OBSTACLE_SIZES.items():
        count = int(rng.binomial(_MAX_COUNT[kind], density))
        scatter.append(ScatterConfig(kind, count, region, low, high, spacing=1.5))  # type: ignore[arg-type]
    scatter.extend(_ramps(rng, region))
    obstacles = (
        vegetation_obstacles(np.random.default_rng([world_seed, 2]), half) if vegetation else ()
    )
    return WorldConfig(
        name=f"dataset-{world_seed}",
        size=(size, size),
        seed=int(rng.integers(0, 2**31 - 1)),
        terrain=terrain,
        obstacles=obstacles,
        scatter=tuple(scatter),
        keepout=((0.0, 0.0, 2.0),),
    )


# Per kind of vegetation or ground feature: (most per world, extents min, extents max), extents
# as world_config.DEFAULT_SIZES: [length, width, height] (a ditch's height is its depth).
_VEGETATION: dict[str, tuple[int, tuple[float, float, float], tuple[float, float, float]]] = {
    "tall_grass": (6, (2.0, 2.0, 0.3), (9.0, 7.0, 1.0)),
    "bush": (10, (0.6, 0.6, 0.4), (2.5, 2.2, 1.8)),
    "hedge": (3, (3.0, 0.6, 0.7), (12.0, 1.3, 2.2)),
    "curb": (4, (3.0, 0.15, 0.08), (12.0, 0.35, 0.25)),
    "ditch": (2, (4.0, 0.6, 0.25), (12.0, 1.6, 0.7)),
}


def vegetation_obstacles(rng: np.random.Generator, half: float) -> tuple[ObstacleConfig, ...]:
    """Vegetation and ground features at random places in a square of half side `half` (m),
    kept 3 m clear of the origin (the keep-out circle) and 2 m inside the edge: tall-grass
    patches (each with 0-2 rocks of 0.2-0.5 m hidden in it), bushes, hedges, curbs, ditches."""
    obstacles: list[ObstacleConfig] = []
    density = rng.uniform(0.3, 1.0)
    for kind, (most, low, high) in _VEGETATION.items():
        for _ in range(int(rng.binomial(most, density))):
            extents = tuple(float(v) for v in rng.uniform(low, high))
            reach = 0.5 * math.hypot(extents[0], extents[1])
            for _attempt in range(20):
                x, y = rng.uniform(-half + 2.0 + reach, half - 2.0 - reach, 2)
                if math.hypot(x, y) > 3.0 + reach:
                    break
            else:
                continue
            yaw = float(rng.uniform(-math.pi, math.pi))
            obstacles.append(ObstacleConfig(kind, (float(x), float(y)), yaw, extents))  # type: ignore[arg-type]
            if kind != "tall_grass":
                continue
            along, across = (
                np.array([math.cos(yaw), math.sin(yaw)]),
                np.array([-math.sin(yaw), math.cos(yaw)]),
            )
            for _rock in range(int(rng.integers(0, 3))):
                u, v = rng.uniform(-0.4, 0.4, 2) * extents[:2]
                rx, ry = np.array([x, y]) + u * along + v * across
                size = tuple(float(e) for e in rng.uniform((0.2, 0.2, 0.15), (0.5, 0.45, 0.45)))
                obstacles.append(ObstacleConfig("rock", (float(rx), float(ry)), yaw, size))
    return tuple(obstacles)


def _ramps(rng: np.random.Generator, region: tuple[float, ...]) -> list[ScatterConfig]:
    """Ramps in two scatters: gentle ones (8-18 deg) and steep ones (23-40 deg)."""
    ramps = []
    for slope_range in ((8.0, 18.0), (23.0, 40.0)):
        count = int(rng.integers(0, 4))
        length = float(rng.uniform(2.5, 5.0))
        low, high = (length * math.tan(math.radians(angle)) for angle in slope_range)
        # Size is drawn per axis: fixing the length keeps the slope within its range.
        ramps.append(
            ScatterConfig(
                "ramp",
                count,
                region,
                (length, 1.5, low),
                (length, 3.0, high),
                spacing=1.5,
            )
        )
    return ramps


def scan_poses(
    world, count: int, rng: np.random.Generator, clearance: float = 1.2
) -> list[tuple[float, float, float]]:
    """`count` robot poses (x, y m; yaw rad): half along a drivable line, a quarter at free
    spots, a quarter close to an obstacle.

    A pose is free when no obstacle footprint comes within `clearance` m of the robot centre.
    The line runs through a random point at a random heading; poses on it face along it. A
    close pose stands 0.7-1.5 m beyond one obstacle's footprint, facing it within 60 degrees
    (what the robot sees when it passes a rock or a box; other footprints still kept clear).
    """
    half_x, half_y = world.config.half_extent
    margin = 3.0
    # Tall grass is driven through: poses in it are wanted.
    obstacles = [(o.x, o.y, o.footprint_radius) for o in world.obstacles if o.type != "tall_grass"]

    def free(x: float, y: float, gap: float) -> bool:
        return all(math.hypot(x - ox, y - oy) > radius + gap for ox, oy, radius in obstacles)

    poses: list[tuple[float, float, float]] = []
    along_line = count // 2
    at_free_spots = along_line + (count - along_line + 1) // 2
    heading = float(rng.uniform(-math.pi, math.pi))
    anchor = rng.uniform((-half_x / 2, -half_y / 2), (half_x / 2, half_y / 2))
    for _ in range(200 * max(count, 1)):
        if len(poses) >= count:
            break
        gap = clearance
        if len(poses) < along_line:
            distance = rng.uniform(-max(half_x, half_y), max(half_x, half_y))
            x, y = anchor + distance * np.array([math.cos(heading), math.sin(heading)])
            yaw = heading + float(rng.normal(0.0, 0.1))
        elif len(poses) < at_free_spots or not obstacles:
            x, y = rng.uniform((-half_x, -half_y), (half_x, half_y))
            yaw = float(rng.uniform(-math.pi, math.pi))
        else:
            ox, oy, radius = obstacles[int(rng.integers(len(obstacles)))]
            bearing = float(rng.uniform(-math.pi, math.pi))
            reach = radius + float(rng.uniform(0.7, 1.5))
            x, y = ox + reach * math.cos(bearing), oy + reach * math.sin(bearing)
            yaw = bearing + math.pi + float(rng.uniform(-1.0, 1.0)) * math.radians(60.0)
            gap = 0.6
        if abs(x) > half_x - margin or abs(y) > half_y - margin or not free(x, y, gap):
            continue
        poses.append((float(x), float(y), yaw))
    while len(poses) < count:  # crowded world: the keep-out circle at the origin is always free
        poses.append((0.0, 0.0, float(rng.uniform(-math.pi, math.pi))))
    return poses


def scan_sensors(config: DatasetConfig, world_seed: int) -> list[ScanSensor]:
    """The sensor of every scan of a world (drawn from its own stream: the poses and the world
    do not depend on it)."""
    rng = np.random.default_rng([world_seed, 3])
    sensors = []
    for _ in range(config.scans_per_world):
        name = config.sensors[int(rng.integers(len(config.sensors)))]
        sensors.append(
            ScanSensor(
                name,
                float(rng.uniform(*config.mount_height)),
                float(rng.uniform(*config.noise_scale)),
                float(rng.uniform(*config.dropout)),
            )
        )
    return sensors


@dataclass(frozen=True)
class ScanSensor:
    """The LiDAR of one scan: model name, mount height (m), range-noise multiplier, dropout."""

    model: str
    mount_height: float
    noise_scale: float
    dropout: float

    def lidar_config(self, config: DatasetConfig):
        """The LidarConfig of this scan: the dataset's columns where they are one of the
        model's modes (the Ouster models), else the model's own (Velodyne: by its rate)."""
        from husky_sim.sensors.lidar_config import LidarConfig
        from husky_sim.sensors.lidar_models import lidar_model

        model = lidar_model(self.model)
        columns = config.columns if config.columns in model.columns_allowed else None
        return LidarConfig(
            model=self.model,
            columns=columns,
            max_slope=config.max_slope,
            range_noise_m=model.range_noise_m * self.noise_scale,
            dropout=self.dropout,
            mount_position=(0.2, 0.0, self.mount_height),
        )


def generate_world_scans(config: DatasetConfig, world_seed: int) -> dict[str, np.ndarray]:
    """Build one random world and cast `scans_per_world` labelled sweeps: a shard's arrays."""
    import mujoco

    from husky_sim.sensors.lidar import Lidar
    from husky_sim.sensors.raycast import Raycaster
    from husky_sim.sensors.suite import sensor_rng
    from husky_sim.sim.simulation import Simulation, StartPose
    from husky_sim.sim.world import build_world

    world = build_world(random_world(world_seed, config.world_size, config.vegetation))
    poses = scan_poses(world, config.scans_per_world, np.random.default_rng([world_seed, 1]))
    sensors = scan_sensors(config, world_seed)
    sim = Simulation(world, start=StartPose(*poses[0]))
    raycaster = Raycaster.from_model(sim.model, sim.data, sim.semantics)
    rng = sensor_rng(world_seed, "lidar")
    clouds, positions, rotations = [], [], []
    for index, (pose, sensor) in enumerate(zip(poses, sensors, strict=True)):
        if index > 0:
            sim.start = StartPose(*pose)
            sim.reset()
        lidar = Lidar(sensor.lidar_config(config), sim.model, sim.semantics, rng, raycaster)
        mujoco.mj_forward(sim.model, sim.data)  # the site where this scan's mount put it
        cloud = lidar.sample(sim.data)
        clouds.append(cloud.points)
        positions.append(cloud.sensor_position)
        rotations.append(cloud.sensor_rotation)
    points = np.concatenate(clouds)
    sizes = [cloud.size for cloud in clouds]
    return {
        "xyz": np.stack([points["x"], points["y"], points["z"]], axis=1).astype(np.float32),
        "traversable": points["traversable"].astype(bool),
        "label": points["label"].astype(np.int16),
        "ring": points["ring"].astype(np.uint16),
        "scan_offsets": np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64),
        "poses": np.asarray(poses, dtype=np.float64),
        "sensor_position": np.asarray(positions, dtype=np.float64),
        "sensor_rotation": np.asarray(rotations, dtype=np.float64),
        "sensor": np.asarray([sensor.model for sensor in sensors]),
        "mount_height": np.asarray([sensor.mount_height for sensor in sensors]),
        "world_seed": np.asarray(world_seed, dtype=np.int64),
    }


def _shard_summary(arrays: dict[str, np.ndarray]) -> dict[str, object]:
    labels, counts = np.unique(arrays["label"], return_counts=True)
    return {
        "world_seed": int(arrays["world_seed"]),
        "scans": int(arrays["scan_offsets"].size - 1),
        "points": int(arrays["traversable"].size),
        "traversable_points": int(np.count_nonzero(arrays["traversable"])),
        "class_points": {CLASS_NAMES[int(k)]: int(c) for k, c in zip(labels, counts, strict=True)},
        "sensors": [str(name) for name in arrays["sensor"]],
        "mount_heights": [round(float(h), 3) for h in arrays["mount_height"]],
    }


def config_record(config: DatasetConfig) -> dict:
    """The config as the manifest stores it (JSON types; the slope limit in degrees)."""
    record = json.loads(json.dumps(asdict(config)))
    record["max_slope_deg"] = math.degrees(record.pop("max_slope"))
    return record


def generate_dataset(config: DatasetConfig, out_dir: str | Path, progress: bool = True) -> dict:
    """Write one shard per world and `manifest.json` into `out_dir`; returns the manifest.
    progress: a bar of worlds done on a terminal's stderr (never in logs)."""
    from husky_sim.recording.outputs import atomic_write_npz, atomic_write_text

    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"--out: expected a folder, got the file {out_dir}")
    out_dir.mkdir(parents=True, exist_ok=True)
    shards = []
    seeds = world_seeds(config)
    for index, world_seed in enumerate(
        progress_bar(seeds, desc="worlds", unit="world", enabled=progress)
    ):
        arrays = generate_world_scans(config, world_seed)
        name = f"world_{index:04d}.npz"
        atomic_write_npz(out_dir / name, **arrays)
        shards.append({"file": name, **_shard_summary(arrays)})
    points = sum(shard["points"] for shard in shards)
    traversable = sum(shard["traversable_points"] for shard in shards)
    class_points: dict[str, int] = {}
    for shard in shards:
        for name, count in shard["class_points"].items():
            class_points[name] = class_points.get(name, 0) + count
    manifest = {
        "format": DATASET_FORMAT,
        "config": config_record(config),
        "world_seeds": seeds,
        "scans": sum(shard["scans"] for shard in shards),
        "points": points,
        "traversable_fraction": traversable / points if points else 0.0,
        "class_points": dict(sorted(class_points.items())),
        "shards": shards,
    }
    atomic_write_text(out_dir / MANIFEST, json.dumps(manifest, indent=2) + "\n")
    return manifest


@dataclass(frozen=True)
class Scan:
    """One labelled scan read back from a shard (sensor-frame xyz, metres)."""

    world_seed: int
    xyz: np.ndarray  # float32 (N, 3)
    traversable: np.ndarray  # bool (N,)
    label: np.ndarray  # int16 (N,)
    sensor: str = "OS1-128"  # LiDAR model (shards written before sensors were drawn: OS1-128)
    mount_height: float = 0.7  # m above the ground


def read_manifest(data_dir: str | Path) -> dict:
    """The manifest of a dataset folder; a missing or malformed one is an InputError."""
    path = Path(data_dir) / MANIFEST
    if not Path(data_dir).is_dir():
        raise InputError(f"--data: not a folder: {data_dir}")
    if not path.is_file():
        raise InputError(f"--data: no {MANIFEST} in {data_dir} (make one with `husky-sim dataset`)")
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as error:
        raise InputError(f"{path}: unreadable manifest ({type(error).__name__})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != DATASET_FORMAT:
        raise InputError(f"{path}: not a {DATASET_FORMAT} manifest")
    return manifest


def read_shard(path: str | Path) -> list[Scan]:
    """The scans of one shard file."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as shard:
            offsets = shard["scan_offsets"]
            seed = int(shard["world_seed"])
            xyz, traversable, label = shard["xyz"], shard["traversable"], shard["label"]
            scans = offsets.size - 1
            sensors = shard["sensor"] if "sensor" in shard else np.full(scans, "OS1-128")
            heights = shard["mount_height"] if "mount_height" in shard else np.full(scans, 0.7)
    except (OSError, KeyError, ValueError) as error:
        raise InputError(f"{path}: unreadable dataset shard ({type(error).__name__})") from None
    return [
        Scan(
            seed,
            xyz[start:end],
            traversable[start:end],
            label[start:end],
            str(sensors[index]),
            float(heights[index]),
        )
        for index, (start, end) in enumerate(zip(offsets[:-1], offsets[1:], strict=True))
    ]


def iter_scans(data_dir: str | Path, world_seeds_wanted: set[int] | None = None) -> Iterator[Scan]:
    """Every scan of a dataset folder (optionally only those of some world seeds)."""
    manifest = read_manifest(data_dir)
    for shard in manifest["shards"]:
        if world_seeds_wanted is not None and shard["world_seed"] not in world_seeds_wanted:
            continue
        yield from read_shard(Path(data_dir) / shard["file"])
