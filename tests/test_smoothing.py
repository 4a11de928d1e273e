"""Path smoothing: short paths never fail, smoothed paths never enter the obstacle margin."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from husky_sim.errors import InputError
from husky_sim.planning.rrt import RrtConfig, build_cloud_map, plan_rrt_on_map
from husky_sim.planning.smoothing import SmoothingConfig, decimate, resample, smooth_path

WALL = (7.0, 7.3, -5.0, 1.5)
START, GOAL = np.array([0.0, 0.0]), np.array([14.0, 0.0])


def field(walls=(), spacing=0.2):
    """Flat ground over [-3, 20] x [-8, 8] minus the walls; wall outlines as obstacles."""
    xs, ys = np.arange(-3.0, 20.0 + 1e-9, spacing), np.arange(-8.0, 8.0 + 1e-9, spacing)
    ground = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    obstacle = [np.zeros((0, 2))]
    for x0, x1, y0, y1 in walls:
        inside = (ground[:, 0] >= x0) & (ground[:, 0] <= x1)
        ground = ground[~(inside & (ground[:, 1] >= y0) & (ground[:, 1] <= y1))]
        corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]
        for a, b in zip(corners[:-1], corners[1:], strict=True):
            obstacle.append(np.linspace(a, b, int(np.hypot(b[0] - a[0], b[1] - a[1]) / 0.05) + 2))
    return ground, np.vstack(obstacle)


def dense(path, step=0.01):
    pieces = [path[:1]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        count = max(1, int(np.ceil(np.hypot(*(b - a)) / step)))
        pieces.append(a + (np.arange(1, count + 1) / count)[:, None] * (b - a))
    return np.vstack(pieces)


@pytest.fixture(scope="module")
def scene():
    traversable, obstacles = field([WALL])
    config = RrtConfig()
    cloud_map = build_cloud_map(traversable, obstacles, config, include=(START, GOAL))
    return obstacles, config, cloud_map


def test_two_point_path_becomes_a_resampled_straight_line(scene):
    _, _, cloud_map = scene
    path = np.array([[0.0, 0.0], [3.0, 0.0]])
    smoothed = smooth_path(path, cloud_map)
    np.testing.assert_allclose(smoothed[0], path[0])
    np.testing.assert_allclose(smoothed[-1], path[1])
    np.testing.assert_allclose(smoothed[:, 1], 0.0, atol=1e-12)
    assert len(smoothed) == 16  # 3 m every 0.2 m
    short = smooth_path(np.array([[0.0, 0.0], [0.05, 0.0]]), cloud_map)  # shorter than spacing
    np.testing.assert_allclose(short, [[0.0, 0.0], [0.05, 0.0]])


@pytest.mark.parametrize("shortcut", [True, False])
def test_three_point_paths_never_fail(scene, shortcut):
    obstacles, config, cloud_map = scene
    config_smooth = SmoothingConfig(shortcut=shortcut)
    # Over the wall's top end, 1.14 m clear: the shortcut would pass 5 mm from the wall.
    corner = np.array([[4.0, 1.5], [7.15, 2.8], [10.3, 1.5]])
    tiny = np.array([[0.0, 0.0], [0.05, 0.02], [0.1, 0.0]])  # fewer resampled points than k=3
    for path in (corner, tiny):
        smoothed = smooth_path(path, cloud_map, config_smooth)
        np.testing.assert_allclose(smoothed[0], path[0])
        np.testing.assert_allclose(smoothed[-1], path[-1])
        assert np.isfinite(smoothed).all()
    smoothed = smooth_path(corner, cloud_map, config_smooth)
    assert cKDTree(obstacles).query(dense(smoothed))[0].min() > config.robot_radius


def test_smoothed_rrt_paths_never_come_within_robot_radius(scene):
    obstacles, config, cloud_map = scene
    tree = cKDTree(obstacles)
    for seed in range(15):
        result = plan_rrt_on_map(START, GOAL, cloud_map, np.random.default_rng(seed), config)
        for smoothing in (SmoothingConfig(), SmoothingConfig(tolerance=0.6)):
            smoothed = smooth_path(result.path, cloud_map, smoothing)
            np.testing.assert_allclose(smoothed[0], START)
            np.testing.assert_allclose(smoothed[-1], GOAL)
            assert tree.query(dense(smoothed))[0].min() > config.robot_radius
            steps = np.hypot(*np.diff(smoothed, axis=0).T)
            assert steps.sum() <= np.hypot(*np.diff(result.path, axis=0).T).sum() + 1e-6
            if smoothing.tolerance == 0.1:
                assert steps.max() <= 0.2 * 1.3  # resampled about every 0.2 m


def test_spline_falls_back_to_the_polyline_where_it_would_cut_into_the_margin(scene):
    obstacles, config, cloud_map = scene
    # Hug the wall's top end with 1.1 m clearance: a loose spline cuts the corner inward.
    path = np.array([[4.0, 0.5], [5.9, 2.6], [8.4, 2.6], [10.0, 0.5]])
    loose = SmoothingConfig(shortcut=False, tolerance=1.0)
    smoothed = smooth_path(path, cloud_map, loose)
    assert cKDTree(obstacles).query(dense(smoothed))[0].min() > config.robot_radius
    fitted = smooth_path(path, cloud_map, SmoothingConfig(shortcut=False, tolerance=0.01))
    assert np.abs(fitted - resample(path, 0.2)).max() < 0.1  # a tight fit stays close


def test_shortcut_removes_detours_and_keeps_what_it_cannot_replace(scene):
    _, _, cloud_map = scene
    zigzag = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, -1.0], [3.0, 1.0], [4.0, 0.0]])
    np.testing.assert_allclose(
        smooth_path(zigzag, cloud_map, SmoothingConfig(spline=False)), [[0, 0], [4, 0]]
    )
    unchanged = smooth_path(zigzag, cloud_map, SmoothingConfig(shortcut=False, spline=False))
    np.testing.assert_allclose(unchanged, zigzag)


def test_degenerate_and_bad_paths(scene):
    _, _, cloud_map = scene
    np.testing.assert_allclose(smooth_path(np.array([[1.0, 2.0]]), cloud_map), [[1.0, 2.0]])
    repeated = np.array([[0.0, 0.0], [0.0, 0.0], [2.0, 0.0], [2.0, 0.0]])
    smoothed = smooth_path(repeated, cloud_map)
    np.testing.assert_allclose(smoothed[[0, -1]], [[0.0, 0.0], [2.0, 0.0]])
    with pytest.raises(InputError, match="path"):
        smooth_path(np.zeros((0, 2)), cloud_map)
    with pytest.raises(InputError, match="path"):
        smooth_path(np.array([[0.0, np.nan], [1.0, 0.0]]), cloud_map)


def test_decimate_keeps_points_about_spacing_apart_and_never_cuts_into_the_margin(scene):
    obstacles, config, cloud_map = scene
    straight = resample(np.array([[0.0, 0.0], [5.0, 0.0]]), 0.2)
    kept = decimate(straight, 1.5, cloud_map)
    np.testing.assert_allclose(kept[[0, -1]], straight[[0, -1]])
    steps = np.diff(kept[:, 0])  # the first vertex at or past each 1.5 m, vertices 0.2 m apart
    assert np.all((steps[:-1] > 1.5 - 0.2 - 1e-9) & (steps[:-1] < 1.5 + 0.2 + 1e-9))
    assert len(decimate(straight[:2], 1.5, cloud_map)) == 2
    # Around the wall's top end with 1.1 m clearance: 3 m chords would cut the corner.
    hug = resample(np.array([[4.0, 0.5], [5.9, 2.6], [8.4, 2.6], [10.0, 0.5]]), 0.2)
    coarse = decimate(hug, 3.0, cloud_map)
    assert len(coarse) < len(hug)
    assert cKDTree(obstacles).query(dense(coarse))[0].min() > config.robot_radius
    rule = cloud_map.start_rule(coarse[0])
    assert cloud_map.segments_valid(coarse[:-1], coarse[1:], rule).all()
    assert not cloud_map.segment_valid(hug[0], hug[-1])  # the straight cut is not valid
