"""Geometric traversability baseline on synthetic terrain with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from husky_sim.config import from_mapping
from husky_sim.errors import InputError
from husky_sim.perception.geometric import GeometricClassifier, GeometricConfig

SENSOR_HEIGHT = 0.7


def ground_patch(
    generator: np.random.Generator, half: float = 6.0, spacing: float = 0.1, slope_deg: float = 0
) -> np.ndarray:
    """Ground below the sensor rising along x at `slope_deg`, with 1 cm range noise."""
    axis = np.arange(-half, half, spacing)
    x, y = np.meshgrid(axis, axis, indexing="ij")
    z = -SENSOR_HEIGHT + np.tan(np.radians(slope_deg)) * x
    points = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    return points + generator.normal(0, 0.01, points.shape)


def box_surface(centre: tuple[float, float], size: tuple[float, float, float], spacing: float):
    """Points on the four sides and the top of a box standing on the ground."""
    sx, sy, sz = size
    x0, y0 = centre[0] - sx / 2, centre[1] - sy / 2
    bottom = -SENSOR_HEIGHT
    faces = []
    u, h = np.meshgrid(np.arange(0, sx, spacing), np.arange(0, sz, spacing), indexing="ij")
    faces += [np.stack([x0 + u, np.full_like(u, y), bottom + h], -1) for y in (y0, y0 + sy)]
    v, h = np.meshgrid(np.arange(0, sy, spacing), np.arange(0, sz, spacing), indexing="ij")
    faces += [np.stack([np.full_like(v, x), y0 + v, bottom + h], -1) for x in (x0, x0 + sx)]
    u, v = np.meshgrid(np.arange(0, sx, spacing), np.arange(0, sy, spacing), indexing="ij")
    faces.append(np.stack([x0 + u, y0 + v, np.full_like(u, bottom + sz)], -1))
    return np.concatenate([face.reshape(-1, 3) for face in faces])


def test_flat_ground_traversable_and_obstacles_not() -> None:
    generator = np.random.default_rng(0)
    ground = ground_patch(generator)
    wall = box_surface((3.0, 0.0), (0.3, 4.0, 1.5), 0.08)
    rock = box_surface((-2.0, 2.0), (0.6, 0.6, 0.4), 0.05)
    points = np.concatenate([ground, wall, rock]).astype(np.float32)
    traversable = GeometricClassifier().traversable(points)
    on_ground = traversable[: ground.shape[0]]
    assert on_ground.mean() > 0.95
    obstacle = traversable[ground.shape[0] :]
    raised = points[ground.shape[0] :, 2] > -SENSOR_HEIGHT + 0.2
    assert not obstacle[raised].any()


@pytest.mark.parametrize(
    ("slope_deg", "expected_at_least", "expected_at_most"), [(10.0, 0.97, 1.0), (35.0, 0.0, 0.05)]
)
def test_slope_limit(slope_deg: float, expected_at_least: float, expected_at_most: float) -> None:
    points = ground_patch(np.random.default_rng(1), half=3.0, slope_deg=slope_deg)
    fraction = GeometricClassifier().traversable(points).mean()
    assert expected_at_least <= fraction <= expected_at_most


def test_wide_flat_top_is_not_ground() -> None:
    """A car roof seen without its sides is caught by the clearance to the ground beside it."""
    generator = np.random.default_rng(2)
    ground = ground_patch(generator, half=5.0)
    under = (np.abs(ground[:, 0]) < 2.0) & (np.abs(ground[:, 1]) < 0.9)
    ground = ground[~under]  # the ground under the car is hidden
    axis_x, axis_y = np.meshgrid(np.arange(-2, 2, 0.1), np.arange(-0.9, 0.9, 0.1), indexing="ij")
    top = np.stack([axis_x.ravel(), axis_y.ravel(), np.full(axis_x.size, 0.8)], axis=1)
    points = np.concatenate([ground, top])
    traversable = GeometricClassifier().traversable(points)
    assert traversable[: ground.shape[0]].mean() > 0.9
    assert not traversable[ground.shape[0] :].any()


def test_inputs_and_config() -> None:
    classifier = GeometricClassifier()
    assert classifier.traversable(np.zeros((0, 3))).shape == (0,)
    structured = np.zeros(4, dtype=[("x", "f4"), ("y", "f4"), ("z", "f4"), ("ring", "u2")])
    assert classifier.classify(structured).dtype == np.float32
    with pytest.raises(InputError, match="points"):
        classifier.traversable(np.array([[0.0, 0.0, np.nan]]))
    config = from_mapping(GeometricConfig, {"max_slope": 15, "cell_size": 0.3}, "geometric")
    assert config.max_slope == pytest.approx(math.radians(15))
    with pytest.raises(InputError, match="max_slope"):
        from_mapping(GeometricConfig, {"max_slope": 95}, "geometric")
