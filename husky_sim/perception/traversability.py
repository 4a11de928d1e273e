"""The traversability service: one LiDAR cloud in, a traversable mask and probabilities out.

The thesis' service contract (one cloud in, two clouds out): `classify` scores every point of a
cloud and returns the traversable and the obstacle clouds with the probabilities (it unpacks as
that triple); `split_world` gives the two clouds in the world frame instead (through the sensor
pose of the cloud, at its stamp). Three interchangeable backends:

    "cnn"           the trained sparse CNN (`assets/models/traversability.pt` by default), a
                    point is traversable when its probability reaches the model's threshold
    "geometric"     the height-step / slope baseline (probabilities 0 or 1)
    "ground_truth"  the simulator's labels carried by the cloud (field `traversable`)

Points with a NaN or infinite coordinate are dropped before classification and counted; they
are in neither output cloud (mask False, probability 0). An empty (or all-NaN) cloud gives
empty outputs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from husky_sim.errors import InputError
from husky_sim.perception.geometric import GeometricClassifier
from husky_sim.perception.voxels import points_xyz
from husky_sim.resources import assets_dir

DEFAULT_MODEL = assets_dir() / "models" / "traversability.pt"
BACKENDS: tuple[str, ...] = ("cnn", "geometric", "ground_truth")


@dataclass(frozen=True)
class Classification:
    """Per-point result over the input cloud's rows (N = all input points, dropped included).

    traversable_mask: bool (N,); probabilities: float32 (N,) traversable probability;
    valid: bool (N,) finite input points (the others were dropped); time_s: wall time (s);
    traversable_points, obstacle_points: the two output clouds, (M, 3) float64 xyz in the
    input's frame, finite points only. Unpacks as the thesis' service answer:

        traversable, obstacles, probabilities = classifier.classify(points)
    """

    traversable_mask: np.ndarray
    probabilities: np.ndarray
    time_s: float
    valid: np.ndarray
    traversable_points: np.ndarray
    obstacle_points: np.ndarray

    def __iter__(self):
        return iter((self.traversable_points, self.obstacle_points, self.probabilities))

    @property
    def dropped(self) -> int:
        """Number of input points dropped for non-finite coordinates."""
        return int(self.valid.size - np.count_nonzero(self.valid))


class TraversabilityClassifier:
    """Classify LiDAR clouds with one backend; see the module docstring.

    model_path: CNN checkpoint (default the shipped model); threshold: decision threshold on the
    CNN probability (default the one stored with the model, chosen by best validation F1);
    threads: torch intra-op threads. Default 1: on the 2-core development machine with other
    work running, 2 threads took ~990 ms per 1024x128 scan against ~48 ms for 1 (measured).
    """

    def __init__(
        self,
        model_path: str | Path | None = None,
        backend: str = "cnn",
        threshold: float | None = None,
        threads: int = 1,
    ) -> None:
        if backend not in BACKENDS:
            raise InputError(f"backend: expected one of {', '.join(BACKENDS)}, got {backend!r}")
        if threshold is not None and not 0.0 <= threshold <= 1.0:
            raise InputError(f"threshold: expected a number in [0, 1], got {threshold}")
        self.backend = backend
        self.network = None
        self.metadata: dict = {}
        self.geometric = GeometricClassifier() if backend == "geometric" else None
        self.threshold = 0.5 if threshold is None else float(threshold)
        if backend == "cnn":
            import torch

            from husky_sim.perception.network import load_network

            torch.set_num_threads(threads)
            self.network, self.metadata = load_network(
                DEFAULT_MODEL if model_path is None else model_path
            )
            if threshold is None:
                self.threshold = float(self.metadata.get("threshold", 0.5))

    def classify(self, cloud) -> Classification:
        """Score every point of `cloud` (a PointCloud, a structured point array or (N, 3) xyz,
        metres, sensor frame)."""
        points = getattr(cloud, "points", cloud)
        xyz = points_xyz(points)
        started = time.perf_counter()
        valid = np.isfinite(xyz).all(axis=1)
        if not valid.any():  # empty, or nothing finite: empty outputs (the service never crashes)
            empty = np.zeros(xyz.shape[0], dtype=bool)
            none = np.zeros((0, 3))
            return Classification(
                empty, np.zeros(xyz.shape[0], np.float32), 0.0, valid, none, none.copy()
            )
        all_valid = bool(valid.all())  # the usual case: no copy, no scatter back
        kept = xyz if all_valid else xyz[valid]
        if self.backend == "ground_truth":
            names = getattr(points, "dtype", np.dtype(float)).names or ()
            if "traversable" not in names:
                raise InputError("cloud: the ground_truth backend needs a `traversable` field")
            scores = np.asarray(points["traversable"])[valid].astype(np.float32)
            decided = scores >= 0.5
        elif self.backend == "geometric":
            decided = self.geometric.traversable(kept)
            scores = decided.astype(np.float32)
        else:
            scores = self.network.classify(kept)
            decided = scores >= self.threshold
        if all_valid:
            probabilities, mask = scores, decided
        else:
            probabilities = np.zeros(xyz.shape[0], dtype=np.float32)
            probabilities[valid] = scores
            mask = np.zeros(xyz.shape[0], dtype=bool)
            mask[valid] = decided
        return Classification(
            mask,
            probabilities,
            time.perf_counter() - started,
            valid,
            kept[decided].astype(np.float64),
            kept[~decided].astype(np.float64),
        )

    @staticmethod
    def split_world(cloud, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(traversable, obstacle) point arrays (M, 3) float64 in the world frame.

        `cloud` is a PointCloud (its sensor pose at the stamp maps sensor to world); `mask` is
        a Classification's traversable_mask or any bool (N,). Non-finite points are left out.
        """
        if not hasattr(cloud, "sensor_rotation"):
            raise InputError("cloud: split_world needs a PointCloud with its sensor pose")
        xyz = points_xyz(cloud.points).astype(np.float64)
        mask = np.asarray(mask, dtype=bool).reshape(-1)
        if mask.shape[0] != xyz.shape[0]:
            raise InputError(f"mask: expected {xyz.shape[0]} entries, got {mask.shape[0]}")
        valid = np.isfinite(xyz).all(axis=1)
        world = xyz @ np.asarray(cloud.sensor_rotation).T + np.asarray(cloud.sensor_position)
        return world[valid & mask], world[valid & ~mask]
