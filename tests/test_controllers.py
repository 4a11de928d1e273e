"""Controller math: the thesis' Lyapunov and PD laws, saturation, wrapping, RPP regulation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from husky_sim.config import from_mapping
from husky_sim.control.controllers import (
    ControllerConfig,
    LyapunovController,
    LyapunovGains,
    PdController,
    PdGains,
    PurePursuitGains,
    RegulatedPurePursuitController,
    SaturationLimits,
    lyapunov_law,
    make_controller,
    tracking_errors,
)
from husky_sim.control.kinematic import step_unicycle
from husky_sim.errors import InputError
from husky_sim.types import Pose2D, Twist, wrap_angle

WIDE = SaturationLimits(v_min=-100.0, v_max=100.0, w_min=-100.0, w_max=100.0)


def test_wrap_angle_maps_into_minus_pi_pi() -> None:
    for angle, expected in (
        (0.0, 0.0),
        (3 * math.pi / 2, -math.pi / 2),
        (-3.0 * math.pi, -math.pi),
    ):
        assert wrap_angle(angle) == pytest.approx(expected)
    for angle in np.linspace(-20.0, 20.0, 101):
        assert -math.pi <= wrap_angle(angle) < math.pi


def test_tracking_errors_follow_equations_5_1_to_5_3() -> None:
    d, psi = tracking_errors(Pose2D(1.0, 1.0, math.radians(170.0)), (0.0, 0.0))
    assert d == pytest.approx(math.sqrt(2.0))
    # delta = -135 deg, psi = -135 - 170 = -305 deg, wrapped to +55 deg.
    assert psi == pytest.approx(math.radians(55.0))


def test_lyapunov_law_matches_equation_5_8() -> None:
    gains = LyapunovGains()
    v, w = lyapunov_law(2.0, 0.5, gains)
    assert v == pytest.approx(0.175 * 2.0 * math.cos(0.5))
    assert w == pytest.approx(0.175 * math.cos(0.5) * math.sin(0.5) + 0.25 * 0.5)
    twist = LyapunovController(gains, WIDE).command(Pose2D(0.0, 0.0, 0.0), (2.0, 0.0), 0.1)
    assert twist == Twist(pytest.approx(0.35), pytest.approx(0.0))


def test_outputs_are_saturated_to_the_band() -> None:
    limits = SaturationLimits()
    lyapunov = LyapunovController(LyapunovGains(), limits)
    assert lyapunov.command(Pose2D(0.0, 0.0, 0.0), (10.0, 0.0), 0.1) == Twist(0.3, 0.0)
    # Target straight behind: cos(psi) < 0 gives v < 0, clipped to the 0.1 m/s floor.
    behind = lyapunov.command(Pose2D(0.0, 0.0, 0.0), (-5.0, 0.1), 0.1)
    assert behind.v == 0.1
    assert abs(behind.w) == pytest.approx(0.35)
    rng = np.random.default_rng(4)
    pd = PdController(PdGains(), limits)
    for x, y, yaw in rng.uniform(-5.0, 5.0, (200, 3)):
        for controller in (lyapunov, pd):
            twist = controller.command(Pose2D(x, y, yaw), (0.0, 0.0), 0.1)
            assert 0.1 <= twist.v <= 0.3 and -0.35 <= twist.w <= 0.35


def test_pd_law_uses_backward_differences() -> None:
    gains = PdGains(kpv=0.2, kdv=0.5, kpw=0.242, kdw=0.15)
    pd = PdController(gains, WIDE)
    first = pd.command(Pose2D(0.0, 0.0, 0.0), (3.0, 3.0), 0.1)
    assert first.v == pytest.approx(0.2 * math.hypot(3.0, 3.0))  # no derivative on the first tick
    assert first.w == pytest.approx(0.242 * math.pi / 4)
    second = pd.command(Pose2D(0.0, 0.0, 0.1), (3.0, 3.0), 0.1)
    psi = math.pi / 4 - 0.1
    assert second.w == pytest.approx(0.242 * psi + 0.15 * (psi - math.pi / 4) / 0.1)
    assert second.v == pytest.approx(0.2 * math.hypot(3.0, 3.0))  # d unchanged: no d' term
    pd.reset()
    assert pd.command(Pose2D(0.0, 0.0, 0.1), (3.0, 3.0), 0.1).w == pytest.approx(0.242 * psi)


@pytest.mark.parametrize("start_yaw", np.linspace(-3.0, 3.0, 7))
@pytest.mark.parametrize("start", [(-3.0, 2.0), (4.0, -1.0), (0.5, 0.5)])
def test_lyapunov_function_decreases_along_closed_loop(start, start_yaw) -> None:
    """V = d^2/2 + psi^2/2 is non-increasing on the unsaturated closed loop (eq. 5.9)."""
    controller = LyapunovController(LyapunovGains(), WIDE)
    pose, target, dt = Pose2D(start[0], start[1], start_yaw), (0.0, 0.0), 0.005
    d, psi = tracking_errors(pose, target)
    previous = 0.5 * d * d + 0.5 * psi * psi
    for _ in range(int(40.0 / dt)):
        pose = step_unicycle(pose, controller.command(pose, target, dt), dt)
        d, psi = tracking_errors(pose, target)
        if d < 0.05:
            break
        value = 0.5 * d * d + 0.5 * psi * psi
        assert value <= previous + 1e-9
        previous = value
    assert d < 0.05


@pytest.mark.parametrize("name", ["lyapunov", "pd"])
def test_saturated_controllers_reach_a_goal_from_a_grid_of_starts(name: str) -> None:
    controller = make_controller(ControllerConfig(type=name))
    for x, y in ((-4.0, 0.0), (0.0, 4.0), (3.0, -3.0)):
        for yaw in (0.0, 2.0, -2.5):
            pose = Pose2D(x, y, yaw)
            controller.reset()
            for _ in range(2000):
                if math.hypot(pose.x, pose.y) < 0.10:
                    break
                pose = step_unicycle(pose, controller.command(pose, (0.0, 0.0), 0.1), 0.1)
            assert math.hypot(pose.x, pose.y) < 0.10, (name, x, y, yaw)


def test_pure_pursuit_converges_onto_a_straight_path() -> None:
    path = np.array([[0.0, 0.0], [20.0, 0.0]])
    controller = RegulatedPurePursuitController(PurePursuitGains(), SaturationLimits(), path)
    pose = Pose2D(0.0, 0.5, 0.0)
    for _ in range(300):
        pose = step_unicycle(pose, controller.command(pose, (20.0, 0.0), 0.1), 0.1)
    assert abs(pose.y) < 0.01 and abs(pose.yaw) < 0.01
    assert 8.0 < pose.x < 9.5  # ~0.3 m/s for 30 s


def test_pure_pursuit_curvature_and_approach_regulation() -> None:
    gains = PurePursuitGains(lookahead_distance=0.6, regulated_min_radius=0.9)
    limits = SaturationLimits(v_min=0.0, v_max=0.3, w_min=-5.0, w_max=5.0)
    # Lookahead point 0.6 m straight to the left: curvature 2 * 0.6 / 0.36 = 3.33 1/m.
    left = np.array([[0.0, 0.0], [0.0, 5.0]])
    twist = RegulatedPurePursuitController(gains, limits, left).command(
        Pose2D(0.0, 0.0, 0.0), (0.0, 5.0), 0.1
    )
    curvature = 2.0 * 0.6 / 0.36
    assert twist.v == pytest.approx(max(0.3 * (1.0 / curvature) / 0.9, gains.regulated_min_speed))
    assert twist.w == pytest.approx(twist.v * curvature)
    # 0.3 m before the end of a straight path the speed is halved by approach scaling.
    ahead = np.array([[0.0, 0.0], [0.3, 0.0]])
    near_end = RegulatedPurePursuitController(gains, limits, ahead).command(
        Pose2D(0.0, 0.0, 0.0), (0.3, 0.0), 0.1
    )
    assert near_end.v == pytest.approx(0.15)
    assert near_end.w == pytest.approx(0.0)


def test_pure_pursuit_keeps_arc_when_yaw_rate_limit_binds() -> None:
    limits = SaturationLimits()
    path = np.array([[0.0, 0.0], [0.0, 5.0]])
    gains = PurePursuitGains(regulated_min_radius=0.1)  # no curvature regulation here
    twist = RegulatedPurePursuitController(gains, limits, path).command(
        Pose2D(0.0, 0.0, 0.0), (0.0, 5.0), 0.1
    )
    assert twist.w == pytest.approx(0.35)
    assert twist.v == pytest.approx(0.105)  # 0.35 / 3.33: the pursuit arc, above the floor


def test_make_controller_by_name_and_config_validation() -> None:
    assert isinstance(make_controller(ControllerConfig()), LyapunovController)
    assert isinstance(make_controller(ControllerConfig(type="pd")), PdController)
    rpp = make_controller(ControllerConfig(type="pure_pursuit"), np.array([[0.0, 0.0], [1.0, 0.0]]))
    assert isinstance(rpp, RegulatedPurePursuitController)
    config = from_mapping(
        ControllerConfig,
        {"type": "pd", "limits": {"v_max": 0.5}, "pd": {"kpw": 0.3}},
        where="controller",
    )
    assert (config.type, config.limits.v_max, config.pd.kpw, config.pd.kdw) == (
        "pd",
        0.5,
        0.3,
        0.15,
    )
    with pytest.raises(InputError, match=r"controller\.type: expected one of"):
        from_mapping(ControllerConfig, {"type": "mpc"}, where="controller")
    with pytest.raises(
        InputError, match=r"^controller\.limits\.v_min: expected at most v_max \(0\.3\), got 0\.5$"
    ):
        from_mapping(ControllerConfig, {"limits": {"v_min": 0.5}}, where="controller")
    with pytest.raises(InputError, match=r"controller\.lyapunov\.kd: expected a positive number"):
        from_mapping(ControllerConfig, {"lyapunov": {"kd": -1}}, where="controller")
