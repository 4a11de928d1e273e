"""Training the traversability network on a generated dataset, on the CPU.

Worlds, not scans, are split into train / validation / test (`split_worlds`): no world lends
scans to two splits, so the test scores are those of places the network never saw. The loss is
per-point binary cross-entropy (or focal loss) on the traversable class, minimised by AdamW with
a cosine learning-rate schedule; batches are drawn with a seeded torch.Generator and the network
is initialised from it, so a run is reproducible for its seed (up to float summation order).
After training, the decision threshold is the one with the best F1 on the validation split, as
TeNeXt chose 0.4863; the test split is scored at that threshold, for the network and for the
geometric baseline.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as functional

from husky_sim.config import constrained
from husky_sim.errors import InputError
from husky_sim.perception.dataset import Scan, iter_scans, read_manifest
from husky_sim.perception.geometric import TUNED_GEOMETRIC, GeometricClassifier
from husky_sim.perception.network import NetworkConfig, TraversabilityNetwork, save_network
from husky_sim.perception.scores import ConfusionCounts, best_f1_threshold, score
from husky_sim.perception.voxels import FEATURE_CHOICES, Voxelization
from husky_sim.progress import progress_bar
from husky_sim.sim.semantics import CLASS_IDS

LOSSES: tuple[str, ...] = ("bce", "focal")


@dataclass(frozen=True)
class TrainingConfig:
    """Optimisation settings; `max_minutes` stops a run early (wall clock) whatever `epochs`."""

    epochs: int = constrained(20, positive=True)
    seed: int = constrained(0, nonnegative=True)
    feature: str = constrained("occupancy", choices=FEATURE_CHOICES)
    loss: str = constrained("bce", choices=LOSSES)
    focal_gamma: float = constrained(2.0, nonnegative=True)
    # Loss weight of points on rocks and boxes: small obstacles whose tops look like terrain
    # bumps at 0.2 m voxels, rare in the data (~1 % of points) and the ones a robot drives into.
    small_obstacle_weight: float = constrained(1.0, positive=True)
    learning_rate: float = constrained(2e-3, positive=True)
    weight_decay: float = constrained(0.01, nonnegative=True)
    scans_per_step: int = constrained(2, positive=True)
    validation_fraction: float = constrained(0.1, min=0.0, max=0.5)
    test_fraction: float = constrained(0.1, min=0.0, max=0.5)
    max_minutes: float = constrained(30.0, positive=True)
    threads: int = constrained(1, positive=True)  # torch threads; 2 thrash on a busy 2-core box
    point_head: bool = False  # NetworkConfig.point_head: score points, not voxels
    # Every scan weighs the same in a batch's loss, whatever its point count: a VLP-16 sweep
    # (16k points) as much as an HDL-64E's (100k), which otherwise drowns it. False: every
    # point weighs the same (the first models).
    balance_scans: bool = False
    network: NetworkConfig = field(default_factory=NetworkConfig)

    def __post_init__(self) -> None:
        if self.feature not in FEATURE_CHOICES:
            raise InputError(
                f"--feature: expected one of {', '.join(FEATURE_CHOICES)}, got {self.feature!r}"
            )
        if self.loss not in LOSSES:
            raise InputError(f"--loss: expected bce or focal, got {self.loss!r}")


@dataclass
class TrainingResult:
    """What a run produced: the network, its threshold, learning curves and scores."""

    network: TraversabilityNetwork
    threshold: float
    splits: dict[str, list[int]]
    history: dict[str, list[float]]
    metrics: dict[str, Any]
    seconds: float


def split_worlds(
    world_seeds: Sequence[int], seed: int, validation_fraction: float, test_fraction: float
) -> dict[str, list[int]]:
    """Partition world seeds into train / validation / test (each non-empty when possible).

    Deterministic for (set of seeds, seed): the seeds are sorted, then permuted by `seed`.
    """
    ordered = sorted(set(int(value) for value in world_seeds))
    if not ordered:
        raise InputError("--data: the dataset holds no worlds")
    permuted = [ordered[i] for i in np.random.default_rng([seed, 7]).permutation(len(ordered))]
    count = len(permuted)
    test = int(round(test_fraction * count))
    validation = int(round(validation_fraction * count))
    if count >= 3:
        test = max(test, 1) if test_fraction > 0 else 0
        validation = max(validation, 1) if validation_fraction > 0 else 0
    train = count - test - validation
    if train < 1:
        raise InputError(f"--data: {count} world(s) cannot fill train, validation and test splits")
    return {
        "train": sorted(permuted[:train]),
        "validation": sorted(permuted[train : train + validation]),
        "test": sorted(permuted[train + validation :]),
    }


@dataclass(frozen=True)
class _Prepared:
    """A scan voxelised once for training: the network input and the per-point truth."""

    voxels: Voxelization
    truth: torch.Tensor  # float32 (N,)
    weight: torch.Tensor  # float32 (N,), per-point loss weight


# Low or small obstacles whose tops look like terrain bumps at 0.2 m voxels.
SMALL_OBSTACLES = ("rock", "box", "curb")


def _prepare(
    network: TraversabilityNetwork,
    scans: Sequence[Scan],
    small_obstacle_weight: float = 1.0,
    balance_scans: bool = False,
) -> list[_Prepared]:
    """Each scan voxelised, with its truth and per-point loss weights: small obstacles
    `small_obstacle_weight`, and with `balance_scans` every scan's weights scaled to sum to
    the mean point count (a batch's weighted mean then weighs its scans alike)."""
    small = np.array([CLASS_IDS[name] for name in SMALL_OBSTACLES if name in CLASS_IDS])
    kept = [scan for scan in scans if scan.xyz.shape[0] > 0]
    mean_points = np.mean([scan.xyz.shape[0] for scan in kept]) if kept else 1.0
    prepared = []
    for scan in kept:
        weight = np.where(np.isin(scan.label, small), small_obstacle_weight, 1.0)
        if balance_scans:
            weight = weight * (mean_points / weight.sum())
        prepared.append(
            _Prepared(
                network.voxelize(scan.xyz),
                torch.from_numpy(scan.traversable.astype(np.float32)),
                torch.from_numpy(weight.astype(np.float32)),
            )
        )
    return prepared


def point_loss(
    logits: torch.Tensor,
    truth: torch.Tensor,
    loss: str,
    gamma: float,
    weight: torch.Tensor | None = None,
) -> torch.Tensor:
    """Mean per-point BCE, or focal loss (1 - p_t)^gamma * BCE, on the traversable class;
    `weight` (N,) weighs the points (a weighted mean)."""
    bce = functional.binary_cross_entropy_with_logits(logits, truth, reduction="none")
    if loss == "focal":
        probability_true = torch.exp(-bce)
        bce = (1.0 - probability_true) ** gamma * bce
    if weight is None:
        return bce.mean()
    return (bce * weight).sum() / weight.sum()


def train_steps(
    network: TraversabilityNetwork,
    prepared: Sequence[_Prepared],
    config: TrainingConfig,
    steps: int,
    generator: torch.Generator,
    optimizer: torch.optim.Optimizer | None = None,
    schedule: Callable[[int], float] | None = None,
    deadline: float = math.inf,
) -> list[float]:
    """Run `steps` optimisation steps on random batches of `prepared`; the loss of each step."""
    if not prepared:
        raise InputError("--data: no scans to train on")
    if optimizer is None:
        optimizer = torch.optim.AdamW(
            network.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay
        )
    network.train()
    losses = []
    batch = min(config.scans_per_step, len(prepared))
    for step in range(steps):
        if time.monotonic() > deadline:
            break
        if schedule is not None:
            for group in optimizer.param_groups:
                group["lr"] = schedule(step)
        chosen = torch.randperm(len(prepared), generator=generator)[:batch].tolist()
        logits = network.point_logits([prepared[index].voxels for index in chosen])
        truth = torch.cat([prepared[index].truth for index in chosen])
        weight = torch.cat([prepared[index].weight for index in chosen])
        loss = point_loss(logits, truth, config.loss, config.focal_gamma, weight)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        losses.append(float(loss.detach()))
    network.eval()
    return losses


def predict(network: TraversabilityNetwork, scans: Sequence[Scan]) -> list[np.ndarray]:
    """Traversable probabilities of every point of every scan (eval mode, no autograd)."""
    network.eval()
    return [network.classify(scan.xyz) for scan in scans]


def evaluate_scans(
    scans: Sequence[Scan],
    network: TraversabilityNetwork | None,
    threshold: float,
    geometric: GeometricClassifier | None = None,
    tuned_geometric: GeometricClassifier | None = None,
) -> dict[str, Any]:
    """Scores of the network (at `threshold`) and of the geometric baselines over `scans`: the
    hand-set one (`geometric`, default GeometricConfig(), the navigator's) and the one tuned on
    training worlds (`tuned_geometric`, default geometric.TUNED_GEOMETRIC).

    Returns {"scans", "points", "cnn": {...}, "geometric": {...}, "geometric_tuned": {...},
    "cnn_ms_median", "geometric_ms_median", "geometric_tuned_ms_median"}; without a network
    the CNN's entries are left out.
    """
    baselines = {
        "geometric": geometric if geometric is not None else GeometricClassifier(),
        "geometric_tuned": tuned_geometric
        if tuned_geometric is not None
        else GeometricClassifier(TUNED_GEOMETRIC),
    }
    cnn_counts, timings = ConfusionCounts(), []
    counts = dict.fromkeys(baselines, ConfusionCounts())
    baseline_timings: dict[str, list[float]] = {name: [] for name in baselines}
    for scan in scans:
        if network is not None:
            start = time.perf_counter()
            probabilities = network.classify(scan.xyz)
            timings.append(1000.0 * (time.perf_counter() - start))
            cnn_counts = cnn_counts + score(probabilities, scan.traversable, threshold)
        for name, baseline in baselines.items():
            start = time.perf_counter()
            flags = baseline.traversable(scan.xyz)
            baseline_timings[name].append(1000.0 * (time.perf_counter() - start))
            counts[name] = counts[name] + ConfusionCounts.from_predictions(flags, scan.traversable)
    result: dict[str, Any] = {
        "scans": len(scans),
        "points": int(sum(scan.xyz.shape[0] for scan in scans)),
    }
    for name in baselines:
        result[name] = counts[name].as_dict()
        result[f"{name}_ms_median"] = float(np.median(baseline_timings[name])) if scans else 0.0
    if network is not None:
        result["cnn"] = cnn_counts.as_dict()
        result["cnn_ms_median"] = float(np.median(timings)) if timings else 0.0
        result["threshold"] = threshold
    return result


def evaluate_by_sensor(
    scans: Sequence[Scan],
    network: TraversabilityNetwork | None,
    threshold: float,
    geometric: GeometricClassifier | None = None,
) -> dict[str, dict[str, Any]]:
    """evaluate_scans per LiDAR model (sorted by name), each result with the range of mount
    heights (m) of its scans as "mount_height_m": [min, max]."""
    groups: dict[str, list[Scan]] = {}
    for scan in scans:
        groups.setdefault(scan.sensor, []).append(scan)
    results = {}
    for name in sorted(groups):
        result = evaluate_scans(groups[name], network, threshold, geometric)
        heights = [scan.mount_height for scan in groups[name]]
        result["mount_height_m"] = [min(heights), max(heights)]
        results[name] = result
    return results


def train(
    data_dir: str | Path,
    config: TrainingConfig,
    log: Callable[[str], None] = lambda message: None,
    progress: bool = False,
) -> TrainingResult:
    """Train on a dataset folder: split by world, fit, choose the threshold, score the test.

    progress: a bar of epochs done / total with the last losses on a terminal's stderr
    (husky_sim.progress; never in logs). `log` gets one line per epoch either way."""
    started = time.monotonic()
    torch.set_num_threads(config.threads)
    manifest = read_manifest(data_dir)
    splits = split_worlds(
        [shard["world_seed"] for shard in manifest["shards"]],
        config.seed,
        config.validation_fraction,
        config.test_fraction,
    )
    scans = {name: list(iter_scans(data_dir, set(seeds))) for name, seeds in splits.items()}
    network_config = replace(
        config.network, input_features=config.feature, point_head=config.point_head
    )
    generator = torch.Generator().manual_seed(config.seed)
    network = TraversabilityNetwork(network_config, generator)
    prepared = _prepare(network, scans["train"], config.small_obstacle_weight, config.balance_scans)
    log(
        f"worlds train/val/test {len(splits['train'])}/{len(splits['validation'])}/"
        f"{len(splits['test'])}, train scans {len(prepared)}, "
        f"parameters {network.parameter_count()}"
    )
    steps_per_epoch = max(1, math.ceil(len(prepared) / config.scans_per_step))
    total_steps = steps_per_epoch * config.epochs
    optimizer = torch.optim.AdamW(
        network.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay
    )
    deadline = started + 60.0 * config.max_minutes
    history: dict[str, list[float]] = {"train_loss": [], "validation_loss": [], "validation_f1": []}
    best_state, best_f1 = None, -1.0
    bar = progress_bar(total=config.epochs, desc="train", unit="epoch", enabled=progress)
    for epoch in range(config.epochs):
        offset = epoch * steps_per_epoch

        def schedule(step: int, offset: int = offset) -> float:
            progress = (offset + step) / max(total_steps, 1)
            return config.learning_rate * 0.5 * (1.0 + math.cos(math.pi * progress))

        losses = train_steps(
            network, prepared, config, steps_per_epoch, generator, optimizer, schedule, deadline
        )
        history["train_loss"].extend(losses)
        validation_loss, validation_f1 = _validate(network, scans["validation"])
        history["validation_loss"].append(validation_loss)
        history["validation_f1"].append(validation_f1)
        bar.set_postfix(
            loss=f"{np.mean(losses) if losses else float('nan'):.4f}",
            val_loss=f"{validation_loss:.4f}",
            val_f1=f"{validation_f1:.4f}",
            refresh=False,
        )
        bar.update()
        log(
            f"epoch {epoch + 1}/{config.epochs}: train loss "
            f"{np.mean(losses) if losses else float('nan'):.4f}, validation loss "
            f"{validation_loss:.4f}, validation F1 {validation_f1:.4f}, "
            f"{time.monotonic() - started:.0f} s"
        )
        if validation_f1 > best_f1 or not scans["validation"]:
            best_f1 = validation_f1
            best_state = {key: value.clone() for key, value in network.state_dict().items()}
        if time.monotonic() > deadline:
            log("time budget reached")
            break
    bar.close()
    if best_state is not None:
        network.load_state_dict(best_state)
    network.eval()
    threshold, validation_counts = _threshold(network, scans["validation"])
    seconds = time.monotonic() - started
    metrics = {
        "validation": validation_counts.as_dict(),
        "test": evaluate_scans(scans["test"], network, threshold),
    }
    return TrainingResult(network, threshold, splits, history, metrics, seconds)


def _validate(network: TraversabilityNetwork, scans: Sequence[Scan]) -> tuple[float, float]:
    """Validation BCE and best-threshold F1 (nan, nan without validation scans)."""
    if not scans:
        return float("nan"), float("nan")
    probabilities = np.concatenate(predict(network, scans))
    truth = np.concatenate([scan.traversable for scan in scans])
    clipped = np.clip(probabilities.astype(np.float64), 1e-7, 1 - 1e-7)
    loss = float(-np.mean(truth * np.log(clipped) + (~truth) * np.log(1 - clipped)))
    _, counts = best_f1_threshold(probabilities, truth)
    return loss, counts.f1


def _threshold(
    network: TraversabilityNetwork, scans: Sequence[Scan]
) -> tuple[float, ConfusionCounts]:
    """Best-F1 threshold on the validation scans (0.5 when there are none)."""
    if not scans:
        return 0.5, ConfusionCounts()
    probabilities = np.concatenate(predict(network, scans))
    truth = np.concatenate([scan.traversable for scan in scans])
    return best_f1_threshold(probabilities, truth)


def save_trained(result: TrainingResult, path: str | Path, data_dir: str | Path, config) -> None:
    """Write the model with its metadata: threshold, feature, data seeds, metrics, timing."""
    manifest = read_manifest(data_dir)
    training = asdict(config)
    training.pop("network")
    metadata = {
        "threshold": result.threshold,
        "input_features": result.network.config.input_features,
        "voxel_size": result.network.config.voxel_size,
        "parameter_count": result.network.parameter_count(),
        "dataset": {
            "seed": manifest["config"]["seed"],
            "config": manifest["config"],
            "scans": manifest["scans"],
            "points": manifest["points"],
        },
        "splits": result.splits,
        "training": training,
        "training_seconds": result.seconds,
        "metrics": result.metrics,
        "history": result.history,
    }
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    save_network(result.network, path, metadata)
