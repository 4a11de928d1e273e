"""The obstacle-avoiding navigator: the loop of the thesis' Fig 8.6 as an explicit state machine.

For each global waypoint: take the latest pose estimate and LiDAR sweep, classify the cloud
(traversable / obstacle), move it to the world frame with the *estimated* pose (GNSS position,
estimated heading, the LiDAR mount), add the blind-zone rings, plan with RRT, then

1. goal reached      -> follow the smoothed path;
2. goal not reached  -> follow the path to the node nearest the goal, less its last metre, and
                        re-plan to the same waypoint;
3. goal unreachable  -> (goal inside an obstacle, no progress after `max_attempts` plans, or
                        not `STALL_M` closer for `stall_timeout_s`) skip to the next waypoint.

Modes: `stop_and_plan` (the thesis: the robot holds still while it classifies and plans; the
simulated clock advances by `planning_time_s`, a fixed figure so that runs stay bit-for-bit
reproducible, while the real compute time is measured and reported) and `continuous` (while
driving, every `replan_period_s` the latest sweep is classified and the path ahead checked on it:
a blocked path is re-planned at once, a clear path to the goal kept, a clear path to the nearest
node replaced by a plan that gets closer; see `NavigatorPolicy._revise`). Continuous mode keeps
to the side of the line robot -> goal its detour takes (`NavigatorPolicy._keep_side`), blocks a
path only for obstacles on its next metres (`_ahead_clear`), and commits to its plans as
stop_and_plan does while it gets no closer (`_stuck`). In both modes a turn on the spot is
checked against the map first, and made after a short straight shift when the body's corner
would swing into something (`_turn_on_spot`, husky_sim.navigation.turns).

A pure policy (husky_sim.policy): time from `Observation.t`, the sweep from
`Observation.latest["lidar"]`, the mount from `PolicyContext.geometry.lidar`; state changes,
plans and skips leave as events. It imports nothing from MuJoCo or husky_sim.sim.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

from husky_sim.control.controllers import tracking_errors
from husky_sim.control.tracking import WaypointTracker
from husky_sim.errors import InputError
from husky_sim.navigation.goal_check import (
    APPROACH,
    FINAL,
    GOAL,
    SUBSTITUTE,
    choose_goal,
    straight_clear,
)
from husky_sim.navigation.local_paths import cost_to_goal, cut_at, local_path, path_side
from husky_sim.navigation.mission import WaypointPolicy
from husky_sim.navigation.mission_config import NavigatorConfig
from husky_sim.navigation.sweep_perception import Perception, SweepPerception
from husky_sim.navigation.turns import Turn, plan_turn
from husky_sim.planning.rrt import RrtResult, plan_rrt_on_map
from husky_sim.planning.smoothing import arc_lengths
from husky_sim.policy import Observation, PolicyContext
from husky_sim.types import Pose2D, Twist

_PLAN_STREAM = 5  # child-seed index of the RRT's random stream (sensors use 1-4)
# A plan "made progress" when the robot got this much closer to the waypoint since the best so
# far (and a continuous-mode revision is adopted when its path ends this much closer).
PROGRESS_M = 0.1
# Continuous mode looks for a better plan than a not-reached path only once the robot has moved
# this far since that path was planned: the LiDAR sees all round, so while the robot turns on
# the spot its view is the same, and a fresh random tree would only turn it the other way.
REVISE_AFTER_M = 0.5
# A waypoint the robot has not come this much closer to within stall_timeout_s is skipped: in
# continuous mode the periodic plans, which do not count as attempts, can keep it circling.
STALL_M = 1.0
# A path passes on one side of the line robot -> goal when it strays this far from it (m): a
# detour around the smallest obstacle, a rock, strays at least the robot's radius plus its own.
SIDE_MIN_M = 0.5
# Continuous mode replaces a clear not-reached path by a plan that reaches the goal when that
# costs at most this many times the old path's lower bound (its length plus the straight line
# on): a whole path is worth some length, a long way round is not (seed 7 of the course left a
# narrow gap south for a 24 m detour west, and never came back).
REACHED_SLACK = 1.3
# A turn's straight shift (turns.plan_turn) goes in steps this long, and ends this near its
# length (the estimate's jitter under RTK fixed is 2 cm) or after its time at v_min and 2 s more.
TURN_SHIFT_STEP_M, TURN_SHIFT_SLACK_M, TURN_SHIFT_GRACE_S = 0.1, 0.02, 2.0


class State(Enum):
    WAIT_SENSORS = "wait_sensors"
    PLAN = "plan"
    FOLLOW = "follow"
    PAUSE = "pause"  # stop_and_plan: holding still while the planning time elapses
    DONE = "done"


@dataclass
class PlanRecord:
    """One plan. The `plan` event carries it whole (the RRT result and the classified clouds,
    world frame, for the recording and the figures); the navigator keeps it without them."""

    t: float
    waypoint: int
    case: str  # reached | not_reached | unreachable
    nodes: int
    plan_time_s: float
    classify_time_s: float
    start: tuple[float, float]
    goal: tuple[float, float]
    path: np.ndarray
    start_clearance: float = math.inf  # m from the start to the nearest obstacle point
    goal_kind: str = GOAL  # what was planned to (goal_check: goal, approach, substitute, final)
    result: RrtResult | None = None
    traversable: np.ndarray | None = None
    obstacles: np.ndarray | None = None


@dataclass
class _Progress:
    """One visit of a waypoint: from the first plan toward it until it is reached or skipped."""

    waypoint: int = -1
    attempts: int = 0
    best_distance: float = math.inf
    stall_distance: float = math.inf  # the distance STALL_M closer than which ...
    stall_since: float = 0.0  # ... the robot has not come since this time
    side: int = 0  # continuous mode: the side (+1 left, -1 right) its detour takes, 0 none yet
    narrow: bool = False  # planned with the narrowed margin (config.narrow_robot_radius_m)
    waited: bool = False  # held still for a better fix before a skip (config.fix_wait_s)
    looked_from: list[tuple[float, float]] = field(default_factory=list)  # its counted plans
    viewed_from: list[tuple[float, float]] = field(default_factory=list)  # its unseen looks


@dataclass
class _Turning:
    """One turn on the spot toward the local path's target `key` (its path's serial and the
    target's index): how (None: unchecked or none clear, the short way), and its shift so far."""

    key: tuple[int, int]
    turn: Turn | None
    start: tuple[float, float]  # where the shift began (m, estimate)
    since: float  # when (s)
    shifted: bool = False


class NavigatorPolicy(WaypointPolicy):
    """A waypoint mission whose legs are planned around obstacles from the LiDAR cloud.

    classifier: a TraversabilityClassifier or anything with its `classify(cloud)` (see
    SweepPerception).
    """

    def __init__(self, classifier) -> None:
        super().__init__()
        self.classifier = classifier

    def reset(self, context: PolicyContext) -> None:
        super().reset(context)
        scenario = context.scenario
        if scenario.navigator is None:
            raise InputError("navigator: the navigator policy needs a navigator section, got none")
        if not scenario.sensors.lidar.enabled:
            raise InputError("sensors.lidar.enabled: the navigator needs the LiDAR")
        self.config: NavigatorConfig = scenario.navigator
        self.state = State.WAIT_SENSORS
        self.cloud = None  # the latest sweep delivered (a PointCloud)
        self.local: WaypointTracker | None = None
        self.plans: list[PlanRecord] = []  # without their clouds (those went with the events)
        self.cases = {"reached": 0, "not_reached": 0, "unreachable": 0}
        self.skips: list[dict] = []  # per skipped waypoint: its number, when, and why
        self._progress = _Progress()
        self._position_std = 0.0  # the latest estimate's (m): goal_check's spread
        self._waiting_fix = False  # the PAUSE is a wait for a better fix (`_wait_for_fix`)
        self.fix_waits: list[dict] = []  # per wait: the waypoint, when, why it would be skipped
        self._resume_at = 0.0
        self._local_for = -1
        self._local_case = ""
        self._local_final = False  # the local path is the straight final drive (goal_check)
        self._local_from = (0.0, 0.0)  # where the local path was planned
        self._local_serial = 0  # counts the local paths set (a turn's key)
        self._turning: _Turning | None = None  # the turn on the spot being made
        self.turns = {"checked": 0, "shifted": 0, "blocked": 0}
        self._escaping = False  # ... from inside an obstacle's margin
        self.checks = 0  # clear-path checks of a kept path (revisions, stop-and-plan guards)
        self.blocked = 0  # ... and the ones that found it blocked
        self.side_plans = 0  # ... extra plans for a path on the side being taken
        self.narrowed: list[dict] = []  # visits planned again with the narrowed margin
        self.side_switches = 0  # ... paths adopted on the other side of a detour
        self._next_replan = 0.0
        self._next_guard = math.inf  # stop and plan: when the path ahead is next checked
        lidar = scenario.sensors.lidar
        self._sweep_age_s = 1.0 / lidar.rate_hz + lidar.latency_s + 1e-6  # a fresh sweep's
        self._needs_sweep = False
        self.sweeps = 0  # LiDAR sweeps received
        # GNSS course cannot see a turn on the spot: with it the robot always rolls forward.
        turn_blind = scenario.heading.source == "gnss"
        self._turn_in_place = math.inf if turn_blind else self.config.turn_in_place
        self._turn_escaping = math.inf if turn_blind else self.config.turn_in_place_escaping
        self._turn_narrow = math.inf if turn_blind else self.config.turn_in_place_narrow
        self.perception = SweepPerception(self.config, self.classifier, context.geometry.lidar)

    # --- measurements ---------------------------------------------------------------------
    def _observe(self, observation: Observation) -> None:
        cloud = observation.latest.get("lidar")
        if cloud is not None and cloud is not self.cloud:
            self.cloud = cloud
            self._needs_sweep = False
            self.sweeps += 1

    def wants(self, sensor: str, t: float) -> bool:
        """lidar_on_demand: the sweep stamped `t` only when it will be read: a plan or a
        continuous-mode revision is waiting for it or due at `t` (every other sensor, and
        every sweep without lidar_on_demand, always)."""
        if sensor != "lidar" or not self.config.lidar_on_demand:
            return True
        if self.cloud is None or self._needs_sweep:
            return True
        # The sweep stamped at the revision (guard) time reaches the tick of that time.
        if self.config.mode == "continuous":
            return t + 1e-9 >= self._next_replan
        return self.local is not None and t + 1e-9 >= self._next_guard

    def _fresh(self, now: float) -> bool:
        """Whether the latest sweep is at most one sweep (plus latency) old; else ask for one."""
        fresh = now - self.cloud.stamp <= self._sweep_age_s
        self._needs_sweep = not fresh
        return fresh

    # --- the state machine -----------------------------------------------------------------
    def _set_state(self, state: State, note: str = "") -> None:
        if state != self.state:
            self.state = state
            self._emit("state", f"navigator: {state.value} {note}".strip())

    def _command(self, observation: Observation) -> Twist:
        estimate = observation.estimate
        now = observation.t
        if not estimate.valid(now, self.mission.fix_timeout_s) or self.cloud is None:
            self._set_state(State.WAIT_SENSORS, "(no fresh GNSS fix or LiDAR sweep)")
            return Twist(0.0, 0.0)
        pose = Pose2D(estimate.x, estimate.y, estimate.yaw)
        self._position_std = estimate.position_std
        self.tracker.update(pose.x, pose.y)
        if self.tracker.finished:
            self._set_state(State.DONE)
            return Twist(0.0, 0.0)
        if self._local_for != self.tracker.target_index:
            self.local = None  # the waypoint was reached: its local path is done
        if self.state == State.PAUSE:
            settled = self._waiting_fix and not self._uncertain()
            if now + 1e-9 < self._resume_at and not settled:
                return Twist(0.0, 0.0)
            if self._waiting_fix:  # what the blind zone remembers sits where the bad fix put it
                self.perception.forget()
            self._waiting_fix = False
            self._set_state(State.FOLLOW)
        if self.local is not None:
            self.local.update(pose.x, pose.y)
            if self.local.finished:  # end of a not-reached path: plan again from here
                self.local = None
        if self.local is None:
            if not self._fresh(now):  # plan on a sweep taken now, not the last one read
                self._set_state(State.WAIT_SENSORS, "(waiting for a fresh LiDAR sweep)")
                return Twist(0.0, 0.0)
            self._plan(pose)
        elif self.config.mode == "continuous" and now + 1e-9 >= self._next_replan:
            if self._fresh(now):  # else keep following until the sweep arrives
                self._revise(pose)
        elif now + 1e-9 >= self._next_guard and self._fresh(now):
            self._guard(pose)
        if self.local is None or self.state == State.PAUSE:
            return Twist(0.0, 0.0)
        _, heading_error = tracking_errors(pose, self.local.target)
        turn_beyond = self._turn_in_place
        escaping = self._escaping and self.local.target_index == 0  # the way out of the margin
        if escaping:
            turn_beyond = min(turn_beyond, self._turn_escaping)
        if self._progress.narrow:  # the narrowed margin's paths are driven straight
            turn_beyond = min(turn_beyond, self._turn_narrow)
        if abs(heading_error) > turn_beyond:
            return self._turn_on_spot(pose, heading_error)
        self._turning = None
        tight = escaping or self._progress.narrow
        target = self.local.target if tight else self._aim(pose)
        return self.controller.command(pose, target, self.context.control_period_s)

    def _aim(self, pose: Pose2D) -> tuple[float, float]:
        """The local target as the controller is given it on a path with the wide margin: on
        its bearing from the robot, as far off as the local path left from the robot, up to
        track_distance_m (nearer targets only). The heading error is the target's; the speed
        is that of a goal that far. (A path with the narrowed margin, or the way out of the
        margin, gets its targets as they are: the yaw rate of the Lyapunov law does not grow
        with the speed, so a faster robot swings wider off its chords, and the 1.5 m gap's
        test passed 0.09 m from a wall end at top speed.)"""
        target = self.local.target
        distance = math.hypot(target[0] - pose.x, target[1] - pose.y)
        reach = self.config.track_distance_m
        if distance >= reach or distance < 1e-6:
            return target
        rest = self.local.waypoints[self.local.target_index :]
        left = distance + float(np.sum(np.hypot(*np.diff(rest, axis=0).T)))
        scale = min(reach, left) / distance
        if scale <= 1.0:
            return target
        return (pose.x + scale * (target[0] - pose.x), pose.y + scale * (target[1] - pose.y))

    def _turn_on_spot(self, pose: Pose2D, heading_error: float) -> Twist:
        """The command of a turn on the spot toward the local target, `heading_error` (rad)
        off. Checked once per turn (turn_check, `_check_turn`): its straight shift first, if
        any, at v_min, then the turn at the yaw-rate limit the way found clear."""
        limits = self.context.scenario.controller.limits
        key = (self._local_serial, self.local.target_index)
        turning = self._turning
        if turning is None or turning.key != key:
            turning = self._turning = _Turning(
                key, self._check_turn(pose), (pose.x, pose.y), self._now
            )
        turn = turning.turn
        if turn is None:
            return Twist(0.0, limits.w_max if heading_error > 0 else limits.w_min)
        if not turning.shifted and turn.shift_m != 0.0:
            moved = math.hypot(pose.x - turning.start[0], pose.y - turning.start[1])
            speed = max(limits.v_min, 0.05)
            late = self._now - turning.since > abs(turn.shift_m) / speed + TURN_SHIFT_GRACE_S
            if moved < abs(turn.shift_m) - TURN_SHIFT_SLACK_M and not late:
                return Twist(math.copysign(speed, turn.shift_m), 0.0)
        turning.shifted = True
        return Twist(0.0, limits.w_max if turn.direction > 0 else limits.w_min)

    def _check_turn(self, pose: Pose2D) -> Turn | None:
        """How to turn on the spot from `pose` to the local target on the latest classified
        sweep's map (turns.plan_turn; with no clear way, the one with the most room, counted
        and said); None: unchecked (turn_check off, no map) or no room at all (counted, said:
        the robot turns the short way, as unchecked)."""
        config, latest = self.config, self.perception.latest
        if not config.turn_check or latest is None:
            return None
        cloud_map = latest.cloud_map
        self.turns["checked"] += 1
        turn = plan_turn(
            cloud_map.obstacle_points,
            (pose.x, pose.y),
            pose.yaw,
            self.local.target,
            self.context.geometry.footprint,
            config.turn_margin_m + cloud_map.obstacle_voxel / math.sqrt(2.0),
            config.turn_shift_max_m,
            TURN_SHIFT_STEP_M,
        )
        if turn is None or not turn.clear:
            self.turns["blocked"] += 1
            way = "as it stands" if turn is None else f"with the most room ({turn.room_m:.2f} m)"
            self._emit(
                "note", f"navigator: no clear turn on the spot at t={self._now:.1f} s: {way}"
            )
        if turn is not None and turn.shift_m != 0.0:
            self.turns["shifted"] += 1
            way = "back" if turn.shift_m < 0 else "forward"
            self._emit(
                "note",
                f"navigator: turn on the spot blocked at t={self._now:.1f} s: "
                f"{abs(turn.shift_m):.1f} m {way} first",
            )
        return turn

    def _revise(self, pose: Pose2D) -> None:
        """Continuous mode, every replan_period_s while a local path is followed.

        A path blocked on the latest cloud is replaced by a new plan at once. A clear path that
        reaches the goal is kept (no re-plan: the robot does not weave between random trees).
        A clear path to the nearest node is replaced only by a plan that ends closer to the
        goal (by PROGRESS_M or more); these periodic plans never count toward max_attempts.
        A robot that has not come STALL_M closer for stall_timeout_s plans at once (and skips);
        one that has not for commit_after_s drives its clear paths to their ends unrevised, as
        stop_and_plan does (`_stuck`), until it has. A committed path is still checked, as
        stop_and_plan's guard checks its path: driven blind, a path planned across a wall's
        unseen shadow reached the wall (fresh course 2038).
        """
        self._next_replan = self._now + self.config.replan_period_s
        progress = self._visit(pose)
        if self._now - progress.stall_since > self.config.stall_timeout_s:
            self._plan(pose, periodic=True)
        elif not self._ahead_clear(pose):
            self._plan_blocked(pose)
        elif self._stuck():
            return
        elif self._local_case == "not_reached":
            moved = math.hypot(pose.x - self._local_from[0], pose.y - self._local_from[1])
            if moved >= REVISE_AFTER_M:
                self._plan(pose, periodic=True, only_if_closer=True)

    def _guard(self, pose: Pose2D) -> None:
        """Stop and plan, every guard_period_s while a path is followed: a path blocked on the
        latest cloud (`_ahead_clear`) is given up and planned again from here (the robot
        stops for planning_time_s, as after every plan); a clear one is followed on."""
        self._next_guard = self._now + self.config.guard_period_s
        if not self._ahead_clear(pose):
            self.local = None
            self._plan_blocked(pose)

    def _plan_blocked(self, pose: Pose2D) -> None:
        """The path ahead is blocked (`_ahead_clear`): count it, say so, plan again at once
        (not counted toward max_attempts)."""
        self.blocked += 1
        self._emit("note", f"navigator: path ahead blocked at t={self._now:.1f} s")
        self._plan(pose, periodic=True)

    def _visit(self, pose: Pose2D) -> _Progress:
        """The current waypoint's visit (a fresh one for a new waypoint), its stall clock
        restarted when the robot at `pose` is STALL_M closer than when it last was."""
        index, goal = self.tracker.target_index, self.tracker.target
        progress = self._progress
        if progress.waypoint != index:
            self._progress = progress = _Progress(waypoint=index, stall_since=self._now)
        distance = math.hypot(goal[0] - pose.x, goal[1] - pose.y)
        if distance < progress.stall_distance - STALL_M:
            progress.stall_distance, progress.stall_since = distance, self._now
        return progress

    def _stuck(self) -> bool:
        """Continuous mode: the robot has not come STALL_M closer for commit_after_s. Fresh
        trees every replan_period_s from where it stands then only turn it to and fro between
        gaps it cannot tell apart (a narrow one seen open and shut from sweep to sweep): it
        commits to each plan instead, at most max_unreached_path_m of a not-reached one, and
        its plans count toward max_attempts (escape_after, skips) as stop_and_plan's do."""
        stalled_s = self._now - self._progress.stall_since
        return self.config.mode == "continuous" and stalled_s > self.config.commit_after_s

    def _spread(self) -> float:
        """How far (m) the goal's place on the map may be off: goal_position_spread times the
        latest estimate's position_std (RTK fixed: 0.02 m; float: 0.3-0.5 m)."""
        return self.config.goal_position_spread * self._position_std

    def _uncertain(self) -> bool:
        """The goal's place on the map may be off by more than fix_wait_spread_m (m)."""
        return self._spread() > self.config.fix_wait_spread_m

    def _restart(self, progress: _Progress, since: float) -> None:
        """The visit counts its attempts and its stall clock afresh from `since` (s)."""
        progress.attempts, progress.best_distance = 0, math.inf
        progress.stall_distance, progress.stall_since = math.inf, since

    def _wait_for_fix(self, index: int, why: str, distance: float) -> bool:
        """Near the goal, before a skip for `why` under an uncertain position (`_uncertain`):
        hold still for up to fix_wait_s, and half the mission's stuck_time_s at most (until
        the position is certain again, at most), once
        per visit, then plan the visit afresh. Beside a wall under RTK float, the map is off by
        the estimate's error and a free goal 0.6 m from the wall lands 0.2 m from it: no way
        to it is safe, but the error moves on within a minute (its correlation time is 30-60
        s). False when it has waited already, waiting is off, the goal is farther than
        goal_check_distance_m (`distance`, m) or the position is certain."""
        progress, config = self._progress, self.config
        if (
            progress.waited
            or config.fix_wait_s <= 0
            or distance > config.goal_check_distance_m
            or not self._uncertain()
        ):
            return False
        # Never as long as the mission's stuck window: a robot held still that long fails.
        wait_s = min(config.fix_wait_s, 0.5 * self.mission.stuck_time_s)
        progress.waited = True
        self._restart(progress, self._now + wait_s)
        self.local = None
        self._resume_at = self._now + wait_s
        self._waiting_fix = True
        wait = {"waypoint": index + 1, "t": round(self._now, 2), "why": why}
        self.fix_waits.append(wait)
        self._set_state(
            State.PAUSE,
            f"waypoint {index + 1}: {why} under an uncertain position: waiting for a better fix",
        )
        self._emit(
            "note",
            f"navigator: waypoint {index + 1}: {why}; the position is uncertain "
            f"(+-{self._position_std:.2f} m): waiting up to {wait_s:g} s for a fix",
            data=dict(wait),
        )
        return True

    def _radius(self) -> float:
        """The obstacle margin (m) of the current visit's plans: rrt.robot_radius, or the
        narrowed one once the wide margin found no way (`_narrow`)."""
        if self._progress.narrow:
            return self.config.narrow_robot_radius_m
        return self.config.rrt.robot_radius

    def _narrow(self, index: int, why: str) -> bool:
        """Narrow the visit's margin instead of skipping for `why` (no progress, no node
        nearer, a stall), once per visit: its attempts and stall clock start over. False when
        narrowed already, or narrowing is off or would widen it."""
        progress, config = self._progress, self.config
        narrow = config.narrow_robot_radius_m
        if progress.narrow or not 0.0 < narrow < config.rrt.robot_radius:
            return False
        progress.narrow = True
        self._restart(progress, self._now)
        self.narrowed.append({"waypoint": index + 1, "t": round(self._now, 2), "why": why})
        self._emit(
            "narrow",
            f"navigator: waypoint {index + 1}: {why}; planning with a {narrow:g} m margin",
            data=dict(self.narrowed[-1]),
        )
        return True

    def _ahead_clear(self, pose: Pose2D) -> bool:
        """Whether the next block_horizon_m of the local path, from the robot, is still clear on
        the latest cloud: no obstacle point within rrt.robot_radius less block_tolerance_m of
        it (within robot_radius of the robot, none nearer than the robot itself is, if less).

        Only obstacles block a path: ground it was planned over and no longer sees (behind what
        the robot drives round, in the blind zone) was seen before. The tolerance keeps a path
        that grazes the planner's margin from being blocked by perception jitter of a few cm
        (three of four blocks on the obstacle course); the horizon keeps what is seen from afar,
        sparsely and from one side, from turning the robot away before it is seen up close. The
        straight final drive (goal_check FINAL) is clear while the robot's footprint sweeps no
        obstacle point to the goal (goal_check.straight_clear)."""
        self.checks += 1
        within = None
        if self.config.mode == "stop_and_plan":  # a guard classifies only what it checks
            within = self.config.block_horizon_m + self._radius() + self.config.guard_context_m
        cloud_map = self.perception.perceive(
            self.cloud, pose, self._radius(), within, self._position_std
        ).cloud_map
        local = self.local
        if self._local_final:  # the straight final drive: judged by the robot's footprint
            return straight_clear(
                cloud_map,
                (pose.x, pose.y),
                self.tracker.target,
                self.mission.precision,
                self.context.geometry.footprint,
                self.config.final_margin_m,
            )
        ahead = cut_at(
            np.vstack([[pose.x, pose.y], local.waypoints[local.target_index :]]),
            self.config.block_horizon_m,
        )
        pieces = zip(ahead[:-1], ahead[1:], strict=True)
        samples = np.vstack([ahead[:1]] + [cloud_map.segment_samples(a, b) for a, b in pieces])
        clearance = cloud_map.clearance(samples)
        radius = self._radius()
        limit = radius - self.config.block_tolerance_m
        near = np.hypot(samples[:, 0] - pose.x, samples[:, 1] - pose.y) < radius
        allowed = np.where(near, min(limit, float(clearance[0])), limit)
        return bool(np.all(clearance >= allowed))

    def _plan(self, pose: Pose2D, periodic: bool = False, only_if_closer: bool = False) -> None:
        """Classify + plan toward the current waypoint; set the local path or skip the waypoint.

        periodic: a continuous-mode revision (not counted toward max_attempts); only_if_closer:
        keep the current path unless the new plan reaches the goal or ends closer to it.
        """
        index = self.tracker.target_index
        goal = self.tracker.target
        progress = self._visit(pose)
        distance = math.hypot(goal[0] - pose.x, goal[1] - pose.y)
        if not periodic:
            if distance < progress.best_distance - PROGRESS_M:
                progress.best_distance, progress.attempts = distance, 0
            progress.attempts += 1
        perception = self.perception.perceive(
            self.cloud, pose, self._radius(), position_std=self._position_std
        )
        record = self._run_planner(pose, goal, index, perception)
        if not periodic:
            progress.looked_from.append((pose.x, pose.y))
        if self.config.mode == "continuous" and not only_if_closer:
            record = self._keep_side(record, pose, goal, index, perception)
        side = path_side(record.path, (pose.x, pose.y), goal, SIDE_MIN_M)
        if record.case == "reached":
            progress.attempts = 0  # a whole path to the goal is progress
        # The clouds and the tree travel with the event only: observers keep what they need.
        self.plans.append(
            dataclasses.replace(record, result=None, traversable=None, obstacles=None)
        )
        self._emit("plan", f"navigator: plan to waypoint {index + 1}: {record.case}", data=record)
        self.cases[record.case] += 1
        self._next_replan = self._now + self.config.replan_period_s
        stalled_s = self._now - progress.stall_since
        stalled = stalled_s > self.config.stall_timeout_s
        if only_if_closer and not stalled and not self._better(record, side, pose, goal):
            return  # no better than the path being followed
        if record.case == "unreachable":
            why = "goal inside an obstacle"
        elif len(record.path) < 2:
            why = "no tree node nearer the goal than the robot"
        elif progress.attempts > self.config.max_attempts:
            why = f"no progress after {progress.attempts} plans"
        elif stalled:
            why = f"not {STALL_M:g} m closer in {stalled_s:.0f} s"
        else:
            why = ""
        if why and why != "goal inside an obstacle" and self._narrow(index, why):
            self._plan(pose)  # again at once, through the gaps the wide margin closed
            return
        if why and self._wait_for_fix(index, why, distance):
            return
        if why:
            self._skip(index, why)
            return
        # A path shorter than twice path_precision_m is driven at least half way: reached
        # within the full precision, a 0.45 m approach was over after 0.1 m, and five of them
        # in 1.3 s, 0.8 m from a goal beside a wall, were a skip for "no progress" (fresh
        # course 3033, continuous).
        precision = min(self.config.path_precision_m, 0.5 * float(arc_lengths(record.path)[-1]))
        self.local = WaypointTracker(
            record.path[1:],
            (pose.x, pose.y),
            max(precision, 0.05),
            advance_when_passed=True,
        )
        if hasattr(self.controller, "set_path"):  # pure pursuit: the local path, not the route
            self.controller.set_path(np.asarray(record.path, dtype=float))
        self._local_for = index
        self._local_serial += 1
        self._local_case = record.case
        self._local_final = record.goal_kind == FINAL
        self._local_from = (pose.x, pose.y)
        if self.config.mode == "continuous" and side != 0:
            self.side_switches += progress.side == -side
            progress.side = side
        self._escaping = record.start_clearance < self._radius()
        if self.config.mode == "stop_and_plan":
            self._resume_at = self._now + self.config.planning_time_s
            guard = self.config.guard_period_s
            self._next_guard = self._resume_at + guard if guard > 0 else math.inf
            self._set_state(State.PAUSE, f"planned to waypoint {index + 1} ({record.case})")
        else:
            self._set_state(State.FOLLOW, f"waypoint {index + 1} ({record.case})")

    def _better(self, record: PlanRecord, side: int, pose: Pose2D, goal) -> bool:
        """Continuous mode: whether a new plan should replace the clear not-reached path being
        followed (the path is kept while it stays clear: hysteresis). Compared by cost to the
        goal (local_paths.cost_to_goal, the rest of the path from the robot for the old one): a
        plan that reaches the goal must cost at most REACHED_SLACK times the old path's (whose
        cost is a lower bound); a not-reached one must end PROGRESS_M closer to the goal; one on
        the other side of the detour must also be side_switch_gain cheaper."""
        local = self.local
        if record.case == "unreachable" or len(record.path) < 2:
            return True  # skipped in _plan
        ahead = np.vstack([[pose.x, pose.y], local.waypoints[local.target_index :]])
        old_cost, new_cost = cost_to_goal(ahead, goal), cost_to_goal(record.path, goal)
        if record.case == "reached":
            if new_cost > REACHED_SLACK * old_cost:
                return False
        else:
            ends = [local.waypoints[-1], record.path[-1]]
            old, new = (math.hypot(end[0] - goal[0], end[1] - goal[1]) for end in ends)
            if new > old - PROGRESS_M:
                return False
        if self.config.side_tries == 0 or side * self._progress.side >= 0:
            return True
        return new_cost < (1.0 - self.config.side_switch_gain) * old_cost

    def _keep_side(
        self,
        record: PlanRecord,
        pose: Pose2D,
        goal: tuple[float, float],
        index: int,
        perception: Perception,
    ) -> PlanRecord:
        """A plan on the side of the line robot -> goal the visit's detour takes, in place of
        `record` when that passes on the other side: the first of up to side_tries plans (their
        own random streams, the same sweep) on this side, unless `record` is side_switch_gain
        shorter to the goal. Their compute time is the returned record's."""
        config, committed = self.config, self._progress.side
        start = (pose.x, pose.y)
        if not config.side_tries or not committed or record.case == "unreachable":
            return record
        if path_side(record.path, start, goal, SIDE_MIN_M) != -committed:
            return record
        spent = record.plan_time_s
        for attempt in range(1, config.side_tries + 1):
            self.side_plans += 1
            other = self._run_planner(pose, goal, index, perception, attempt)
            spent += other.plan_time_s
            if (
                len(other.path) >= 2
                and path_side(other.path, start, goal, SIDE_MIN_M) != -committed
            ):
                shorter = 1.0 - config.side_switch_gain
                if cost_to_goal(record.path, goal) >= shorter * cost_to_goal(other.path, goal):
                    record = other
                break
        return dataclasses.replace(record, plan_time_s=spent)

    def _skip(self, index: int, why: str) -> None:
        self.tracker.target_index += 1
        skip = {"waypoint": index + 1, "t": round(self._now, 2), "why": why}
        self.skips.append(skip)
        self._emit("skip", f"waypoint {index + 1}: {why}", data=dict(skip))
        self.local = None
        self._set_state(State.PLAN, f"skipped waypoint {index + 1}: {why}")

    def _run_planner(
        self,
        pose: Pose2D,
        goal: tuple[float, float],
        index: int,
        perception: Perception,
        attempt: int = 0,
    ) -> PlanRecord:
        """One plan; attempt > 0: another random tree for the same plan (`_keep_side`)."""
        config = self.config
        cloud_map = perception.cloud_map
        start = (pose.x, pose.y)
        began = time.perf_counter()
        seed = self.context.scenario.seed
        stream = [seed, _PLAN_STREAM, len(self.plans)] + ([attempt] if attempt else [])
        rng = np.random.default_rng(stream)
        # A goal in the margin: near it, a clear point within the precision; from afar, the
        # clear point nearest it (reaching that is not reaching the goal: look again there).
        choice = choose_goal(
            cloud_map,
            start,
            goal,
            self.mission.precision,
            config.goal_check_distance_m,
            final_distance_m=config.final_approach_m,
            footprint=self.context.geometry.footprint,
            final_margin_m=config.final_margin_m,
            viewed_from=np.array(self._progress.viewed_from, dtype=float).reshape(-1, 2),
            views_apart=config.goal_views_apart,
            spread_m=self._spread(),
        )
        if not attempt and choice.unseen:  # a look that saw no ground at the goal
            self._progress.viewed_from.append(start)
        target = choice.point if choice.kind in (APPROACH, SUBSTITUTE) else goal
        result = plan_rrt_on_map(start, target, cloud_map, rng, config.rrt)
        escape = self._progress.attempts >= config.escape_after
        committed = self._stuck()
        looked = np.array(self._progress.looked_from, dtype=float).reshape(-1, 2)
        case, path = local_path(result, start, target, cloud_map, config, escape, committed, looked)
        if case == "not_reached" and len(path) < 2 and not escape:
            # No node nearer the goal than the robot (it faces what hides the goal): a way out
            # of the pocket now, rather than a skip.
            case, path = local_path(
                result, start, target, cloud_map, config, True, committed, looked
            )
        limit = config.max_reached_path_m
        cut = (
            case == "reached"
            and config.mode == "stop_and_plan"
            and limit > 0
            and arc_lengths(path)[-1] > limit + config.path_spacing_m
        )
        if cut:  # stop and look again on the way (max_reached_path_m)
            path = cut_at(path, limit)
        if choice.kind == FINAL:  # the last decimetres, straight (goal_check)
            case, path = "reached", np.vstack([start, np.asarray(goal, dtype=float)])
        elif choice.kind == APPROACH and case == "reached":
            case = "not_reached"
        elif choice.kind == SUBSTITUTE and case == "reached" and not cut:
            # The last few decimetres straight to the goal itself: its clearance is the robot's
            # (`goal_check`), only not the planner's margin.
            path = np.vstack([path, np.asarray(goal, dtype=float)[None]])
        plan_time = perception.map_time_s + time.perf_counter() - began
        return PlanRecord(
            t=self._now,
            waypoint=index,
            case=case,
            nodes=result.nodes_used,
            plan_time_s=plan_time,
            classify_time_s=perception.classify_time_s,
            start=start,
            goal=goal,
            path=path,
            start_clearance=result.start_clearance,
            goal_kind=choice.kind,
            result=result,
            traversable=perception.traversable,
            obstacles=perception.obstacles,
        )

    # --- the outcome ------------------------------------------------------------------------
    def outcome(self) -> dict[str, Any]:
        """The waypoint figures (reached: not counting the skipped) and the navigator's."""
        plan_times = [plan.plan_time_s for plan in self.plans]
        classify_times = [plan.classify_time_s for plan in self.plans]
        figures = super().outcome()
        figures.update(
            {
                "plans": len(self.plans),
                "cases": dict(self.cases),
                "waypoints_skipped": len(self.skips),
                "skips": list(self.skips),
                "waypoints_reached": int(self.tracker.target_index) - len(self.skips),
                "plan_time_mean_s": _mean(plan_times),
                "plan_time_median_s": float(np.median(plan_times)) if plan_times else None,
                "classify_time_mean_s": _mean(classify_times),
                "classify_time_median_s": (
                    float(np.median(classify_times)) if classify_times else None
                ),
                "lidar_sweeps": self.sweeps,
                "path_checks": self.checks,
                "paths_blocked": self.blocked,
                "side_plans": self.side_plans,
                "narrowed": list(self.narrowed),
                "fix_waits": list(self.fix_waits),
                "side_switches": self.side_switches,
                "turns": dict(self.turns),
                "mode": self.config.mode,
                "classifier": self.config.classifier,
            }
        )
        return figures


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None
