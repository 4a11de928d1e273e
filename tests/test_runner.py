"""The runner: one loop for every policy; stop conditions; the recorder changes nothing."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

import husky_sim
from husky_sim.control.heading import HeadingConfig
from husky_sim.navigation.estimator import PoseEstimator
from husky_sim.observers import BaseObserver, PlanKeeper
from husky_sim.policy import HUSKY_FOOTPRINT, Action, BasePolicy, Event, Observation
from husky_sim.runner import light_event, robot_geometry, site_in_base
from husky_sim.sensors.sensors_config import SensorsConfig
from husky_sim.sim.simulation import Simulation
from husky_sim.sim.world import build_world
from husky_sim.sim.world_config import WorldConfig
from husky_sim.types import Twist

NO_LIDAR = {"lidar": {"enabled": False}}


def test_robot_geometry_is_read_from_the_configured_sites():
    model, _ = build_world(WorldConfig(size=(10.0, 10.0))).compile()
    geometry = robot_geometry(model, SensorsConfig())
    assert geometry.lidar == pytest.approx((0.2, 0.0, 0.70))
    assert geometry.gnss_antenna == pytest.approx((0.0, 0.0, 0.80))
    assert geometry.imu == pytest.approx((0.0, 0.0, 0.25))
    assert all(math.isnan(value) for value in site_in_base(model, "no_such_site"))
    # The footprint: the Husky's default without a simulation, its colliding geoms' with one.
    assert geometry.footprint == HUSKY_FOOTPRINT
    sim = Simulation(build_world(WorldConfig(size=(10.0, 10.0))))
    read = robot_geometry(sim.model, SensorsConfig(), sim).footprint
    assert read == pytest.approx(HUSKY_FOOTPRINT, abs=0.002)  # 0.99 x 0.664 m


def _fix(stamp: float, x: float, y: float, status: int = 4) -> SimpleNamespace:
    return SimpleNamespace(
        stamp=stamp, x=x, y=y, status=status, position_covariance=np.eye(3) * 1e-4
    )


def test_the_estimator_moves_the_fix_from_the_antenna_to_the_body():
    estimator = PoseEstimator(HeadingConfig(source="gnss"), lever_arm=(0.5, 0.0))
    assert math.isnan(estimator.estimate.x) and not estimator.estimate.valid(0.0, 1.0)
    estimator.on_measurement("gnss", _fix(0.0, 1.0, 0.0))
    estimator.on_measurement("gnss", _fix(0.1, 1.0, 1.0))  # moved north: heading pi/2
    estimate = estimator.estimate
    assert estimate.yaw == pytest.approx(math.pi / 2)
    assert (estimate.x, estimate.y) == pytest.approx((1.0, 0.5))  # antenna 0.5 m ahead
    assert estimate.fix_time == 0.1 and estimate.valid(0.5, timeout_s=0.5)
    estimator.on_measurement("gnss", _fix(0.2, math.nan, math.nan, status=0))  # NO_FIX
    assert estimator.estimate == estimate


class Recorder(BaseObserver):
    """Counts what an observer sees, and asks for every LiDAR sweep."""

    def __init__(self, wants_lidar: bool) -> None:
        self.wants_lidar = wants_lidar
        self.seen: dict[str, int] = {}
        self.ticks = 0

    def on_measurement(self, name, measurement) -> None:
        self.seen[name] = self.seen.get(name, 0) + 1

    def on_tick(self, t, tick, truth, command, columns) -> None:
        self.ticks += 1

    def wants(self, sensor: str, t: float) -> bool:
        return self.wants_lidar and sensor == "lidar"


class Blind(BasePolicy):
    """Stands still, wants no LiDAR sweep, and notes what reached it."""

    def __init__(self) -> None:
        self.lidar_seen = 0
        self.gnss_seen = 0

    def act(self, observation: Observation) -> Action:
        self.lidar_seen += "lidar" in observation.fresh
        self.gnss_seen += "gnss" in observation.fresh
        return Action(Twist(0.0, 0.0))

    def wants(self, sensor: str, t: float) -> bool:
        return sensor != "lidar"


def test_a_sweep_only_an_observer_wanted_never_reaches_the_policy():
    scenario = {
        "duration": 1.0,
        "world": {"size": [20, 20]},
        "sensors": {"lidar": {"columns": 512}},
    }
    policy, observer = Blind(), Recorder(wants_lidar=True)
    result = husky_sim.run(scenario, policy=policy, observers=[observer])
    assert observer.seen["lidar"] == 10 and observer.seen["gnss"] == 10
    assert policy.lidar_seen == 0 and result.metrics.lidar_sweeps == 0
    assert policy.gnss_seen == 9  # the fix stamped 1.0 s arrives after its last tick
    assert observer.ticks == len(result.trajectory) == 11


def test_a_collision_ends_the_run_and_its_last_state_is_logged():
    scenario = {
        "duration": 10.0,
        "world": {"size": [20, 20], "obstacles": [{"type": "wall", "pos": [2.5, 0], "yaw": 90}]},
        "sensors": NO_LIDAR,
        "commands": [[0.0, 0.8, 0.0]],
    }
    result = husky_sim.run(scenario)
    assert not result.success and result.reason.startswith("collision with wall")
    assert result.metrics.collision_classes == ("wall",)
    assert 1.0 < result.metrics.sim_time_s < 5.0
    assert result.trajectory["t"][-1] == pytest.approx(result.metrics.sim_time_s)


class Idle(BasePolicy):
    def act(self, observation: Observation) -> Action:
        return Action(Twist(0.0, 0.0), events=(Event(observation.t, "note", "idle"),))


def test_a_mission_that_does_not_move_is_stuck():
    scenario = {
        "duration": 30.0,
        "world": {"size": [20, 20]},
        "sensors": NO_LIDAR,
        "mission": {"route": {"waypoints_xy": [[5, 0]]}, "stuck_time_s": 2.0},
    }
    result = husky_sim.run(scenario, policy=Idle())
    assert result.reason == "stuck: moved less than 0.3 m in 2 s" and not result.success
    assert result.metrics.sim_time_s == pytest.approx(2.1)  # 21 positions after the start
    assert [event.text for event in result.events[:2]] == ["idle", "idle"]


class Outcome(BasePolicy):
    def __init__(self, outcome: dict) -> None:
        self._outcome = outcome

    def act(self, observation: Observation) -> Action:
        return Action(Twist(0.0, 0.0), done=observation.t >= 0.25)

    def outcome(self) -> dict:
        return self._outcome


def test_the_policy_ends_the_run_and_reports_its_outcome():
    scenario = {"duration": 5.0, "world": {"size": [20, 20]}, "sensors": NO_LIDAR}
    result = husky_sim.run(scenario, policy=Outcome({"waypoints_total": 3}))
    assert result.success and result.reason == "done" and result.metrics.waypoints_total == 3
    assert len(result.trajectory) == 4  # t = 0 .. 0.3: done at its first tick past 0.25 s
    judged = husky_sim.run(scenario, policy=Outcome({"success": False, "reason": "too early"}))
    assert not judged.success and judged.reason == "too early"
    with pytest.raises(ValueError, match="unknown metrics fields \\['score'\\]"):
        husky_sim.run(scenario, policy=Outcome({"score": 1}))


def test_events_keep_plans_without_their_clouds_and_a_plan_keeper_keeps_n():
    record = SimpleNamespace  # any payload that is not a dataclass passes through
    assert light_event(Event(0.0, "note", "x", record(a=1))).data.a == 1
    from dataclasses import dataclass

    @dataclass
    class Plan:
        path: np.ndarray
        traversable: np.ndarray | None = None
        obstacles: np.ndarray | None = None

    plan = Plan(np.zeros((2, 2)), np.ones((5, 3)), np.ones((4, 3)))
    light = light_event(Event(1.0, "plan", data=plan)).data
    assert light.traversable is None and light.obstacles is None and light.path is plan.path
    keeper = PlanKeeper(limit=1)
    for _ in range(3):
        keeper.on_event(Event(1.0, "plan", data=plan))
    assert len(keeper.plans) == 1 and keeper.plans[0].traversable is not None


NAVIGATION = {
    "name": "recorder_invariance",
    "duration": 60.0,
    "world": "../obstacle_course.yaml",
    "start": {"x": 18.0, "y": 0.0, "yaw": 90},
    "mission": {
        "route": {"waypoints_xy": [[15.588, 9.0], [9.0, 15.588], [4.5, 20.0]]},
        "precision": 0.5,
    },
    "navigator": {"mode": "stop_and_plan", "lidar_on_demand": True},
}


@pytest.mark.slow
def test_the_recording_does_not_change_a_navigated_run(tmp_path):
    """The recorder asks the LiDAR for a sweep every 5 s; those sweeps reach only it."""
    from husky_sim.resources import worlds_dir

    scenario = dict(NAVIGATION, world=str(worlds_dir() / "obstacle_course.yaml"))
    seen = {}
    for name, record in (("recorded", True), ("plain", False)):
        observer = Recorder(wants_lidar=False)
        result = husky_sim.run(scenario, out=tmp_path / name, record=record, observers=[observer])
        seen[name] = (observer.seen.get("lidar", 0), result.metrics)
    recorded = (tmp_path / "recorded" / "trajectory.csv").read_bytes()
    assert recorded == (tmp_path / "plain" / "trajectory.csv").read_bytes()
    assert (tmp_path / "recorded" / "run.rrd").stat().st_size > 10_000
    (recorded_casts, recorded_metrics), (plain_casts, plain_metrics) = seen.values()
    assert recorded_casts > plain_casts == plain_metrics.lidar_sweeps  # extra sweeps were cast
    assert recorded_metrics.lidar_sweeps == plain_metrics.lidar_sweeps
    assert recorded_metrics.plans == plain_metrics.plans >= 2
    assert recorded_metrics.waypoints_reached >= 1 and recorded_metrics.collisions == 0


@pytest.mark.slow
def test_an_observer_that_casts_every_sweep_changes_nothing_either(tmp_path):
    """The strong form: an observer wanting all 400 sweeps (the navigator reads a few);
    were its sweeps given to the navigator, its plans would start a tick earlier."""
    scenario = {
        "name": "walled",
        "duration": 40.0,
        "world": {
            "size": [30, 30],
            "obstacles": [{"type": "wall", "pos": [0, 0], "yaw": 90, "size": [4, 0.3, 1.5]}],
        },
        "start": {"x": -6.0, "y": 0.0, "yaw": 0.0},
        "mission": {"route": {"waypoints_xy": [[6, 0], [6, 5]]}},
        "heading": {"source": "gnss"},
        "navigator": {"classifier": "ground_truth"},
        "sensors": {"lidar": {"columns": 512}},
    }
    plain = husky_sim.run(scenario, out=tmp_path / "plain")
    hungry = Recorder(wants_lidar=True)
    watched = husky_sim.run(scenario, out=tmp_path / "watched", record=True, observers=[hungry])
    # The navigator's few: one per plan and per guard check (every 2 s while following).
    assert hungry.seen["lidar"] == 400 and plain.metrics.lidar_sweeps < 40
    assert watched.metrics.lidar_sweeps == plain.metrics.lidar_sweeps
    trajectory = (tmp_path / "plain" / "trajectory.csv").read_bytes()
    assert (tmp_path / "watched" / "trajectory.csv").read_bytes() == trajectory
