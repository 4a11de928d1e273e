"""Geoms of vegetation and kerbs: bushes, hedges, tall-grass patches and curbs.

Each builder takes a placed obstacle (centre m local ENU, yaw rad, full extents m), the terrain
height function and, for the irregular shapes, an explicit random generator (world.py hands
each obstacle `np.random.default_rng([world seed, 2, obstacle index])`), and adds named geoms
through `add_geom(name, class_name, **mujoco_geom_attributes)`.

- bush: 3-8 overlapping ellipsoids inside [length, width, height], rising from the ground.
- hedge: overlapping boxes along its length with jittered width, lateral offset and height.
- tall_grass: ONE box from the ground at the patch centre up to its height, with no contacts
  (contype = conaffinity = 0) in geom group 4, half transparent: the robot drives through it
  and the LiDAR models its porosity from the box (`grass_patches`).
- curb: boxes of at most CURB_SEGMENT_M each standing `height` above the ground at their middle.

Ditches are carved into the terrain (husky_sim.sim.terrain.carve_ditch); each also gets an
invisible, contact-free box of class `ditch` over its footprint (`add_ditch_marker`, MuJoCo
group 5, alpha 0: no ray, renderer or contact meets it), from which the LiDAR's ground truth
marks the carved ground non-traversable (the floor of a trench is no place to drive either).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from husky_sim.sim.semantics import CLASS_COLORS, CLASS_IDS, GeomSemantics

if TYPE_CHECKING:  # world.py imports this module
    from husky_sim.sim.world import PlacedObstacle

GEOM = mujoco.mjtGeom
GeomAdder = Callable[..., None]  # (name, class_name, **geom attributes) -> None
GroundAt = Callable[[float, float], float]  # local (x, y) m -> terrain height m

GRASS_GROUP = 4  # MuJoCo geom group of tall-grass boxes (hidden in the default viewer)
GRASS_ALPHA = 0.35
HEDGE_SEGMENT_M = 0.8  # nominal length of one hedge box
CURB_SEGMENT_M = 1.0  # longest curb box (each follows the ground at its middle)
_SINK_M = 0.1  # how far box bases reach below the lowest ground under them


@dataclass(frozen=True)
class MarkerBox:
    """A contact-free box as compiled (a tall-grass patch, a ditch's marker): centre (3,) m
    world frame (its bottom is centre[2] - half_extents[2]), half extents (3,) m along its own
    axes, yaw rad about +z."""

    geom_id: int
    centre: np.ndarray
    half_extents: np.ndarray
    yaw: float


def grass_patches(model: mujoco.MjModel, semantics: GeomSemantics) -> tuple[MarkerBox, ...]:
    """Every tall-grass box of a compiled world (static worldbody geoms: model frame = world)."""
    return _boxes_of_class(model, semantics, "tall_grass")


def _boxes_of_class(
    model: mujoco.MjModel, semantics: GeomSemantics, class_name: str
) -> tuple[MarkerBox, ...]:
    patches = []
    for geom_id in np.flatnonzero(semantics.class_id == CLASS_IDS[class_name]):
        w, _, _, z = model.geom_quat[geom_id]
        patches.append(
            MarkerBox(
                geom_id=int(geom_id),
                centre=model.geom_pos[geom_id].copy(),
                half_extents=model.geom_size[geom_id].copy(),
                yaw=2.0 * math.atan2(float(z), float(w)),
            )
        )
    return tuple(patches)


def yaw_quat(yaw: float) -> list[float]:
    """Quaternion (w, x, y, z) of a rotation by `yaw` rad about +z."""
    return [math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0)]


def rgba(class_name: str, alpha: float = 1.0) -> list[float]:
    """The class colour as MuJoCo rgba in [0, 1]."""
    red, green, blue = CLASS_COLORS[class_name]
    return [red / 255.0, green / 255.0, blue / 255.0, alpha]


class _Frame:
    """The obstacle's frame: local offsets (m, along / across its yaw) -> world (x, y)."""

    def __init__(self, x: float, y: float, yaw: float) -> None:
        self.x, self.y, self.yaw = x, y, yaw
        self.cos, self.sin = math.cos(yaw), math.sin(yaw)

    def at(self, along: float, across: float) -> tuple[float, float]:
        return (
            self.x + self.cos * along - self.sin * across,
            self.y + self.sin * along + self.cos * across,
        )


def add_bush(
    add_geom: GeomAdder,
    name: str,
    obstacle: PlacedObstacle,
    ground_at: GroundAt,
    rng: np.random.Generator,
) -> None:
    """3-8 ellipsoids, axes along the bush's yaw: a large main one reaching the full height and
    smaller ones centred inside the main one's footprint (so they overlap), every one inside
    the extents and with its bottom at or below the ground under its centre."""
    length, width, height = obstacle.extents
    frame = _Frame(obstacle.x, obstacle.y, obstacle.yaw)
    count = int(rng.integers(3, 9))
    main_x, main_y = 0.0, 0.0
    for part in range(count):
        if part == 0:
            semi_x = 0.5 * length * rng.uniform(0.6, 0.8)
            semi_y = 0.5 * width * rng.uniform(0.6, 0.8)
            top = height
            along = rng.uniform(-1.0, 1.0) * (0.5 * length - semi_x)
            across = rng.uniform(-1.0, 1.0) * (0.5 * width - semi_y)
            main_x, main_y, main_semi = along, across, (semi_x, semi_y)
        else:
            semi_x = 0.5 * length * rng.uniform(0.3, 0.55)
            semi_y = 0.5 * width * rng.uniform(0.3, 0.55)
            top = height * rng.uniform(0.5, 0.9)
            angle, reach = rng.uniform(0.0, 2.0 * math.pi), math.sqrt(rng.uniform())
            along = main_x + reach * main_semi[0] * math.cos(angle)
            across = main_y + reach * main_semi[1] * math.sin(angle)
            along = float(np.clip(along, -(0.5 * length - semi_x), 0.5 * length - semi_x))
            across = float(np.clip(across, -(0.5 * width - semi_y), 0.5 * width - semi_y))
        semi_z = 0.5 * top * rng.uniform(1.05, 1.3)  # the bottom sinks below the ground
        x, y = frame.at(along, across)
        add_geom(
            f"{name}_{part}",
            "bush",
            type=GEOM.mjGEOM_ELLIPSOID,
            size=[semi_x, semi_y, semi_z],
            pos=[x, y, ground_at(x, y) + top - semi_z],
            quat=yaw_quat(obstacle.yaw),
            rgba=rgba("bush"),
        )


def add_hedge(
    add_geom: GeomAdder,
    name: str,
    obstacle: PlacedObstacle,
    ground_at: GroundAt,
    rng: np.random.Generator,
) -> None:
    """Boxes of about HEDGE_SEGMENT_M along the hedge, overlapping by 15 % of a segment at each
    joint (never past its ends), width 70-100 % of the hedge's with a lateral jitter that keeps
    them inside it, height 80-100 % of the hedge's above the ground at their middle."""
    length, width, height = obstacle.extents
    frame = _Frame(obstacle.x, obstacle.y, obstacle.yaw)
    count = max(1, math.ceil(length / HEDGE_SEGMENT_M))
    step = length / count
    for part in range(count):
        start = max(-0.5 * length, -0.5 * length + (part - 0.15) * step)
        end = min(0.5 * length, -0.5 * length + (part + 1.15) * step)
        part_width = width * rng.uniform(0.7, 1.0)
        across = rng.uniform(-1.0, 1.0) * 0.5 * (width - part_width)
        top = height * rng.uniform(0.8, 1.0)
        _add_box(
            add_geom,
            f"{name}_{part}",
            "hedge",
            frame,
            (start, end),
            across,
            part_width,
            top,
            ground_at,
        )


def add_curb(add_geom: GeomAdder, name: str, obstacle: PlacedObstacle, ground_at: GroundAt) -> None:
    """Boxes of at most CURB_SEGMENT_M along the curb, each `height` above the ground at its
    middle (so the step stays that high over uneven terrain)."""
    length, width, height = obstacle.extents
    frame = _Frame(obstacle.x, obstacle.y, obstacle.yaw)
    count = max(1, math.ceil(length / CURB_SEGMENT_M))
    step = length / count
    for part in range(count):
        span = (-0.5 * length + part * step, -0.5 * length + (part + 1) * step)
        _add_box(add_geom, f"{name}_{part}", "curb", frame, span, 0.0, width, height, ground_at)


def add_tall_grass(
    add_geom: GeomAdder, name: str, obstacle: PlacedObstacle, ground_at: GroundAt
) -> None:
    """One contact-free box, bottom at the ground under the patch centre, top `height` above."""
    length, width, height = obstacle.extents
    ground = ground_at(obstacle.x, obstacle.y)
    add_geom(
        name,
        "tall_grass",
        type=GEOM.mjGEOM_BOX,
        size=[length / 2, width / 2, height / 2],
        pos=[obstacle.x, obstacle.y, ground + height / 2],
        quat=yaw_quat(obstacle.yaw),
        contype=0,
        conaffinity=0,
        group=GRASS_GROUP,
        rgba=rgba("tall_grass", GRASS_ALPHA),
    )


def _add_box(
    add_geom: GeomAdder,
    name: str,
    class_name: str,
    frame: _Frame,
    span: tuple[float, float],
    across: float,
    width: float,
    height: float,
    ground_at: GroundAt,
) -> None:
    """A box over [span] along the frame, `height` above the ground at its middle, its base
    _SINK_M below the lowest ground at its ends and middle."""
    start, end = span
    middle = 0.5 * (start + end)
    x, y = frame.at(middle, across)
    top = ground_at(x, y) + height
    bottom = min(ground_at(*frame.at(along, across)) for along in (start, middle, end)) - _SINK_M
    add_geom(
        name,
        class_name,
        type=GEOM.mjGEOM_BOX,
        size=[0.5 * (end - start), 0.5 * width, 0.5 * (top - bottom)],
        pos=[x, y, 0.5 * (top + bottom)],
        quat=yaw_quat(frame.yaw),
        rgba=rgba(class_name),
    )


DITCH_GROUP = 5


def add_ditch_marker(
    add_geom: GeomAdder, name: str, obstacle: PlacedObstacle, ground_at: GroundAt
) -> None:
    """The invisible footprint box of a ditch (module docstring): [length, width] on the
    ground, from the ditch's floor to 0.1 m above the ground at its centre."""
    length, width, depth = obstacle.extents
    top = ground_at(obstacle.x, obstacle.y) + 0.1
    add_geom(
        name,
        "ditch",
        type=GEOM.mjGEOM_BOX,
        size=[length / 2, width / 2, (depth + 0.1) / 2],
        pos=[obstacle.x, obstacle.y, top - (depth + 0.1) / 2],
        quat=yaw_quat(obstacle.yaw),
        contype=0,
        conaffinity=0,
        group=DITCH_GROUP,
        rgba=[0.0, 0.0, 0.0, 0.0],
    )


def ditch_markers(model: mujoco.MjModel, semantics: GeomSemantics) -> tuple[MarkerBox, ...]:
    """Every ditch marker box of a compiled world (its footprint)."""
    return _boxes_of_class(model, semantics, "ditch")
