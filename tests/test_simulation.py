"""The simulation loop: periods, ground truth, collisions, sensor scheduling, determinism."""

import math

import pytest

from husky_sim.errors import InputError
from husky_sim.sim.simulation import Simulation, SimulationConfig, StartPose, steps_per_period
from husky_sim.sim.world import build_world
from husky_sim.sim.world_config import ObstacleConfig, WorldConfig
from husky_sim.types import Twist


def test_periods_must_be_whole_multiples_of_the_timestep():
    assert steps_per_period(0.1, 0.002, "p") == 50
    with pytest.raises(InputError, match="whole multiple"):
        steps_per_period(0.0105, 0.002, "sensors.gnss.rate_hz")
    with pytest.raises(InputError, match="control_period"):
        SimulationConfig(timestep=0.002, control_period=0.003)


def test_ground_truth_pose_and_geodesy():
    sim = Simulation(build_world(WorldConfig()), start=StartPose(3.0, -2.0, math.radians(45)))
    truth = sim.ground_truth()
    assert (truth.x, truth.y) == pytest.approx((3.0, -2.0), abs=0.01)
    assert truth.yaw == pytest.approx(math.radians(45), abs=0.01)
    assert truth.t == 0.0
    x, y = sim.frame.to_local(truth.latitude, truth.longitude)
    assert (float(x), float(y)) == pytest.approx((truth.x, truth.y), abs=1e-3)
    sim.step(Twist(0.5, 0.0))
    assert sim.time == pytest.approx(0.1)


def test_collision_with_a_wall_is_one_event_with_its_class():
    wall = ObstacleConfig(type="wall", pos=(3.0, 0.0), yaw=math.pi / 2, size=(4.0, 0.3, 1.5))
    sim = Simulation(build_world(WorldConfig(obstacles=(wall,))))
    for _ in range(80):
        sim.step(Twist(0.6, 0.0))
    assert len(sim.collisions) == 1
    event = sim.collisions[0]
    assert event.obstacle_class == "wall" and event.obstacle_geom == "obstacle_000_wall"
    assert event.t == pytest.approx((3.0 - 0.15 - 0.495) / 0.6, abs=1.0)


class CountingSensor:
    def __init__(self):
        self.times = []

    def sample(self, data):
        self.times.append(round(data.time, 6))
        return len(self.times)


def test_sensors_sample_at_their_rate_and_deliver_after_latency():
    sim = Simulation(build_world(WorldConfig()))
    fast, slow = CountingSensor(), CountingSensor()
    sim.add_sensor("fast", fast, rate_hz=100.0)
    sim.add_sensor("slow", slow, rate_hz=10.0, latency_s=0.05)
    delivered = []
    for _ in range(5):
        delivered += sim.step(Twist())
    assert len(fast.times) == 50 and fast.times[0] == pytest.approx(0.01)
    assert slow.times == pytest.approx([0.1, 0.2, 0.3, 0.4, 0.5])
    assert [value for name, value in delivered if name == "slow"] == [1, 2, 3, 4]
    with pytest.raises(InputError, match="sensors.bad.rate_hz"):
        sim.add_sensor("bad", fast, rate_hz=300.0)


def test_a_sensor_on_demand_samples_only_the_wanted_times():
    sim = Simulation(build_world(WorldConfig()))
    lidar = CountingSensor()
    sim.add_sensor("lidar", lidar, rate_hz=10.0)
    sim.set_demand("lidar", lambda t: round(t * 10) % 3 == 0)  # every third sweep
    delivered = [value for _ in range(10) for name, value in sim.step(Twist())]
    assert lidar.times == pytest.approx([0.3, 0.6, 0.9]) and delivered == [1, 2, 3]
    sim.set_demand("lidar", None)
    sim.step(Twist())
    assert lidar.times[-1] == pytest.approx(1.1)
    with pytest.raises(KeyError, match="camera"):
        sim.set_demand("camera", None)


def test_lidar_sweeps_on_demand_are_bit_for_bit_those_of_the_full_rate():
    """The skipped sweeps draw their noise, so what is skipped changes no sweep cast."""
    from dataclasses import replace

    from husky_sim.sensors.suite import SensorsConfig, attach_sensors

    base = SensorsConfig()
    config = replace(base, lidar=replace(base.lidar, columns=512))
    sweeps = []
    for wanted in (None, lambda t: round(t * 10) % 4 == 0, lambda t: round(t * 10) % 3 == 0):
        sim = Simulation(build_world(WorldConfig()))
        attach_sensors(sim, config, seed=3)
        sim.set_demand("lidar", wanted)
        clouds = {}
        for _ in range(13):
            for name, cloud in sim.step(Twist(0.5, 0.2)):
                if name == "lidar":
                    clouds[round(cloud.stamp * 10)] = cloud.points.tobytes()
        sweeps.append(clouds)
    full, every_fourth, every_third = sweeps
    assert sorted(every_fourth) == [4, 8, 12] and sorted(every_third) == [3, 6, 9, 12]
    for some in (every_fourth, every_third):
        assert all(some[tick] == full[tick] for tick in some)
    assert full[4] != full[8]  # not one noise draw for all


def test_same_commands_give_identical_states():
    world = build_world(WorldConfig())
    runs = []
    for _ in range(2):
        sim = Simulation(world)
        for tick in range(30):
            sim.step(Twist(0.5, 0.3 * math.sin(tick / 5)))
        runs.append(sim.data.qpos.copy())
    assert (runs[0] == runs[1]).all()
