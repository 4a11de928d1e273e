"""The graded margin: a gap the 1 m planner margin closes is driven through with the narrowed
one, instead of the waypoint being skipped; the skip stays when narrowing is off."""

import husky_sim


def _gap_scenario(**navigator) -> dict:
    """A wall across the whole world at x = 0 with one 1.5 m gap at y = 0; goal beyond it."""
    walls = [
        {"type": "wall", "pos": [0.0, side * 6.75], "yaw": 90, "size": [12.0, 0.3, 1.5]}
        for side in (-1, 1)
    ]
    return {
        "name": "narrow_gap",
        # Five plans along the wall (~85 s), narrowed, then through: 224 s on this seed, where a
        # re-plan at the gap's mouth (approached at an angle) backs off 6 m to line up with it.
        "duration": 260,
        "world": {"size": [24, 24], "obstacles": walls},
        "start": {"x": -5.0, "y": 0.0, "yaw": 0},
        "mission": {"route": {"waypoints_xy": [[4.0, 0.0]]}, "precision": 0.5},
        "navigator": {"classifier": "ground_truth", **navigator},
    }


def test_the_narrowed_margin_takes_the_robot_through_a_1_5_m_gap():
    metrics = husky_sim.run(_gap_scenario()).metrics
    assert metrics.waypoints_reached == 1 and metrics.waypoints_skipped == 0
    assert metrics.collisions == 0 and metrics.success
    assert [visit["waypoint"] for visit in metrics.narrowed] == [1]
    assert 0.1 < metrics.min_clearance_m < 0.6  # through the gap, not round the wall


def test_without_narrowing_the_gap_is_a_false_skip():
    metrics = husky_sim.run(_gap_scenario(narrow_robot_radius_m=0.0)).metrics
    assert metrics.waypoints_skipped == 1 and metrics.false_skips == 1
    assert not metrics.narrowed and not metrics.success
