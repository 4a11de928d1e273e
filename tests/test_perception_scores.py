"""Traversability scores and the best-F1 threshold search."""

from __future__ import annotations

import numpy as np
import pytest

from husky_sim.errors import InputError
from husky_sim.perception.scores import ConfusionCounts, best_f1_threshold, score


def test_counts_and_scores_by_hand() -> None:
    predicted = np.array([1, 1, 1, 0, 0, 0, 1, 0], dtype=bool)
    truth = np.array([1, 1, 0, 1, 0, 0, 1, 0], dtype=bool)
    counts = ConfusionCounts.from_predictions(predicted, truth)
    assert counts == ConfusionCounts(3, 1, 1, 3)
    assert counts.precision == pytest.approx(0.75)
    assert counts.recall == pytest.approx(0.75)
    assert counts.f1 == pytest.approx(0.75)
    assert counts.iou == pytest.approx(3 / 5)
    assert counts.accuracy == pytest.approx(6 / 8)
    assert set(counts.as_dict()) >= {"precision", "recall", "f1", "iou", "accuracy"}


def test_counts_add_up_over_scans() -> None:
    generator = np.random.default_rng(0)
    predicted = generator.random(1000) > 0.4
    truth = generator.random(1000) > 0.5
    whole = ConfusionCounts.from_predictions(predicted, truth)
    parts = ConfusionCounts.from_predictions(predicted[:300], truth[:300])
    parts = parts + ConfusionCounts.from_predictions(predicted[300:], truth[300:])
    assert parts == whole
    assert whole.total == 1000


def test_zero_denominators() -> None:
    nothing = ConfusionCounts(0, 0, 0, 5)  # no traversable truth, none predicted
    assert nothing.precision == nothing.recall == nothing.f1 == nothing.iou == 1.0
    missed = ConfusionCounts(0, 0, 4, 1)  # predicted nothing, missed four
    assert missed.precision == 0.0 and missed.recall == 0.0 and missed.f1 == 0.0
    assert ConfusionCounts().accuracy == 1.0


def test_best_threshold_matches_a_brute_force_search() -> None:
    generator = np.random.default_rng(1)
    truth = generator.random(400) > 0.4
    probabilities = np.clip(0.5 * truth + generator.normal(0.25, 0.2, 400), 0, 1)
    probabilities = np.round(probabilities, 2)  # ties
    threshold, counts = best_f1_threshold(probabilities, truth)
    brute = max(score(probabilities, truth, value).f1 for value in np.unique(probabilities))
    assert counts.f1 == pytest.approx(brute)
    assert counts == score(probabilities, truth, threshold)
    # The threshold sits strictly between two observed probabilities (or at the lowest one).
    assert not np.any(probabilities == threshold) or threshold == probabilities.min()


def test_best_threshold_separable_and_degenerate_cases() -> None:
    probabilities = np.array([0.1, 0.2, 0.3, 0.7, 0.8, 0.9])
    truth = np.array([0, 0, 0, 1, 1, 1], dtype=bool)
    threshold, counts = best_f1_threshold(probabilities, truth)
    assert threshold == pytest.approx(0.5) and counts.f1 == 1.0
    threshold, counts = best_f1_threshold(probabilities, np.zeros(6, dtype=bool))
    assert threshold > 0.9 and counts.false_positive == 0 and counts.f1 == 1.0
    threshold, counts = best_f1_threshold(probabilities, np.ones(6, dtype=bool))
    assert threshold == pytest.approx(0.1) and counts.recall == 1.0
    assert best_f1_threshold(np.zeros(0), np.zeros(0, dtype=bool))[1].total == 0


def test_bad_inputs_are_input_errors() -> None:
    with pytest.raises(InputError, match="truth"):
        ConfusionCounts.from_predictions(np.ones(3, dtype=bool), np.ones(4, dtype=bool))
    with pytest.raises(InputError, match="probabilities"):
        best_f1_threshold(np.array([0.2, np.nan]), np.array([True, False]))
