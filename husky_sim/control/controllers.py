"""Waypoint-tracking controllers: Lyapunov (thesis 5.1.3), PD (5.1.2), Regulated Pure Pursuit.

All controllers share one interface (`Controller`): `command(pose, target, dt) -> Twist` with the
pose in the local ENU frame (metres, radians), the target an (x, y) point in the same frame and dt
the control period (s); the output is saturated to the configured band. The errors are the
thesis' (5.1)-(5.3): d = |target - position|, delta = atan2(dy, dx), psi = delta - yaw wrapped to
[-pi, pi). Regulated Pure Pursuit follows the Nav2 controller of that name: it steers to a point
a lookahead distance ahead on the path and slows for tight curvature and on approach to the goal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from husky_sim.config import constrained
from husky_sim.errors import InputError
from husky_sim.types import Pose2D, Twist, wrap_angle

CONTROLLER_TYPES = ("lyapunov", "pd", "pure_pursuit")


@dataclass(frozen=True)
class SaturationLimits:
    """Output band of every controller (thesis 5.2.3): v in m/s, w in rad/s."""

    v_min: float = constrained(0.1)
    v_max: float = constrained(0.3)
    w_min: float = constrained(-0.35)
    w_max: float = constrained(0.35)

    def __post_init__(self) -> None:
        if self.v_min > self.v_max:
            raise InputError(f"v_min: expected at most v_max ({self.v_max}), got {self.v_min}")
        if self.w_min > self.w_max:
            raise InputError(f"w_min: expected at most w_max ({self.w_max}), got {self.w_min}")


@dataclass(frozen=True)
class LyapunovGains:
    """Gains of the Lyapunov law (thesis Table 5.3): kd in 1/s, kpsi in 1/s."""

    kd: float = constrained(0.175, positive=True)
    kpsi: float = constrained(0.25, positive=True)


@dataclass(frozen=True)
class PdGains:
    """Gains of the two PD loops (thesis Table 5.2): v = kpv d + kdv d', w = kpw psi + kdw psi'."""

    kpv: float = constrained(0.2, nonnegative=True)
    kdv: float = constrained(0.0, nonnegative=True)
    kpw: float = constrained(0.242, nonnegative=True)
    kdw: float = constrained(0.15, nonnegative=True)


@dataclass(frozen=True)
class PurePursuitGains:
    """Regulated Pure Pursuit settings (names and defaults after Nav2's; distances in m, s, m/s).

    The speed regulated for curvature never drops below `regulated_min_speed`; on approach to the
    last path point it scales with the remaining distance down to `min_approach_speed`. Both
    floors are then clipped into the saturation band.
    """

    lookahead_distance: float = constrained(0.6, positive=True)
    use_velocity_scaled_lookahead: bool = False
    min_lookahead_distance: float = constrained(0.3, positive=True)
    max_lookahead_distance: float = constrained(0.9, positive=True)
    lookahead_time: float = constrained(1.5, positive=True)
    regulated_min_radius: float = constrained(0.9, positive=True)
    regulated_min_speed: float = constrained(0.1, nonnegative=True)
    approach_distance: float = constrained(0.6, positive=True)
    min_approach_speed: float = constrained(0.05, nonnegative=True)


@dataclass(frozen=True)
class ControllerConfig:
    """The `controller` section: which law, its gains, the output band and the period (s)."""

    type: str = constrained("lyapunov", choices=CONTROLLER_TYPES)
    control_period: float = constrained(0.1, positive=True)
    limits: SaturationLimits = SaturationLimits()
    lyapunov: LyapunovGains = LyapunovGains()
    pd: PdGains = PdGains()
    pure_pursuit: PurePursuitGains = PurePursuitGains()


class Controller(Protocol):
    """What the tracking loop drives: a saturated Twist from the pose and the current target."""

    def reset(self) -> None: ...

    def command(self, pose: Pose2D, target: tuple[float, float], dt: float) -> Twist: ...


def tracking_errors(pose: Pose2D, target: tuple[float, float]) -> tuple[float, float]:
    """Distance error d (m) and heading error psi (rad, in [-pi, pi)) to the target (5.1-5.3)."""
    dx, dy = target[0] - pose.x, target[1] - pose.y
    return math.hypot(dx, dy), wrap_angle(math.atan2(dy, dx) - pose.yaw)


def saturate(v: float, w: float, limits: SaturationLimits) -> Twist:
    """Clip (v, w) into the band, each channel independently (the Simulink saturation blocks)."""
    return Twist(
        v=min(max(v, limits.v_min), limits.v_max), w=min(max(w, limits.w_min), limits.w_max)
    )


def lyapunov_law(d: float, psi: float, gains: LyapunovGains) -> tuple[float, float]:
    """Unsaturated Lyapunov law (5.8): v = kd d cos psi, w = kd cos psi sin psi + kpsi psi."""
    v = gains.kd * d * math.cos(psi)
    w = gains.kd * math.cos(psi) * math.sin(psi) + gains.kpsi * psi
    return v, w


class LyapunovController:
    """The thesis' nonlinear MIMO law; stateless apart from the configuration."""

    def __init__(self, gains: LyapunovGains, limits: SaturationLimits) -> None:
        self.gains = gains
        self.limits = limits

    def reset(self) -> None:
        """Nothing to forget: the law is memoryless."""

    def command(self, pose: Pose2D, target: tuple[float, float], dt: float) -> Twist:
        d, psi = tracking_errors(pose, target)
        return saturate(*lyapunov_law(d, psi, self.gains), self.limits)


class PdController:
    """Two SISO PD loops (5.1.2); derivatives are backward differences over dt.

    The first command after `reset` has zero derivative terms. A target switch is not special:
    like a sampled PD block, the jump in psi produces one tick of derivative kick (then
    saturated), which is part of why this law turns sharply at corners.
    """

    def __init__(self, gains: PdGains, limits: SaturationLimits) -> None:
        self.gains = gains
        self.limits = limits
        self._previous: tuple[float, float] | None = None

    def reset(self) -> None:
        self._previous = None

    def command(self, pose: Pose2D, target: tuple[float, float], dt: float) -> Twist:
        d, psi = tracking_errors(pose, target)
        if self._previous is None or dt <= 0.0:
            d_rate, psi_rate = 0.0, 0.0
        else:
            d_rate = (d - self._previous[0]) / dt
            psi_rate = wrap_angle(psi - self._previous[1]) / dt
        self._previous = (d, psi)
        v = self.gains.kpv * d + self.gains.kdv * d_rate
        w = self.gains.kpw * psi + self.gains.kdw * psi_rate
        return saturate(v, w, self.limits)


class RegulatedPurePursuitController:
    """Regulated Pure Pursuit on a polyline path (local ENU, metres).

    Progress along the path only moves forward (a bounded search ahead of the last closest
    segment), so closed loops and paths that come back on themselves are followed in order.
    Without a path it pursues the given target point directly.
    """

    def __init__(
        self,
        gains: PurePursuitGains,
        limits: SaturationLimits,
        path: np.ndarray | None = None,
    ) -> None:
        self.gains = gains
        self.limits = limits
        self._path: np.ndarray | None = None
        self._segment = 0
        self._last_speed = limits.v_max
        if path is not None:
            self.set_path(path)

    def set_path(self, path: np.ndarray) -> None:
        """Replace the path: an (N >= 2, 2) array of x, y points in metres."""
        points = np.asarray(path, dtype=float)
        if points.ndim != 2 or points.shape[1] != 2 or len(points) < 2:
            raise InputError(
                f"pure_pursuit path: expected an (N >= 2, 2) array, got {points.shape}"
            )
        self._path = points
        self._segment = 0

    def reset(self) -> None:
        self._segment = 0
        self._last_speed = self.limits.v_max

    def lookahead_distance(self) -> float:
        """Current lookahead (m): fixed, or the last speed times lookahead_time, clamped."""
        gains = self.gains
        if not gains.use_velocity_scaled_lookahead:
            return gains.lookahead_distance
        scaled = abs(self._last_speed) * gains.lookahead_time
        return min(max(scaled, gains.min_lookahead_distance), gains.max_lookahead_distance)

    def command(self, pose: Pose2D, target: tuple[float, float], dt: float) -> Twist:
        lookahead = self.lookahead_distance()
        if self._path is None:
            carrot = np.asarray(target, dtype=float)
            remaining = math.hypot(carrot[0] - pose.x, carrot[1] - pose.y)
        else:
            carrot, remaining = self._carrot(np.array([pose.x, pose.y]), lookahead)
        dx, dy = carrot[0] - pose.x, carrot[1] - pose.y
        forward = math.cos(pose.yaw) * dx + math.sin(pose.yaw) * dy
        lateral = -math.sin(pose.yaw) * dx + math.cos(pose.yaw) * dy
        squared = forward * forward + lateral * lateral
        curvature = 2.0 * lateral / squared if squared > 1e-12 else 0.0
        v = self._regulated_speed(curvature, remaining)
        if curvature != 0.0:
            # Keep the pursuit arc when the yaw-rate limit binds, as far as the speed floor allows.
            w_limit = self.limits.w_max if curvature > 0 else -self.limits.w_min
            v = min(v, max(w_limit / abs(curvature), self.limits.v_min))
        twist = saturate(v, v * curvature, self.limits)
        self._last_speed = twist.v
        return twist

    def _regulated_speed(self, curvature: float, remaining: float) -> float:
        gains = self.gains
        v = self.limits.v_max
        radius = 1.0 / abs(curvature) if curvature != 0.0 else math.inf
        if radius < gains.regulated_min_radius:
            v = max(v * radius / gains.regulated_min_radius, gains.regulated_min_speed)
        if remaining < gains.approach_distance:
            v = min(v, max(v * remaining / gains.approach_distance, gains.min_approach_speed))
        return v

    def _carrot(self, position: np.ndarray, lookahead: float) -> tuple[np.ndarray, float]:
        """The lookahead point on the path and the path length left from the robot (m)."""
        path = self._path
        assert path is not None
        starts, ends = path[:-1], path[1:]
        lengths = np.linalg.norm(ends - starts, axis=1)
        # Closest point over a window ahead of the last progress (2 lookaheads + one segment).
        best, best_distance, best_fraction = self._segment, math.inf, 0.0
        travelled = 0.0
        index = self._segment
        while index < len(lengths) and travelled <= 2.0 * lookahead + lengths[self._segment]:
            fraction = _projection_fraction(position, starts[index], ends[index], lengths[index])
            closest = starts[index] + fraction * (ends[index] - starts[index])
            distance = float(np.hypot(*(position - closest)))
            if distance < best_distance:
                best, best_distance, best_fraction = index, distance, fraction
            travelled += lengths[index]
            index += 1
        self._segment = best
        remaining = (1.0 - best_fraction) * lengths[best] + float(lengths[best + 1 :].sum())
        along = best_fraction * lengths[best] + lookahead
        index = best
        while index < len(lengths) and along > lengths[index]:
            along -= lengths[index]
            index += 1
        if index >= len(lengths):
            return path[-1].copy(), remaining
        fraction = along / lengths[index] if lengths[index] > 0 else 1.0
        return starts[index] + fraction * (ends[index] - starts[index]), remaining


def _projection_fraction(
    point: np.ndarray, start: np.ndarray, end: np.ndarray, length: float
) -> float:
    if length <= 0.0:
        return 0.0
    fraction = float(np.dot(point - start, end - start)) / (length * length)
    return min(max(fraction, 0.0), 1.0)


def make_controller(config: ControllerConfig, path: np.ndarray | None = None) -> Controller:
    """Build the controller named by `config.type`; `path` is used by pure_pursuit only."""
    if config.type == "lyapunov":
        return LyapunovController(config.lyapunov, config.limits)
    if config.type == "pd":
        return PdController(config.pd, config.limits)
    if config.type == "pure_pursuit":
        return RegulatedPurePursuitController(config.pure_pursuit, config.limits, path)
    raise InputError(
        f"controller.type: expected one of {', '.join(CONTROLLER_TYPES)}, got {config.type!r}"
    )
