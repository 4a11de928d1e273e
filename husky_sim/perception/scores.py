"""Scores of a binary traversability classifier: the traversable class is the positive one.

Precision, recall, F1 and IoU are those of the traversable class; accuracy counts both classes.
Counts add up, so a dataset is scored by summing per-scan `ConfusionCounts`. A ratio whose
denominator is zero is 1.0 when there was nothing traversable to find and nothing claimed
traversable (tp = fp = fn = 0), else 0.0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from husky_sim.errors import InputError


@dataclass(frozen=True)
class ConfusionCounts:
    """Point counts of the traversable (positive) class against the truth."""

    true_positive: int = 0
    false_positive: int = 0
    false_negative: int = 0
    true_negative: int = 0

    @classmethod
    def from_predictions(cls, predicted: np.ndarray, truth: np.ndarray) -> ConfusionCounts:
        """Counts of boolean (N,) predictions against boolean (N,) truth."""
        predicted, truth = _booleans(predicted, truth)
        true_positive = int(np.count_nonzero(predicted & truth))
        false_positive = int(np.count_nonzero(predicted & ~truth))
        false_negative = int(np.count_nonzero(~predicted & truth))
        true_negative = int(predicted.shape[0]) - true_positive - false_positive - false_negative
        return cls(true_positive, false_positive, false_negative, true_negative)

    def __add__(self, other: ConfusionCounts) -> ConfusionCounts:
        return ConfusionCounts(
            self.true_positive + other.true_positive,
            self.false_positive + other.false_positive,
            self.false_negative + other.false_negative,
            self.true_negative + other.true_negative,
        )

    @property
    def total(self) -> int:
        return self.true_positive + self.false_positive + self.false_negative + self.true_negative

    def _ratio(self, numerator: int, denominator: int) -> float:
        if denominator == 0:
            nothing = self.true_positive + self.false_positive + self.false_negative == 0
            return 1.0 if nothing else 0.0
        return numerator / denominator

    @property
    def precision(self) -> float:
        return self._ratio(self.true_positive, self.true_positive + self.false_positive)

    @property
    def recall(self) -> float:
        return self._ratio(self.true_positive, self.true_positive + self.false_negative)

    @property
    def f1(self) -> float:
        errors = self.false_positive + self.false_negative
        return self._ratio(2 * self.true_positive, 2 * self.true_positive + errors)

    @property
    def iou(self) -> float:
        errors = self.false_positive + self.false_negative
        return self._ratio(self.true_positive, self.true_positive + errors)

    @property
    def accuracy(self) -> float:
        if self.total == 0:
            return 1.0
        return (self.true_positive + self.true_negative) / self.total

    def as_dict(self) -> dict[str, float | int]:
        """Counts and scores, JSON-ready."""
        return {
            "precision": self.precision,
            "recall": self.recall,
            "f1": self.f1,
            "iou": self.iou,
            "accuracy": self.accuracy,
            "true_positive": self.true_positive,
            "false_positive": self.false_positive,
            "false_negative": self.false_negative,
            "true_negative": self.true_negative,
        }


def _booleans(first: np.ndarray, second: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    first = np.asarray(first).reshape(-1).astype(bool)
    second = np.asarray(second).reshape(-1).astype(bool)
    if first.shape != second.shape:
        raise InputError(f"truth: expected {first.shape[0]} labels, got {second.shape[0]}")
    return first, second


def score(probabilities: np.ndarray, truth: np.ndarray, threshold: float) -> ConfusionCounts:
    """Counts of `probabilities >= threshold` (traversable) against boolean truth."""
    probabilities = np.asarray(probabilities).reshape(-1)
    return ConfusionCounts.from_predictions(probabilities >= threshold, truth)


def best_f1_threshold(
    probabilities: np.ndarray, truth: np.ndarray
) -> tuple[float, ConfusionCounts]:
    """The decision threshold with the highest F1 (as TeNeXt chose 0.4863), and its counts.

    Exact over every distinct probability: a point is traversable when its probability is at
    least the threshold. The threshold returned lies midway between the chosen probability and
    the next lower one (the widest margin that separates the same points). Ties go to the higher
    threshold. With no traversable point at all, the threshold is just above the highest
    probability (predict nothing: F1 1 by the module's convention).
    """
    probabilities = np.asarray(probabilities, dtype=np.float64).reshape(-1)
    truth = np.asarray(truth).reshape(-1).astype(bool)
    if probabilities.shape != truth.shape:
        raise InputError(f"truth: expected {probabilities.shape[0]} labels, got {truth.shape[0]}")
    if not np.isfinite(probabilities).all():
        raise InputError("probabilities: NaN or infinite values")
    if probabilities.size == 0:
        return 0.5, ConfusionCounts()
    positives = int(np.count_nonzero(truth))
    order = np.argsort(-probabilities, kind="stable")
    ranked, hits = probabilities[order], truth[order]
    if positives == 0:
        threshold = float(np.nextafter(ranked[0], np.inf))
        return threshold, score(probabilities, truth, threshold)
    # Candidate k predicts every point down to the end of the k-th run of equal probabilities.
    ends = np.flatnonzero(np.append(ranked[1:] != ranked[:-1], True))
    true_positive = np.cumsum(hits)[ends]
    false_positive = ends + 1 - true_positive
    false_negative = positives - true_positive
    f1 = 2 * true_positive / (2 * true_positive + false_positive + false_negative)
    end = int(ends[int(np.argmax(f1))])
    threshold = float(ranked[end])
    if end + 1 < ranked.size:
        midpoint = 0.5 * (ranked[end] + ranked[end + 1])
        if ranked[end + 1] < midpoint <= ranked[end]:  # false only where rounding collapses it
            threshold = float(midpoint)
    return threshold, score(probabilities, truth, threshold)
