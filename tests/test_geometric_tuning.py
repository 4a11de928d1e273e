"""Tuning the geometric baseline: coordinate ascent finds the threshold the labels imply."""

from __future__ import annotations

import numpy as np

from husky_sim.perception.dataset import Scan
from husky_sim.perception.geometric import GeometricConfig
from husky_sim.perception.geometric_tuning import geometric_f1, tune_geometric
from tests.test_geometric import box_surface, ground_patch


def _scan(generator: np.random.Generator) -> Scan:
    """Ground, and four 0.12 m high, 0.3 m wide curbs labelled not traversable: lower than the
    default 0.15 m step, so the default baseline calls them traversable."""
    ground = ground_patch(generator)
    curbs = [box_surface((-4.0 + 2.5 * k, 0.5), (6.0, 0.3, 0.12), 0.05) for k in range(4)]
    curbs = [curb + generator.normal(0, 0.005, curb.shape) for curb in curbs]
    traversable = np.concatenate(
        [np.ones(len(ground), bool)] + [np.zeros(len(curb), bool) for curb in curbs]
    )
    xyz = np.concatenate([ground, *curbs]).astype(np.float32)
    return Scan(0, xyz, traversable, np.zeros(len(xyz), np.int16))


def test_tuning_raises_f1_by_tightening_the_thresholds_the_labels_imply():
    scans = [_scan(np.random.default_rng(seed)) for seed in range(2)]
    start = GeometricConfig()
    before = geometric_f1(scans, start).f1
    config, counts, trail = tune_geometric(scans, start)
    assert counts.f1 > before + 0.01
    # Only a step or a slope allowance below the curbs' 0.12 m can see them.
    allowance = np.tan(config.max_slope) * config.cell_size + config.slope_margin
    assert config.step_threshold < 0.12 or allowance < 0.12
    assert trail[0] == {"change": "start", "f1": before}
    assert [step["f1"] for step in trail] == sorted(step["f1"] for step in trail)
    # Deterministic: the same scans give the same config.
    assert tune_geometric(scans, start)[0] == config


def test_a_config_already_best_is_kept():
    scans = [_scan(np.random.default_rng(3))]
    config, _, _ = tune_geometric(scans)
    again, _, trail = tune_geometric(scans, config)
    assert again == config and len(trail) == 1
