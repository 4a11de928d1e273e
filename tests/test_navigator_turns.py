"""The navigator's turns on the spot: checked against the map before they are made (a shift
first when the body's corner would swing into something), and made before every target more
than turn_in_place_narrow off on a visit with the narrowed margin."""

import math

import numpy as np
from test_navigator_policy import LabelClassifier, SyntheticWorld, context, drive
from test_outcomes import scenario

import husky_sim
from husky_sim.navigation.navigator import NavigatorPolicy
from husky_sim.types import Pose2D


def _wall_end(**navigator) -> dict:
    """The robot faces north with a wall's end 5.5 cm behind its back: the first target, round
    the end to the goal south of the wall, lies east, a turn of about 90 degrees."""
    wall = {"type": "wall", "pos": [-8.0, -0.70], "yaw": 0, "size": [4.0, 0.3, 1.5]}
    mapping = dict(scenario([[-6.0, -5.0]], [wall], **navigator), duration=60)
    mapping["start"]["yaw"] = 90
    return mapping


def test_a_turn_that_would_swing_the_back_into_a_walls_end_is_made_after_a_shift_forward():
    result = husky_sim.run(_wall_end())
    metrics = result.metrics
    assert metrics.success and metrics.collisions == 0 and metrics.waypoints_reached == 1
    assert metrics.turns["checked"] >= 1 and metrics.turns["shifted"] >= 1
    assert metrics.turns["blocked"] == 0
    notes = [event.text for event in result.events if "turn on the spot blocked" in event.text]
    assert notes and notes[0].endswith("m forward first")
    # The first moves are straight ahead, at v_min, before any turn.
    moving = result.trajectory[np.abs(result.trajectory["v_cmd"]) > 0]
    assert moving["v_cmd"][0] > 0 and moving["w_cmd"][0] == 0.0
    assert metrics.min_clearance_m >= 0.05


def test_unchecked_the_same_turn_hits_the_wall():
    metrics = husky_sim.run(_wall_end(turn_check=False)).metrics
    assert metrics.collisions == 1 and not metrics.success
    assert metrics.reason.startswith("collision with wall")
    assert metrics.turns == {"checked": 0, "shifted": 0, "blocked": 0}


class NarrowedNavigator(NavigatorPolicy):
    """A navigator whose every visit is planned with the narrowed margin."""

    def _visit(self, pose: Pose2D):
        progress = super()._visit(pose)
        progress.narrow = True
        return progress


def _first_move(policy) -> tuple[float, float]:
    """The first non-zero command on the way to a goal 31 degrees to the left, empty world."""
    policy.reset(context([(5.0, 3.0)], navigator={"mode": "continuous"}))
    run = drive(policy, SyntheticWorld(np.zeros((0, 3))), Pose2D(0.0, 0.0, 0.0), 20.0)
    twist = next(twist for twist in run.twists if twist.v != 0.0 or twist.w != 0.0)
    return twist.v, twist.w


def test_a_narrowed_visit_turns_on_the_spot_to_a_target_the_wide_one_arcs_to():
    v, w = _first_move(NavigatorPolicy(LabelClassifier()))
    assert v > 0.0  # 31 deg < turn_in_place (60 deg): an arc
    v, w = _first_move(NarrowedNavigator(LabelClassifier()))
    assert v == 0.0 and w > 0.0  # 31 deg > turn_in_place_narrow (15 deg): on the spot
    assert math.isclose(w, 0.35)
