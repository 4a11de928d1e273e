"""RRT local planner: valid, connected paths; the special cases; determinism; exact map checks."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from husky_sim.config import from_mapping
from husky_sim.errors import InputError
from husky_sim.planning.cloud_map import CloudMap
from husky_sim.planning.rrt import RrtConfig, build_cloud_map, plan_rrt, plan_rrt_on_map

START = np.array([0.0, 0.0])
GOAL = np.array([14.0, 0.0])
# A wall across the straight line: x in [7, 7.3], y in [-5, 1.5].
WALL = (7.0, 7.3, -5.0, 1.5)


def field(walls=(), x_range=(-3.0, 20.0), y_range=(-8.0, 8.0), spacing=0.2):
    """Flat ground sampled every `spacing` m (traversable, minus wall footprints) and wall
    outlines sampled every 0.05 m at two heights (obstacles); both (N, 3), world frame."""
    xs = np.arange(x_range[0], x_range[1] + 1e-9, spacing)
    ys = np.arange(y_range[0], y_range[1] + 1e-9, spacing)
    ground = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    obstacle = [np.zeros((0, 3))]
    for x0, x1, y0, y1 in walls:
        inside = (ground[:, 0] >= x0) & (ground[:, 0] <= x1)
        inside &= (ground[:, 1] >= y0) & (ground[:, 1] <= y1)
        ground = ground[~inside]
        outline = []
        for a, b in (
            ((x0, y0), (x1, y0)),
            ((x1, y0), (x1, y1)),
            ((x1, y1), (x0, y1)),
            ((x0, y1), (x0, y0)),
        ):
            count = int(np.ceil(np.hypot(b[0] - a[0], b[1] - a[1]) / 0.05)) + 1
            outline.append(np.linspace(a, b, count))
        outline = np.vstack(outline)
        for z in (0.2, 0.8):
            obstacle.append(np.column_stack([outline, np.full(len(outline), z)]))
    traversable = np.column_stack([ground, np.zeros(len(ground))])
    return traversable, np.vstack(obstacle)


def dense(path, step=0.01):
    """The polyline sampled every `step` m, vertices included."""
    pieces = [path[:1]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        count = max(1, int(np.ceil(np.hypot(*(b - a)) / step)))
        pieces.append(a + (np.arange(1, count + 1) / count)[:, None] * (b - a))
    return np.vstack(pieces)


@pytest.fixture(scope="module")
def wall_scene():
    traversable, obstacles = field([WALL])
    config = RrtConfig()
    cloud_map = build_cloud_map(traversable, obstacles, config, include=(START, GOAL))
    return traversable, obstacles, config, cloud_map


def assert_valid_path(path, traversable, obstacles, config, start_escape_radius=0.0):
    """Every point of the path (sampled every 1 cm) keeps raw obstacle points farther than
    robot_radius, and has a raw traversable point within epsilon (+1 cm between samples)."""
    points = dense(path)
    clearance = cKDTree(obstacles[:, :2]).query(points)[0]
    away = np.hypot(*(points - path[0]).T) >= start_escape_radius
    assert clearance[away].min() > config.robot_radius
    support = cKDTree(traversable[:, :2]).query(points)[0]
    assert support.max() <= config.epsilon + 0.01


def test_paths_join_start_to_goal_and_are_valid_over_many_seeds(wall_scene):
    traversable, obstacles, config, cloud_map = wall_scene
    for seed in range(25):
        result = plan_rrt_on_map(START, GOAL, cloud_map, np.random.default_rng(seed), config)
        assert result.goal_reached and not result.goal_collision
        np.testing.assert_allclose(result.path[0], START)
        np.testing.assert_allclose(result.path[-1], GOAL)
        assert_valid_path(result.path, traversable, obstacles, config)
        steps = np.hypot(*np.diff(result.path, axis=0).T)
        assert steps[:-1].max() <= config.epsilon + 1e-9  # tree edges; the last is the goal join
        assert result.nodes_used <= config.max_nodes


def test_wall_forces_a_detour_around_its_end(wall_scene):
    traversable, obstacles, config, cloud_map = wall_scene
    result = plan_rrt_on_map(START, GOAL, cloud_map, np.random.default_rng(3), config)
    assert result.goal_reached
    at_wall = dense(result.path)
    at_wall = at_wall[np.abs(at_wall[:, 0] - 7.15) < 0.2]
    # It passes above the wall end (y = 1.5) with the margin, or below its other end (-5).
    assert np.all((at_wall[:, 1] > 1.5 + config.robot_radius) | (at_wall[:, 1] < -5.0 - 1.0))
    length = np.hypot(*np.diff(result.path, axis=0).T).sum()
    assert length > np.hypot(*(GOAL - START)) + 0.3


def test_open_field_gives_the_straight_line():
    traversable, obstacles = field()
    result = plan_rrt(START, GOAL, traversable, obstacles, np.random.default_rng(0))
    assert result.goal_reached and result.nodes_used == 2 and result.iterations == 0
    np.testing.assert_allclose(result.path, [START, GOAL])


def test_goal_inside_an_obstacle_is_a_goal_collision(wall_scene):
    _, _, config, cloud_map = wall_scene
    for goal in ([7.15, -2.0], [7.15 + 0.9, -2.0]):  # in the wall; 0.75 m from its face
        result = plan_rrt_on_map(START, goal, cloud_map, np.random.default_rng(0), config)
        assert result.goal_collision and not result.goal_reached
        np.testing.assert_allclose(result.path, [START])
        assert result.nodes_used == 1


def test_unseen_goal_gives_the_path_to_the_nearest_node(wall_scene):
    traversable, obstacles, _, _ = wall_scene
    config = RrtConfig(max_nodes=300)
    goal = np.array([30.0, 3.0])  # 10 m beyond the last traversable point
    result = plan_rrt(START, goal, traversable, obstacles, np.random.default_rng(1), config)
    assert not result.goal_reached and not result.goal_collision and not result.goal_visible
    assert result.nodes_used == config.max_nodes
    distances = np.hypot(*(result.tree.nodes - goal).T)
    np.testing.assert_allclose(result.path[-1], result.tree.nodes[np.argmin(distances)])
    np.testing.assert_allclose(result.path[0], START)
    assert result.path[-1][0] > 15.0  # the tree went toward the goal
    assert_valid_path(result.path, traversable, obstacles, config)


def test_rrt_connect_joins_the_trees_with_valid_paths(wall_scene):
    traversable, obstacles, _, _ = wall_scene
    config = RrtConfig(mode="connect")
    cloud_map = build_cloud_map(traversable, obstacles, config, include=(START, GOAL))
    for seed in range(10):
        result = plan_rrt_on_map(START, GOAL, cloud_map, np.random.default_rng(seed), config)
        assert result.goal_reached
        np.testing.assert_allclose(result.path[0], START)
        np.testing.assert_allclose(result.path[-1], GOAL)
        assert_valid_path(result.path, traversable, obstacles, config)
        assert (result.tree.parents == -1).sum() == 2  # two roots: start and goal


def test_same_seed_same_result_and_seeds_differ(wall_scene):
    _, _, config, cloud_map = wall_scene
    for mode in ("rrt", "connect"):
        mode_config = RrtConfig(mode=mode)
        first, second, other = (
            plan_rrt_on_map(START, GOAL, cloud_map, np.random.default_rng(seed), mode_config)
            for seed in (7, 7, 8)
        )
        np.testing.assert_array_equal(first.path, second.path)
        np.testing.assert_array_equal(first.tree.nodes, second.tree.nodes)
        np.testing.assert_array_equal(first.tree.parents, second.tree.parents)
        assert not np.array_equal(first.tree.nodes, other.tree.nodes)
    del config


def test_start_inside_the_margin_escapes_without_getting_closer():
    traversable, obstacles = field([WALL])
    start = np.array([6.4, -2.0])  # 0.6 m in front of the wall's face
    goal = np.array([2.0, -2.0])
    config = RrtConfig()
    result = plan_rrt(start, goal, traversable, obstacles, np.random.default_rng(0), config)
    assert result.start_escape and result.goal_reached
    assert result.start_clearance == pytest.approx(0.6, abs=0.03)
    clearance = cKDTree(obstacles[:, :2]).query(dense(result.path))[0]
    assert clearance.min() >= result.start_clearance - 0.04  # never closer (voxel: 3.5 cm)
    far = np.hypot(*(dense(result.path) - start).T) >= config.robot_radius
    assert clearance[far].min() > config.robot_radius


def test_edges_are_checked_not_only_nodes():
    traversable, obstacles = field([(5.0, 5.1, -8.0, 8.0)])  # a thin wall across the field
    cloud_map = build_cloud_map(traversable, obstacles, RrtConfig())
    left, right = np.array([3.9, 0.0]), np.array([6.2, 0.0])
    assert cloud_map.valid(np.array([left, right])).all()  # both ends are fine ...
    assert not cloud_map.segment_valid(left, right)  # ... the edge is not
    result = plan_rrt([0.0, 0.0], [10.0, 0.0], traversable, obstacles, np.random.default_rng(0))
    assert not result.goal_reached and result.path[:, 0].max() < 5.0 - 1.0


def test_map_answers_equal_brute_force_kd_trees(wall_scene):
    """The raster shortcuts change speed, never answers: compare with plain KD-tree queries on
    the map's (downsampled) clouds, for points and for segments, scalar and vectorised."""
    traversable, _, _, _ = wall_scene
    rng = np.random.default_rng(0)
    # Sparse rings, so that support is often undecided by the cells.
    angles = rng.uniform(0, 2 * np.pi, 6000)
    radii = rng.choice(np.arange(2.0, 16.0, 0.75), 6000)
    rings = np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])
    _, obstacles = field([WALL])
    cloud_map = CloudMap(rings, obstacles, support_radius=0.4, robot_radius=1.0)
    support = cKDTree(cloud_map.traversable_points)
    clear = cKDTree(cloud_map.obstacle_points)

    def brute(points):
        supported = support.query(points)[0] <= cloud_map.support_radius
        return supported & (clear.query(points)[0] > cloud_map.obstacle_radius)

    points = rng.uniform([-16, -16], [16, 16], (20000, 2))
    np.testing.assert_array_equal(cloud_map.valid(points), brute(points))
    starts = rng.uniform([-12, -12], [12, 12], (400, 2))
    ends = starts + rng.uniform(-0.4, 0.4, (400, 2))
    ends[:50] = starts[:50] + rng.uniform(-8, 8, (50, 2))  # some long ones too
    vectorised = cloud_map.segments_valid(starts, ends)
    scalar = [cloud_map.segment_valid(a, b) for a, b in zip(starts, ends, strict=True)]
    expected = [
        brute(cloud_map.segment_samples(a, b)).all() for a, b in zip(starts, ends, strict=True)
    ]
    np.testing.assert_array_equal(vectorised, expected)
    np.testing.assert_array_equal(scalar, expected)
    assert 0.1 < np.mean(expected) < 0.9


@pytest.mark.parametrize(
    ("traversable", "obstacles", "start", "goal", "message"),
    [
        (np.zeros((0, 3)), np.zeros((0, 3)), (0, 0), (1, 0), "traversable: empty cloud"),
        (np.zeros((4, 3)), np.array([[0.0, np.nan, 0.0]]), (0, 0), (1, 0), "obstacles: 1 point"),
        (np.array([[np.inf, 0, 0]]), np.zeros((0, 3)), (0, 0), (1, 0), "traversable: 1 point"),
        (np.zeros(3), np.zeros((0, 3)), (0, 0), (1, 0), "traversable: expected an (N, 3)"),
        (np.zeros((4, 3)), np.zeros((0, 3)), (np.nan, 0), (1, 0), "start: expected finite"),
        (np.zeros((4, 3)), np.zeros((0, 3)), (0, 0), (1, np.inf), "goal: expected finite"),
    ],
)
def test_bad_inputs_raise_one_line_input_errors(traversable, obstacles, start, goal, message):
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")) as error:
        plan_rrt(start, goal, traversable, obstacles, np.random.default_rng(0))
    assert "\n" not in str(error.value)


def test_config_from_yaml_mapping_validates_fields():
    config = from_mapping(RrtConfig, {"epsilon": 0.5, "mode": "connect"}, where="rrt")
    assert config.epsilon == 0.5 and config.mode == "connect" and config.max_nodes == 1000
    with pytest.raises(InputError, match="rrt.mode"):
        from_mapping(RrtConfig, {"mode": "bfs"}, where="rrt")
    with pytest.raises(InputError, match="rrt.goal_bias"):
        from_mapping(RrtConfig, {"goal_bias": 1.5}, where="rrt")
    with pytest.raises(InputError, match="edge_resolution"):
        RrtConfig(edge_resolution=0.5)


def test_tree_edges_for_display(wall_scene):
    _, _, config, cloud_map = wall_scene
    result = plan_rrt_on_map(START, GOAL, cloud_map, np.random.default_rng(0), config)
    edges = result.tree.edges()
    assert edges.shape == (result.nodes_used - 1, 2, 2)
    assert result.tree.nodes.shape == (result.nodes_used, 2)
    assert result.time_s > 0 and result.iterations >= 1


def test_far_start_or_goal_keep_the_grid_small_and_answer_quickly():
    traversable, obstacles = field([WALL])
    config = RrtConfig(max_nodes=200)
    far_goal = plan_rrt(START, [1e4, 5.0], traversable, obstacles, np.random.default_rng(0), config)
    assert not far_goal.goal_reached and not far_goal.goal_visible
    assert far_goal.cloud_map.shape[0] * far_goal.cloud_map.shape[1] < 50_000
    assert far_goal.path[-1][0] > 15.0  # toward the goal, on seen ground
    far_start = plan_rrt([1e3, 0.0], GOAL, traversable, obstacles, np.random.default_rng(0))
    assert not far_start.goal_reached and far_start.iterations == 0
    np.testing.assert_allclose(far_start.path, [[1e3, 0.0]])


def test_connect_mode_with_an_unseen_goal_falls_back_to_one_tree():
    traversable, obstacles = field([WALL])
    config = RrtConfig(mode="connect", max_nodes=200)
    goal = np.array([30.0, 3.0])
    result = plan_rrt(START, goal, traversable, obstacles, np.random.default_rng(0), config)
    assert not result.goal_reached and (result.tree.parents == -1).sum() == 1
    assert result.nodes_used == 200


def test_start_at_the_goal_is_reached_at_once():
    traversable, obstacles = field()
    for mode in ("rrt", "connect"):
        config = RrtConfig(mode=mode)
        result = plan_rrt(
            START, START + 0.1, traversable, obstacles, np.random.default_rng(0), config
        )
        assert result.goal_reached and result.nodes_used == 1
        np.testing.assert_allclose(result.path, [START])
