"""The waypoint and navigator policies on synthetic sweeps and poses, without the simulator.

A `SyntheticWorld` is flat ground (z = 0) plus obstacle points; its sweeps are what an OS1 at
0.7 m would return: rings of ground points from where its lowest beam (22.5 deg down) meets
the ground, obstacle points between that beam and its highest (22.5 deg up), nothing behind
what stands lower than the sensor (a shadow per 1 deg of azimuth). The robot is a unicycle
integrating the commanded Twist every 0.1 s; the estimate is its true pose unless a test takes
the GNSS away.
"""

from __future__ import annotations

import math
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from husky_sim.geo import LocalFrame
from husky_sim.navigation.mission import WaypointPolicy
from husky_sim.navigation.navigator import NavigatorPolicy, PlanRecord, State
from husky_sim.policy import Estimate, Event, Observation, Policy, PolicyContext, RobotGeometry
from husky_sim.sensors.point_cloud import POINT_DTYPE, PointCloud
from husky_sim.types import Pose2D, Twist

PERIOD = 0.1  # s, control period and LiDAR sweep period
LIDAR_MOUNT = (0.0, 0.0, 0.7)  # m, base frame
LOWEST_BEAM = math.tan(math.radians(22.5))  # slope of the lowest beam below the horizon
SHADOW_BIN = math.radians(1.0)


# --- the synthetic world ------------------------------------------------------------------
def block(low: tuple[float, float, float], high: tuple[float, float, float], step: float = 0.05):
    """Points filling the box low..high (m, world frame) every `step`."""
    axes = [np.arange(a, b + 1e-9, step) for a, b in zip(low, high, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def wall(start: tuple[float, float], end: tuple[float, float], height: float = 1.5):
    """A wall's faces from start to end (m, world frame): points 0.04 m apart along it
    (dense enough to cast an unbroken shadow), every 0.25 m up, two layers 0.1 m apart."""
    start, end = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    length = float(np.hypot(*(end - start)))
    along = (end - start) / length
    across = np.array([-along[1], along[0]]) * 0.1
    steps = np.linspace(0.0, 1.0, int(length / 0.04) + 1)[:, None]
    line = start + steps * (end - start)
    faces = np.vstack([line, line + across])
    return np.vstack(
        [np.column_stack([faces, np.full(len(faces), z)]) for z in np.arange(0.0, height, 0.25)]
    )


@dataclass(frozen=True)
class SyntheticWorld:
    """Flat ground and obstacle points (N, 3), world frame; `reach` m of LiDAR range."""

    obstacles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    reach: float = 12.0

    def sweep(self, pose: Pose2D, stamp: float) -> PointCloud:
        """The sweep stamped `stamp` from the true `pose` (sensor frame, as the OS1 reports)."""
        cos, sin = math.cos(pose.yaw), math.sin(pose.yaw)
        sensor = np.array(
            [
                pose.x + cos * LIDAR_MOUNT[0] - sin * LIDAR_MOUNT[1],
                pose.y + sin * LIDAR_MOUNT[0] + cos * LIDAR_MOUNT[1],
                LIDAR_MOUNT[2],
            ]
        )
        rings = []
        for radius in np.arange(LIDAR_MOUNT[2] / LOWEST_BEAM + 0.01, self.reach, 0.3):
            angle = np.linspace(0, 2 * math.pi, int(2 * math.pi * radius / 0.1), endpoint=False)
            rings.append(np.column_stack([radius * np.cos(angle), radius * np.sin(angle)]))
        ground = np.column_stack([sensor[:2] + np.vstack(rings), np.zeros(sum(map(len, rings)))])
        points = np.vstack([ground, self.obstacles])
        traversable = np.arange(len(points)) < len(ground)
        offset = points - sensor
        distance = np.hypot(offset[:, 0], offset[:, 1])
        # Within the OS1's +-22.5 deg: nothing below its lowest beam or above its highest.
        seen = (distance <= self.reach) & (np.abs(offset[:, 2]) <= distance * LOWEST_BEAM + 1e-9)
        # Shadows: nothing farther than the nearest return lower than the sensor, per bin.
        bins = ((np.arctan2(offset[:, 1], offset[:, 0]) + math.pi) // SHADOW_BIN).astype(int)
        nearest = np.full(int(2 * math.pi / SHADOW_BIN) + 2, np.inf)
        casters = seen & ~traversable & (offset[:, 2] < 0.0)
        np.minimum.at(nearest, bins[casters], distance[casters])
        seen &= distance <= nearest[bins] + 0.25
        offset, traversable = offset[seen], traversable[seen]
        rows = np.zeros(len(offset), dtype=POINT_DTYPE)
        rows["x"] = cos * offset[:, 0] + sin * offset[:, 1]  # world -> sensor: R(yaw)^T
        rows["y"] = -sin * offset[:, 0] + cos * offset[:, 1]
        rows["z"] = offset[:, 2]
        rows["range"] = np.linalg.norm(offset, axis=1)
        rows["traversable"] = traversable
        rotation = np.array([[cos, -sin, 0.0], [sin, cos, 0.0], [0.0, 0.0, 1.0]])
        return PointCloud(stamp, rows, sensor, rotation, 128, 1024, PERIOD)


class LabelClassifier:
    """A ground-truth classifier: each point's `traversable` field."""

    def classify(self, cloud: PointCloud) -> SimpleNamespace:
        mask = np.asarray(cloud.points["traversable"], dtype=bool)
        return SimpleNamespace(
            valid=np.ones(len(mask), dtype=bool), traversable_mask=mask, time_s=0.0
        )


# --- driving a policy ---------------------------------------------------------------------
@dataclass
class Drive:
    """What happened, tick by tick."""

    times: list[float] = field(default_factory=list)
    poses: list[Pose2D] = field(default_factory=list)
    twists: list[Twist] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    sweeps: list[PointCloud] = field(default_factory=list)  # those delivered
    done: bool = False

    def of(self, kind: str) -> list[Event]:
        return [event for event in self.events if event.kind == kind]

    def track(self) -> np.ndarray:
        return np.array([[pose.x, pose.y] for pose in self.poses])


def drive(
    policy: Policy,
    world: SyntheticWorld,
    start: Pose2D,
    duration: float,
    gnss_lost: Callable[[float], bool] = lambda t: False,
    lidar: bool = True,
    error: Callable[[float], tuple[float, float, float]] = lambda t: (0.0, 0.0, 0.0),
) -> Drive:
    """Run the policy as the runner does: act, then one period of unicycle motion, then the
    sweep stamped at the new time if the policy wants it (and `lidar`); a fix every tick
    unless lost, off by error(t) = (east, north, stated position_std) m."""
    record, pose, latest = Drive(), start, {}
    estimate, fresh = Estimate(), frozenset()
    for tick in range(int(round(duration / PERIOD))):
        t = tick * PERIOD
        if not gnss_lost(t):
            east, north, std = error(t)
            estimate = Estimate(pose.x + east, pose.y + north, pose.yaw, t, position_std=std)
        action = policy.act(Observation(t, estimate, dict(latest), fresh))
        record.times.append(t)
        record.poses.append(pose)
        record.twists.append(action.twist)
        record.events.extend(action.events)
        if action.done:
            record.done = True
            break
        v, w = action.twist.v, action.twist.w
        pose = Pose2D(
            pose.x + v * math.cos(pose.yaw) * PERIOD,
            pose.y + v * math.sin(pose.yaw) * PERIOD,
            pose.yaw + w * PERIOD,
        )
        fresh = frozenset()
        if lidar and policy.wants("lidar", (tick + 1) * PERIOD):
            latest["lidar"] = world.sweep(pose, (tick + 1) * PERIOD)
            record.sweeps.append(latest["lidar"])
            fresh = frozenset({"lidar"})
    return record


def context(
    waypoints: list[tuple[float, float]],
    start: Pose2D | None = None,
    navigator: dict | None = None,
    **mission,
) -> PolicyContext:
    """A 40 m x 40 m scenario with this route (mission settings in `mission`), from `start`
    (the origin facing east by default)."""
    start = start or Pose2D(0.0, 0.0, 0.0)
    from husky_sim.scenario import scenario_from_mapping  # imports the simulator's configs

    mapping = {
        "name": "synthetic",
        "world": {"size": [40, 40]},
        "start": {"x": start.x, "y": start.y, "yaw": start.yaw},
        "mission": {"route": {"waypoints_xy": [list(point) for point in waypoints]}, **mission},
    }
    if navigator is not None:
        mapping["navigator"] = {"classifier": "ground_truth", **navigator}
    scenario = scenario_from_mapping(mapping, base_dir=Path.cwd())
    reference = scenario.world.reference
    return PolicyContext(
        scenario,
        RobotGeometry(lidar=LIDAR_MOUNT, gnss_antenna=(0.0, 0.0, 0.8), imu=(0.0, 0.0, 0.25)),
        LocalFrame(reference.latitude, reference.longitude),
        PERIOD,
    )


def navigator(ctx: PolicyContext) -> NavigatorPolicy:
    policy = NavigatorPolicy(LabelClassifier())
    policy.reset(ctx)
    return policy


def min_distance(track: np.ndarray, points: np.ndarray) -> float:
    """Smallest 2-D distance (m) from the track's positions to the points."""
    return float(np.min(np.hypot(*(track[:, None, :] - points[None, :, :2]).transpose(2, 0, 1))))


# --- the navigator ------------------------------------------------------------------------
def test_a_free_goal_is_reached_and_the_mission_ends():
    policy = navigator(context([(8.0, 0.0)], navigator={}))
    run = drive(policy, SyntheticWorld(), Pose2D(0.0, 0.0, 0.0), 60.0)
    assert run.done and policy.state == State.DONE
    assert math.hypot(run.poses[-1].x - 8.0, run.poses[-1].y) < 0.5  # mission.precision
    outcome = policy.outcome()
    assert outcome["waypoints_total"] == 1 and outcome["waypoints_reached"] == 1
    assert outcome["waypoints_skipped"] == 0 and outcome["cases"]["reached"] >= 1
    assert outcome["plans"] == len(run.of("plan")) and outcome["lidar_sweeps"] == len(run.sweeps)
    # The route at the first tick; each plan whole in its event, kept without its clouds.
    assert run.events[0].kind == "route" and run.events[0].t == 0.0
    np.testing.assert_allclose(run.events[0].data.waypoints, [[8.0, 0.0]])
    record = run.of("plan")[0].data
    assert isinstance(record, PlanRecord) and record.case == "reached"
    assert record.traversable is not None and record.result is not None
    assert policy.plans[0].traversable is None and policy.plans[0].result is None
    states = [event.text for event in run.of("state")]
    # It starts in wait_sensors (no event: not a change) until the first sweep.
    assert states[0] == "navigator: pause planned to waypoint 1 (reached)"
    assert states[1] == "navigator: follow"
    assert states[-1] == "navigator: done"
    # stop_and_plan: still for planning_time_s (1 s) after the plan, then on its way.
    planned = run.times.index(record.t)
    assert all(twist == Twist(0.0, 0.0) for twist in run.twists[planned : planned + 10])
    assert run.twists[planned + 10].v > 0
    # lidar_on_demand: sweeps only when a plan or a guard's check waits for one (every
    # guard_period_s, 2 s, while following), not 10 per second.
    assert 0 < outcome["path_checks"] and outcome["paths_blocked"] == 0
    assert len(run.sweeps) <= 2 * (outcome["plans"] + outcome["path_checks"]) + 1


def test_a_goal_behind_a_wall_is_approached_by_the_nearest_node_and_planned_again():
    barrier = wall((4.0, -3.0), (4.0, 3.0))
    policy = navigator(context([(9.0, 0.0)], navigator={}))
    run = drive(policy, SyntheticWorld(barrier), Pose2D(0.0, 0.0, 0.0), 150.0)
    plans = [event.data for event in run.of("plan")]
    first = plans[0]
    assert first.case == "not_reached"  # the ground behind the wall was never seen
    nearest = first.result.path[-1]  # the tree's node nearest the goal, the path's aim
    assert math.hypot(nearest[0] - 9.0, nearest[1]) < 9.0 - 2.0
    assert len(first.path) >= 2  # followed toward it
    assert any(plan.case == "reached" for plan in plans[1:])  # planned again, then reached
    assert run.done and policy.outcome()["waypoints_reached"] == 1 and not policy.skips
    assert min_distance(run.track(), barrier) > 0.8  # around the wall, never through it


def test_a_goal_inside_an_obstacle_is_skipped():
    box = block((7.0, -1.0, 0.0), (9.0, 1.0, 1.0), step=0.1)
    policy = navigator(context([(8.0, 0.0), (0.0, 6.0)], navigator={}))
    # The second look is from a side the goal could be seen from (the south, whose face the
    # first look did not see): the verdict at 90 s, the second waypoint at 167 s.
    run = drive(policy, SyntheticWorld(box), Pose2D(0.0, 0.0, 0.0), 200.0)
    skips = run.of("skip")
    assert len(skips) == 1 and skips[0].data["why"] == "goal inside an obstacle"
    assert skips[0].data["waypoint"] == 1 and skips[0].text == "waypoint 1: goal inside an obstacle"
    # From 8 m the robot first drives to the clear point nearest the goal (goal_check), and
    # judges the goal inside the box only from within goal_check_distance_m (4 m).
    plans = [event.data for event in run.of("plan") if event.data.waypoint == 0]
    assert plans[0].case == "not_reached" and plans[-1].case == "unreachable"
    judged_from = math.hypot(plans[-1].start[0] - 8.0, plans[-1].start[1])
    assert judged_from <= 4.0
    assert skips[0].t == pytest.approx(plans[-1].t)
    assert any(
        event.text == "navigator: plan skipped waypoint 1: goal inside an obstacle"
        for event in run.of("state")
    )
    outcome = policy.outcome()
    assert run.done and outcome["waypoints_skipped"] == 1 and outcome["waypoints_reached"] == 1
    assert outcome["skips"] == [skips[0].data]
    assert math.hypot(run.poses[-1].x, run.poses[-1].y - 6.0) < 0.5


def test_without_a_recent_fix_the_robot_stops_and_resumes_when_fixes_return():
    policy = navigator(context([(10.0, 0.0)], navigator={}))
    run = drive(policy, SyntheticWorld(), Pose2D(0.0, 0.0, 0.0), 80.0, lambda t: 4.0 <= t < 7.0)
    times, speeds = np.array(run.times), np.array([twist.v for twist in run.twists])
    assert speeds[(times > 3.0) & (times < 4.0)].min() > 0  # driving before the outage
    stale = (times > 4.0 - PERIOD + 0.5 + 1e-6) & (times < 7.0)  # last fix older than 0.5 s
    assert np.all(speeds[stale] == 0) and all(
        run.twists[i] == Twist(0.0, 0.0) for i in np.flatnonzero(stale)
    )
    waits = [event for event in run.of("state") if event.text.startswith("navigator: wait")]
    assert any(4.4 < event.t < 4.6 for event in waits)
    assert speeds[(times >= 7.0) & (times < 8.0)].min() > 0  # on its way again
    assert run.done and policy.outcome()["waypoints_reached"] == 1


def test_a_waypoint_the_robot_gets_no_closer_to_is_skipped_after_the_stall_timeout():
    corners = [(3.0, -3.5), (10.0, -3.5), (10.0, 3.5), (3.0, 3.5), (3.0, -3.5)]
    walls = np.vstack([wall(a, b) for a, b in zip(corners[:-1], corners[1:], strict=True)])
    settings = {"mode": "continuous", "stall_timeout_s": 15.0, "max_attempts": 100}
    policy = navigator(context([(6.5, 0.0), (-4.0, 4.0)], navigator=settings))
    run = drive(policy, SyntheticWorld(walls), Pose2D(0.0, 0.0, 0.0), 150.0)
    skips = run.of("skip")
    assert len(skips) == 1 and skips[0].data["waypoint"] == 1
    why = skips[0].data["why"]
    assert why.startswith("not 1 m closer in ") and why.endswith(" s")
    assert 15.0 < float(why.split(" in ")[1][:-2]) < 15.0 + 3.0  # the first plan after 15 s
    assert run.done and policy.outcome()["waypoints_reached"] == 1
    assert min_distance(run.track(), walls) > 0.8


@pytest.mark.parametrize("max_height", [1.2, 0.0])
def test_a_crown_over_the_path_does_not_block_it(max_height):
    """A crown 1.8-2.4 m up (no trunk) over the straight way: the navigator passes under it;
    with max_obstacle_height_m 0 (the thesis), its footprint blocks and the path detours."""
    angle, radius = np.meshgrid(np.linspace(0, 2 * math.pi, 60), np.linspace(0.2, 1.5, 8))
    crown = np.column_stack(
        [4 + (radius * np.cos(angle)).ravel(), (radius * np.sin(angle)).ravel(), np.full(480, 1.8)]
    )
    crown = np.vstack([crown, crown + [0.0, 0.0, 0.6]])
    policy = navigator(context([(8.0, 0.0)], navigator={"max_obstacle_height_m": max_height}))
    run = drive(policy, SyntheticWorld(crown), Pose2D(0.0, 0.0, 0.0), 80.0)
    first = run.of("plan")[0].data
    assert run.done and first.case == "reached"
    if max_height > 0:
        assert len(first.obstacles) == 0  # every crown point is overhead
        assert np.abs(first.path[:, 1]).max() < 0.2 and np.abs(run.track()[:, 1]).max() < 0.2
    else:
        assert len(first.obstacles) > 0
        assert min_distance(run.track(), crown) > 0.8  # around the crown's footprint


@pytest.mark.parametrize("memory_s", [30.0, 0.0])
def test_an_obstacle_lost_in_the_blind_zone_still_blocks(memory_s):
    """A 0.1 m rock at x = 3: seen from the start, lost under the lowest beam once the robot
    stops 1.2 m before it, where it plans the next leg. Remembered, it is driven round;
    forgotten (blind_memory_s 0, the thesis), the blind-zone rings cover it and the path
    runs straight over it."""
    rock = block((2.9, -0.1, 0.0), (3.1, 0.1, 0.1))
    # Both reach radii 0.1 m: the robot stops where the rock is under the lowest beam.
    settings = {"blind_memory_s": memory_s, "path_precision_m": 0.1}
    ctx = context([(1.8, 0.0), (6.0, 0.0)], navigator=settings, precision=0.1)
    policy = navigator(ctx)
    run = drive(policy, SyntheticWorld(rock), Pose2D(0.0, 0.0, 0.0), 80.0)
    plans = [event.data for event in run.of("plan")]
    first, second = plans[0], next(plan for plan in plans if plan.waypoint == 1)
    assert first.waypoint == 0 and len(first.obstacles) == len(rock)  # seen from the start
    sweep = next(cloud for cloud in run.sweeps if cloud.stamp == second.t)
    assert sweep.points["traversable"].all()  # the rock is not in the sweep planned on
    assert 1.0 < 2.9 - second.start[0] < 1.3 and run.done
    if memory_s > 0:
        # recalled (from each sweep that saw it: the guard's too), over all its xy squares
        # (the memory keeps a point per 2.5 cm square: the map keeps one per 5 cm voxel)
        recalled = np.unique(np.round(second.obstacles[:, :2], 3), axis=0)
        assert len(recalled) == len(np.unique(np.round(rock[:, :2], 3), axis=0))
        assert min_distance(run.track(), rock) > 0.8
    else:
        assert len(second.obstacles) == 0
        assert min_distance(run.track(), rock) < 0.2  # over the rock


def test_a_policy_reset_runs_again_from_scratch():
    ctx = context([(5.0, 0.0)], navigator={})
    policy = navigator(ctx)
    first = drive(policy, SyntheticWorld(), Pose2D(0.0, 0.0, 0.0), 40.0)
    policy.reset(ctx)
    again = drive(policy, SyntheticWorld(), Pose2D(0.0, 0.0, 0.0), 40.0)
    assert again.twists == first.twists  # the same RNG streams, the same commands
    assert [event.text for event in again.events] == [event.text for event in first.events]


def test_the_navigator_imports_and_runs_without_mujoco():
    """Importing the navigator and running it on synthetic data leaves MuJoCo and the
    simulator out (the scenario here is a stand-in: husky_sim.scenario imports the sim)."""
    script = f"""
import sys
from types import SimpleNamespace
sys.path.insert(0, {str(Path(__file__).parent)!r})
from husky_sim.control.controllers import ControllerConfig
from husky_sim.control.heading import HeadingConfig
from husky_sim.geo import LocalFrame
from husky_sim.navigation.mission_config import MissionConfig, NavigatorConfig
from husky_sim.planning.routes import RouteConfig
from husky_sim.policy import PolicyContext, RobotGeometry
from husky_sim.sensors.gnss_config import GnssConfig
from husky_sim.sensors.lidar_config import LidarConfig
from husky_sim.types import Pose2D
import test_navigator_policy as synthetic

class World:
    half_extent = (20.0, 20.0)
    def contains(self, x, y, margin=0.0):
        return abs(x) <= 20.0 - margin and abs(y) <= 20.0 - margin

scenario = SimpleNamespace(
    seed=0, start=Pose2D(0.0, 0.0, 0.0), world=World(), base_dir="",
    mission=MissionConfig(route=RouteConfig(waypoints_xy=((6.0, 0.0),))),
    navigator=NavigatorConfig(classifier="ground_truth"), controller=ControllerConfig(),
    heading=HeadingConfig(), sensors=SimpleNamespace(gnss=GnssConfig(), lidar=LidarConfig()),
)
geometry = RobotGeometry((0.0, 0.0, 0.7), (0.0, 0.0, 0.8), (0.0, 0.0, 0.25))
policy = synthetic.NavigatorPolicy(synthetic.LabelClassifier())
policy.reset(PolicyContext(scenario, geometry, LocalFrame(45.0, 10.0), 0.1))
run = synthetic.drive(policy, synthetic.SyntheticWorld(), Pose2D(0.0, 0.0, 0.0), 40.0)
assert run.done and policy.outcome()["waypoints_reached"] == 1, policy.outcome()
loaded = sorted(name for name in sys.modules if name == "mujoco" or name.startswith(
    ("mujoco.", "husky_sim.sim", "husky_sim.sensors.lidar", "dm_control")))
print("loaded:", loaded)
"""
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().endswith(
        "loaded: ['husky_sim.sensors.lidar_config', 'husky_sim.sensors.lidar_models']"
    )


# --- the waypoint policy ------------------------------------------------------------------
def test_the_waypoint_policy_reaches_every_waypoint_of_a_straight_route():
    ctx = context([(2.0, 0.0), (4.0, 0.0), (6.0, 0.0)], precision=0.2)
    policy = WaypointPolicy()
    policy.reset(ctx)
    run = drive(policy, SyntheticWorld(), Pose2D(0.0, 0.0, 0.0), 60.0, lidar=False)
    assert run.done and run.events[0].kind == "route"
    assert math.hypot(run.poses[-1].x - 6.0, run.poses[-1].y) < 0.2
    assert policy.score(3.0, 0.0) == {"xte": 0.0, "target_index": 2}  # on the line, 3rd leg
    assert policy.score(3.0, -0.25)["xte"] == pytest.approx(0.25)
    outcome = policy.outcome()
    assert outcome["waypoints_total"] == 3 and outcome["waypoints_reached"] == 3
    assert outcome["xte_max_m"] == pytest.approx(0.25)  # the scores taken so far


def test_the_waypoint_policy_scores_its_own_drive_near_zero():
    policy = WaypointPolicy()
    policy.reset(context([(3.0, 0.0), (6.0, 0.0)], precision=0.2))
    record, pose = [], Pose2D(0.0, 0.0, 0.0)
    for tick in range(300):
        t = tick * PERIOD
        action = policy.act(Observation(t, Estimate(pose.x, pose.y, pose.yaw, fix_time=t)))
        record.append(policy.score(pose.x, pose.y))
        if action.done:
            break
        pose = Pose2D(pose.x + action.twist.v * PERIOD, pose.y, pose.yaw)
    assert action.done and max(row["xte"] for row in record) < 1e-12
    assert [row["target_index"] for row in record[:1]] == [0] and record[-1]["target_index"] == 1
    outcome = policy.outcome()
    assert outcome["xte_mean_m"] < 1e-12 and outcome["xte_max_m"] < 1e-12


def test_the_waypoint_policy_waits_for_a_fix_and_can_plan_its_route_from_it():
    from husky_sim.planning.routes import Route

    asked = []

    def route_from_fix(x: float, y: float) -> Route:
        asked.append((x, y))
        return Route(np.array([[x + 2.0, y]]), np.zeros(1), np.zeros(1))

    policy = WaypointPolicy(route_from_fix)
    policy.reset(context([(9.0, 9.0)]))
    assert policy.route is None and policy.score(0.0, 0.0) == {"xte": math.nan, "target_index": -1}
    waiting = policy.act(Observation(0.0, Estimate()))  # no fix yet
    assert waiting.twist == Twist(0.0, 0.0) and not waiting.events and not waiting.done
    action = policy.act(Observation(0.1, Estimate(1.0, 1.0, 0.0, fix_time=0.1)))
    assert asked == [(1.0, 1.0)] and action.twist.v > 0
    assert [event.kind for event in action.events] == ["route"] and action.events[0].t == 0.1
    stale = policy.act(Observation(0.7, Estimate(1.0, 1.0, 0.0, fix_time=0.1)))
    assert stale.twist == Twist(0.0, 0.0)  # the fix is 0.6 s old: fix_timeout_s 0.5
    assert policy.outcome()["waypoints_total"] == 1


def test_a_waypoint_outside_the_world_is_an_input_error():
    from husky_sim.errors import InputError

    with pytest.raises(InputError, match=r"mission.route: waypoint 1 at \(25.00, 0.00\) m"):
        WaypointPolicy().reset(context([(5.0, 0.0), (25.0, 0.0)]))


class NearSightedClassifier(LabelClassifier):
    """Takes obstacle points farther than `sight` m for ground: a CNN that misses a low rock
    on rough ground from afar and sees it up close."""

    def __init__(self, sight: float) -> None:
        self.sight = sight
        self.reaches: list[float] = []  # per call: the farthest point classified (m, xy)

    def classify(self, cloud: PointCloud) -> SimpleNamespace:
        self.reaches.append(float(np.hypot(cloud.points["x"], cloud.points["y"]).max()))
        labels = super().classify(cloud)
        far = np.asarray(cloud.points["range"]) > self.sight
        labels.traversable_mask = labels.traversable_mask | far
        return labels


@pytest.mark.parametrize("guard_period_s", [2.0, 0.0])
def test_stop_and_plan_guards_its_path_with_fresh_sweeps(guard_period_s: float) -> None:
    """A 0.2 m block on the way, taken for ground from farther than 3 m: planned from 5 m,
    the path runs through it. The guard's check every 2 s finds the path blocked once the
    block is near, and the robot stops and plans round it; driven blind (guard 0, the
    thesis' stop and plan), the robot runs into it."""
    low_block = block((5.0, -0.4, 0.0), (5.6, 0.4, 0.2))
    settings = {"mode": "stop_and_plan", "guard_period_s": guard_period_s}
    policy = NavigatorPolicy(NearSightedClassifier(3.0))
    policy.reset(context([(10.0, 0.0)], navigator=settings))
    run = drive(policy, SyntheticWorld(low_block), Pose2D(0.0, 0.0, 0.0), 90.0)
    outcome = policy.outcome()
    if guard_period_s:
        assert run.done and outcome["waypoints_reached"] == 1
        # A check classifies only the sweep within block_horizon_m + robot_radius +
        # guard_context_m (3 + 1 + 3 m) of the robot; a plan, all of it (12 m here).
        reaches = policy.classifier.reaches
        assert len(reaches) == outcome["plans"] + outcome["path_checks"]
        assert sum(reach <= 7.0 + 1e-6 for reach in reaches) == outcome["path_checks"]
        assert outcome["paths_blocked"] >= 1 and outcome["path_checks"] > outcome["paths_blocked"]
        assert min_distance(run.track(), low_block) > 0.5  # round it, clear of the Husky's side
        assert any("path ahead blocked" in event.text for event in run.of("note"))
    else:
        assert outcome["path_checks"] == 0
        assert min_distance(run.track(), low_block) < 0.3  # through it: the Husky is 0.67 m wide


@pytest.mark.parametrize("wait_s", [60.0, 0.0])
def test_a_goal_the_position_error_puts_by_a_wall_is_waited_for_not_skipped(wait_s):
    """A free goal 0.6 m before a block's face, under an RTK-float estimate 0.4 m off toward
    the goal for the first 33 s (stated +-0.3 m): on the map the face lies 0.2 m from the goal
    and no way to it is safe. Before a skip (at 29 s) the robot holds still for a better fix,
    then reaches the goal once the estimate is good (+-1 cm); without the wait it skips it."""
    face = block((6.6, -2.0, 0.0), (7.6, 2.0, 1.0), step=0.1)
    settings = {"fix_wait_s": wait_s}
    policy = navigator(context([(6.0, 0.0)], navigator=settings))
    float_error = lambda t: (-0.4, 0.0, 0.3) if t < 33.0 else (0.0, 0.0, 0.01)  # noqa: E731
    run = drive(policy, SyntheticWorld(face), Pose2D(0.0, 0.0, 0.0), 150.0, error=float_error)
    outcome = policy.outcome()
    if wait_s > 0:
        assert run.done and outcome["waypoints_reached"] == 1 and not outcome["skips"]
        assert len(outcome["fix_waits"]) == 1 and outcome["fix_waits"][0]["t"] < 33.0
        assert min_distance(run.track(), face) > 0.5  # the robot's half length: no contact
    else:
        assert outcome["waypoints_skipped"] == 1 and not outcome["fix_waits"]


@pytest.mark.parametrize("gap_m", [0.1, 0.0])
def test_obstacles_remembered_under_a_float_fix_are_not_recalled_once_it_is_fixed(gap_m):
    """The same goal, under the float error for the first 24 s only: the block's face seen
    then lies 0.4 m off, toward the goal. Once the fix is back, the robot stands close and its
    own sweep no longer sees the face's foot (the blind zone): recalled, the float sweeps'
    copies put the goal inside the block, and it was skipped (fresh course 3019). Recalled
    only from sweeps placed about as surely (blind_memory_std_gap_m), it is reached."""
    face = block((6.6, -2.0, 0.0), (7.6, 2.0, 1.0), step=0.1)
    policy = navigator(context([(6.0, 0.0)], navigator={"blind_memory_std_gap_m": gap_m}))
    float_error = lambda t: (-0.4, 0.0, 0.3) if t < 24.0 else (0.0, 0.0, 0.01)  # noqa: E731
    run = drive(policy, SyntheticWorld(face), Pose2D(0.0, 0.0, 0.0), 150.0, error=float_error)
    outcome = policy.outcome()
    if gap_m > 0:
        assert run.done and outcome["waypoints_reached"] == 1 and not outcome["skips"]
        assert min_distance(run.track(), face) > 0.5
    else:
        assert [skip["why"] for skip in outcome["skips"]] == ["goal inside an obstacle"]


def test_the_wait_for_a_fix_never_outlasts_the_missions_stuck_window():
    """The same goal under a float error that never settles: the robot holds still once, for
    half the mission's stuck_time_s (10 s), not its fix_wait_s of 60 s (the runner fails a
    robot that stands still for stuck_time_s), plans again, then skips the goal."""
    face = block((6.6, -2.0, 0.0), (7.6, 2.0, 1.0), step=0.1)
    ctx = context([(6.0, 0.0)], navigator={"fix_wait_s": 60.0})
    policy = navigator(ctx)
    float_error = lambda t: (-0.4, 0.0, 0.3)  # noqa: E731
    run = drive(policy, SyntheticWorld(face), Pose2D(0.0, 0.0, 0.0), 150.0, error=float_error)
    outcome = policy.outcome()
    assert len(outcome["fix_waits"]) == 1 and outcome["waypoints_skipped"] == 1
    waited_at = outcome["fix_waits"][0]["t"]
    resumed = min(event.t for event in run.of("plan") if event.t > waited_at + 0.05)
    assert resumed - waited_at == pytest.approx(0.5 * ctx.scenario.mission.stuck_time_s, abs=0.3)


class StalledNavigator(NavigatorPolicy):
    """A navigator whose stall clock never restarts: to it the robot never comes 1 m closer
    to its waypoint, as on a long detour away from it (continuous mode commits to its paths
    after commit_after_s)."""

    def _visit(self, pose: Pose2D):
        progress = super()._visit(pose)
        progress.stall_since = 0.0
        return progress


def test_a_committed_path_is_still_checked_and_planned_again_when_blocked() -> None:
    """The 0.2 m block taken for ground from farther than 3 m, in continuous mode committed to
    its paths (stalled for longer than commit_after_s, 5 s): the clear path is followed
    unrevised, but each revision still checks it on the fresh sweep, finds it blocked once the
    block is near and plans round it, as stop and plan's guard does. Driven unchecked, a path
    planned across a wall's unseen shadow reached the wall (fresh course 2038, continuous)."""
    low_block = block((5.0, -0.4, 0.0), (5.6, 0.4, 0.2))
    settings = {"mode": "continuous", "commit_after_s": 5.0}
    policy = StalledNavigator(NearSightedClassifier(3.0))
    policy.reset(context([(10.0, 0.0)], navigator=settings))
    run = drive(policy, SyntheticWorld(low_block), Pose2D(0.0, 0.0, 0.0), 90.0)
    outcome = policy.outcome()
    assert run.done and outcome["waypoints_reached"] == 1 and not policy.skips
    assert outcome["paths_blocked"] >= 1 and outcome["path_checks"] > outcome["paths_blocked"]
    assert min_distance(run.track(), low_block) > 0.5  # round it, clear of the Husky's side


def test_a_look_that_saw_the_goals_ground_counts_toward_no_inside_verdict() -> None:
    """A free goal 0.7 m behind the far face of a wall that covers it from the north-west
    only. Looked at from the south-west, past the wall's end, its ground is seen (a clear seen
    point within the precision: a substitute); from the north-west, 84 deg round, it lies in
    the wall's shadow. Two looks 60 deg apart with no ground are a verdict, but the first look
    saw ground: it is not remembered as a view, so the second is only a first unseen look,
    and the robot goes to look from another side (fresh course 2044, stop and plan: a goal
    0.76 m behind a wall had been skipped as inside)."""
    goal = (5.0, 0.0)
    world = SyntheticWorld(wall((4.2, -0.5), (4.2, 2.0)))
    policy = navigator(context([goal], navigator={"mode": "stop_and_plan"}))
    kinds = []
    for t, pose in [(0.1, Pose2D(2.5, -2.5, 0.8)), (0.2, Pose2D(2.5, 2.0, -0.7))]:
        policy._now = t
        perception = policy.perception.perceive(world.sweep(pose, t), pose)
        kinds.append(policy._run_planner(pose, goal, 0, perception).goal_kind)
    assert kinds == ["substitute", "approach"]
    assert policy._progress.viewed_from == [(2.5, 2.0)]  # only the look that saw no ground
