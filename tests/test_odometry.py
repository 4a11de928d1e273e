"""Wheel odometry: the drive encoders read the physics' wheel turns, in whole pulses."""

from __future__ import annotations

import math

import numpy as np
import pytest

import husky_sim
from husky_sim.errors import InputError
from husky_sim.sensors.odometry import OdometryConfig, WheelOdometry
from husky_sim.sim.simulation import Simulation
from husky_sim.sim.world import build_world
from husky_sim.sim.world_config import WorldConfig
from husky_sim.types import Twist


def _drive(twist: Twist, seconds: float, config: OdometryConfig | None = None):
    sim = Simulation(build_world(WorldConfig(size=(30.0, 30.0))))
    odometry = WheelOdometry(
        config or OdometryConfig(), sim.model, np.random.default_rng(0), sim.data
    )
    start = sim.ground_truth()
    travelled = 0.0
    readings = []
    previous = start
    for _ in range(int(round(seconds / 0.1))):
        sim.step(twist)
        truth = sim.ground_truth()
        travelled += math.hypot(truth.x - previous.x, truth.y - previous.y)
        previous = truth
        readings.append(odometry.sample(sim.data))
    return start, sim.ground_truth(), travelled, readings, odometry


def test_a_straight_drive_rolls_the_distance_driven_in_whole_pulses() -> None:
    """4 s at 0.5 m/s on flat ground: the encoders' distance is the ground truth's within the
    radius error drawn for the run (1 %) plus the wheels' slip; each side counts whole pulses."""
    _, end, travelled, readings, odometry = _drive(Twist(0.5, 0.0), 4.0)
    last = readings[-1]
    assert travelled > 1.5
    assert last.distance_m == pytest.approx(travelled, rel=0.03)
    assert last.distance_m / odometry.radius_scale == pytest.approx(travelled, rel=0.02)
    assert last.linear_velocity == pytest.approx(end.v * odometry.radius_scale, abs=0.02)
    assert abs(last.angular_velocity) < 0.02
    for side in (last.left_m, last.right_m):
        pulses = side * 78000.0
        assert pulses == pytest.approx(round(pulses), abs=1e-6)


def test_turning_on_the_spot_rolls_nowhere_and_reads_the_turn_rate() -> None:
    """The skid-steer's effective 1.04 m track turns the sides' difference into the yaw rate
    within 10 %; the body centre rolls (almost) nowhere."""
    _, end, _, readings, _ = _drive(Twist(0.0, 0.5), 3.0)
    last = readings[-1]
    assert abs(last.distance_m) < 0.02
    assert last.right_m > 0.3 > -0.3 > last.left_m
    assert last.angular_velocity == pytest.approx(end.w, rel=0.1)


def test_no_quantisation_and_no_radius_error_read_the_wheels_exactly() -> None:
    config = OdometryConfig(pulses_per_m=0.0, radius_error=0.0)
    _, _, _, readings, odometry = _drive(Twist(0.3, 0.0), 1.0, config)
    assert odometry.radius_scale == 1.0
    assert readings[-1].left_m * 78000.0 != pytest.approx(round(readings[-1].left_m * 78000.0))


@pytest.mark.parametrize(
    ("section", "message"),
    [
        (
            {"left_joints": ["no_such_joint"]},
            "odometry.left_joints: no joint named 'no_such_joint'",
        ),
        ({"right_joints": ["root"]}, "odometry.right_joints: joint 'root' is not a hinge"),
        ({"right_joints": []}, "right_joints: expected at least one wheel joint"),
        ({"radius_error": 0.5}, "radius_error"),
        ({"rate_hz": 0}, "rate_hz"),
    ],
)
def test_bad_odometry_settings_are_named(section: dict, message: str) -> None:
    mapping = {"world": {"size": [10, 10]}, "duration": 0.2, "sensors": {"odometry": section}}
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        husky_sim.run(mapping, set={"sensors.lidar.enabled": False})


def test_a_run_delivers_odometry_at_its_rate_unless_disabled() -> None:
    from husky_sim.observers import BaseObserver

    class Count(BaseObserver):
        def __init__(self) -> None:
            self.stamps: list[float] = []

        def on_measurement(self, name, measurement) -> None:  # noqa: ANN001
            if name == "odometry":
                self.stamps.append(measurement.stamp)

    mapping = {"world": {"size": [10, 10]}, "duration": 1.0, "commands": [[0.0, 0.4, 0.0]]}
    on, off = Count(), Count()
    husky_sim.run(mapping, set={"sensors.lidar.enabled": False}, observers=[on])
    husky_sim.run(
        mapping,
        set={"sensors.lidar.enabled": False, "sensors.odometry.enabled": False},
        observers=[off],
    )
    assert len(on.stamps) == 50 and on.stamps[0] == pytest.approx(0.02)
    assert off.stamps == []
