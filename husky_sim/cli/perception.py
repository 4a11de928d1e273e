"""CLI verbs of the traversability pipeline: `dataset`, `train`, `evaluate`, `classify`.

`add_perception_parsers(verbs)` registers the four sub-commands on the `husky-sim` parser;
`run_perception_command(args)` runs one and returns the exit code. Bad input raises InputError
(the caller prints it on one line and exits with 2).

Building the parsers imports nothing heavy (no numpy, torch or open3d: `husky-sim --help` answers
at once); each verb imports what it runs. The fixed value sets below are stated here for that
reason; tests/test_cli.py checks them against the modules that own them.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable
from pathlib import Path

from husky_sim.errors import InputError

PERCEPTION_VERBS: tuple[str, ...] = ("dataset", "train", "evaluate", "classify", "tune-geometric")
DEFAULT_MODEL_OUT = "assets/models/traversability.pt"
TRAVERSABLE_RGB = (95, 158, 160)  # the thesis' colours: cadet blue, not slate blue
OBSTACLE_RGB = (106, 90, 205)
COLUMNS: tuple[int, ...] = (512, 1024, 2048)  # LidarConfig.columns
FEATURES: tuple[str, ...] = ("occupancy", "occupancy_height", "occupancy_offsets")  # voxels
LOSSES: tuple[str, ...] = ("bce", "focal")  # training.LOSSES
BACKENDS: tuple[str, ...] = ("cnn", "geometric", "ground_truth")  # traversability.BACKENDS


def add_perception_parsers(
    verbs: argparse._SubParsersAction, handlers: dict[str, Callable] | None = None
) -> None:
    """Register the dataset, train, evaluate and classify verbs.

    handlers: the CLI's verb -> function table; when given, each verb is mapped to
    `run_perception_command` in it.
    """
    if handlers is not None:
        handlers.update(dict.fromkeys(PERCEPTION_VERBS, run_perception_command))
    dataset = verbs.add_parser("dataset", help="generate a labelled LiDAR traversability dataset")
    dataset.add_argument("--out", required=True, help="output folder (shards + manifest.json)")
    dataset.add_argument("--worlds", type=int, default=40, help="random worlds (default 40)")
    dataset.add_argument("--scans-per-world", type=int, default=4, help="scans per world")
    dataset.add_argument("--seed", type=int, default=0, help="dataset seed")
    dataset.add_argument(
        "--columns", type=int, default=1024, choices=COLUMNS, help="LiDAR columns (default 1024)"
    )
    dataset.add_argument("--world-size", type=float, default=50.0, help="world side (m)")
    dataset.add_argument("--max-slope", type=float, default=20.0, help="label slope limit (deg)")
    dataset.add_argument(
        "--sensors",
        default="OS1-128",
        help="LiDAR models drawn per scan, comma separated, or `all` (default OS1-128)",
    )
    for flag, default, metavar, what in (
        ("--mount-height", 0.7, "M", "sensor height above the ground (m)"),
        ("--noise-scale", 1.0, "X", "multiplier of the model's range noise"),
        ("--dropout", 0.0, "F", "fraction of returns lost"),
    ):
        dataset.add_argument(
            flag,
            type=float,
            nargs="+",
            default=[default],
            metavar=metavar,
            help=f"{what}: one value, or min max drawn per scan (default {default:g})",
        )
    dataset.add_argument(
        "--vegetation",
        action="store_true",
        help="add bushes, hedges, tall grass (hiding rocks), curbs and ditches to the worlds",
    )
    dataset.add_argument(
        "--quiet", action="store_true", help="no progress bar (there is none off a terminal)"
    )

    train = verbs.add_parser("train", help="train the traversability CNN on a dataset")
    train.add_argument("--data", required=True, help="dataset folder")
    train.add_argument("--out", default=DEFAULT_MODEL_OUT, help="model file (.pt)")
    train.add_argument("--epochs", type=int, default=20, help="passes over the training scans")
    train.add_argument("--seed", type=int, default=0, help="split, initialisation, batches")
    train.add_argument(
        "--feature", default="occupancy", choices=FEATURES, help="voxel input (default occupancy)"
    )
    train.add_argument("--loss", default="bce", choices=LOSSES, help="loss (default bce)")
    train.add_argument("--learning-rate", type=float, default=2e-3, help="AdamW peak rate")
    train.add_argument(
        "--small-obstacle-weight",
        type=float,
        default=1.0,
        help="loss weight of rock, box and curb points (default 1)",
    )
    train.add_argument(
        "--point-head",
        action="store_true",
        help="score each point from its voxel's feature and its offset in the voxel",
    )
    train.add_argument(
        "--balance-scans",
        action="store_true",
        help="every scan weighs the same in the loss, whatever its point count",
    )
    train.add_argument("--max-minutes", type=float, default=30.0, help="wall-clock budget")
    train.add_argument("--threads", type=int, default=1, help="torch threads (1: shared CPU)")

    evaluate = verbs.add_parser("evaluate", help="score the CNN and the geometric baseline")
    evaluate.add_argument("--data", required=True, help="dataset folder (every scan is scored)")
    evaluate.add_argument("--model", help="model file (default the shipped model)")
    evaluate.add_argument("--threshold", type=float, help="decision threshold (default model's)")
    evaluate.add_argument("--json", action="store_true", help="print one JSON object")

    tune = verbs.add_parser(
        "tune-geometric", help="tune the geometric baseline on a dataset's training worlds"
    )
    tune.add_argument("--data", required=True, help="dataset folder")
    tune.add_argument("--seed", type=int, default=0, help="train/validation/test split seed")
    tune.add_argument("--max-scans", type=int, default=0, help="use at most this many (0: all)")
    tune.add_argument(
        "--small-obstacle-weight",
        type=int,
        default=5,
        help="rock, box and curb points count this many times (default 5, the CNN's)",
    )

    classify = verbs.add_parser("classify", help="classify one scan (.npz, .pcd or .ply)")
    classify.add_argument("--scan", required=True, help="scan from `husky-sim scan`, or a cloud")
    classify.add_argument("--model", help="model file (default the shipped model)")
    classify.add_argument(
        "--backend", default="cnn", choices=BACKENDS, help="classifier (default cnn)"
    )
    classify.add_argument("--out", default="classified.npz", help="output .npz or coloured .ply")


def run_perception_command(args: argparse.Namespace) -> int:
    """Run the verb named by `args.verb`; returns the exit code (0 on success)."""
    handlers = {
        "dataset": _dataset,
        "train": _train,
        "evaluate": _evaluate,
        "classify": _classify,
        "tune-geometric": _tune_geometric,
    }
    if args.verb not in handlers:
        raise InputError(f"verb: expected one of {', '.join(PERCEPTION_VERBS)}, got {args.verb!r}")
    return handlers[args.verb](args)


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"{name}: expected a positive number, got {value}")


def _dataset(args: argparse.Namespace) -> int:
    from husky_sim.perception.dataset import DatasetConfig, generate_dataset

    for name in ("worlds", "scans_per_world", "world_size", "max_slope"):
        _positive(f"--{name.replace('_', '-')}", getattr(args, name))
    if args.seed < 0:
        raise InputError(f"--seed: expected a non-negative integer, got {args.seed}")
    if not 20.0 <= args.world_size <= 200.0:
        raise InputError(f"--world-size: expected 20 to 200 m, got {args.world_size:g}")
    if not 1.0 <= args.max_slope <= 89.0:
        raise InputError(f"--max-slope: expected 1 to 89 deg, got {args.max_slope:g}")
    config = DatasetConfig(
        worlds=args.worlds,
        scans_per_world=args.scans_per_world,
        seed=args.seed,
        columns=args.columns,
        world_size=args.world_size,
        max_slope=math.radians(args.max_slope),
        sensors=sensor_names(args.sensors),
        mount_height=_range("--mount-height", args.mount_height),
        noise_scale=_range("--noise-scale", args.noise_scale),
        dropout=_range("--dropout", args.dropout),
        vegetation=args.vegetation,
    )
    manifest = generate_dataset(config, args.out, progress=not args.quiet)
    print(
        f"{manifest['scans']} scans of {config.worlds} worlds, {manifest['points']} points, "
        f"{100 * manifest['traversable_fraction']:.1f}% traversable"
    )
    print(f"wrote {args.out}/ (manifest.json, {len(manifest['shards'])} shards)")
    return 0


def sensor_names(text: str) -> tuple[str, ...]:
    """`--sensors`: comma-separated LiDAR model names, or `all`; each checked."""
    from husky_sim.sensors.lidar_models import MODEL_NAMES, lidar_model

    if text.strip() == "all":
        return tuple(MODEL_NAMES)
    names = tuple(name.strip() for name in text.split(",") if name.strip())
    if not names:
        raise InputError(f"--sensors: expected model names or `all`, got {text!r}")
    for name in names:
        try:
            lidar_model(name)
        except InputError:
            known = ", ".join(MODEL_NAMES)
            raise InputError(f"--sensors: unknown LiDAR model {name!r} (known: {known})") from None
    return names


def _range(flag: str, values: list[float]) -> tuple[float, float]:
    """One value (a fixed one) or [min, max], finite, min <= max."""
    if len(values) not in (1, 2) or not all(math.isfinite(value) for value in values):
        raise InputError(f"{flag}: expected one value or min max, got {values}")
    low, high = values[0], values[-1]
    if low > high:
        raise InputError(f"{flag}: expected min <= max, got {low:g} {high:g}")
    return (low, high)


def _train(args: argparse.Namespace) -> int:
    from husky_sim.perception.training import TrainingConfig, save_trained, train
    from husky_sim.progress import progress_print

    _positive("--epochs", args.epochs)
    _positive("--learning-rate", args.learning_rate)
    _positive("--max-minutes", args.max_minutes)
    _positive("--threads", args.threads)
    if args.seed < 0:
        raise InputError(f"--seed: expected a non-negative integer, got {args.seed}")
    out = Path(args.out)
    if out.suffix != ".pt":
        raise InputError(f"--out: expected a .pt file name, got {args.out!r}")
    config = TrainingConfig(
        epochs=args.epochs,
        seed=args.seed,
        feature=args.feature,
        loss=args.loss,
        learning_rate=args.learning_rate,
        small_obstacle_weight=args.small_obstacle_weight,
        point_head=args.point_head,
        balance_scans=args.balance_scans,
        max_minutes=args.max_minutes,
        threads=args.threads,
    )
    result = train(args.data, config, log=progress_print, progress=True)
    save_trained(result, out, args.data, config)
    curves = plot_training_curves(result.history, out.with_suffix(".png"))
    test = result.metrics["test"]
    print(f"threshold {result.threshold:.4f} (best validation F1), {result.seconds:.0f} s")
    if test["scans"]:
        print(_table(test))
    print(f"wrote {out} and {curves}")
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from husky_sim.perception.dataset import iter_scans
    from husky_sim.perception.training import evaluate_by_sensor, evaluate_scans
    from husky_sim.perception.traversability import TraversabilityClassifier

    classifier = TraversabilityClassifier(args.model, "cnn", args.threshold)
    scans = list(iter_scans(args.data))
    result = evaluate_scans(scans, classifier.network, classifier.threshold)
    by_sensor = {}
    if len({scan.sensor for scan in scans}) > 1:
        by_sensor = evaluate_by_sensor(scans, classifier.network, classifier.threshold)
        result["by_sensor"] = by_sensor
    if args.json:
        print(json.dumps(result, sort_keys=True))
    else:
        print(f"{result['scans']} scans, {result['points']} points, ", end="")
        print(f"threshold {result['threshold']:.4f}")
        print(_table(result))
        print(f"CNN classify median {result['cnn_ms_median']:.1f} ms per scan")
        for name, row in by_sensor.items():
            low, high = row["mount_height_m"]
            print(f"\n{name} ({row['scans']} scans, mount {low:.2f}-{high:.2f} m)")
            print(_table(row))
    return 0


def _tune_geometric(args: argparse.Namespace) -> int:
    from husky_sim.perception.dataset import iter_scans, read_manifest
    from husky_sim.perception.geometric_tuning import tune_geometric
    from husky_sim.perception.training import split_worlds
    from husky_sim.progress import progress_print

    if args.seed < 0:
        raise InputError(f"--seed: expected a non-negative integer, got {args.seed}")
    if args.max_scans < 0:
        raise InputError(f"--max-scans: expected 0 or a positive count, got {args.max_scans}")
    manifest = read_manifest(args.data)
    seeds = [shard["world_seed"] for shard in manifest["shards"]]
    splits = split_worlds(seeds, args.seed, 0.1, 0.1)
    scans = list(iter_scans(args.data, set(splits["train"])))
    if args.max_scans:
        scans = scans[: args.max_scans]
    if args.small_obstacle_weight < 1:
        weight = args.small_obstacle_weight
        raise InputError(f"--small-obstacle-weight: expected a positive integer, got {weight}")
    config, counts, _ = tune_geometric(
        scans, small_obstacle_weight=args.small_obstacle_weight, log=progress_print
    )
    weighted = f"F1 {counts.f1:.4f} (small obstacles x{args.small_obstacle_weight})"
    print(f"{len(scans)} training scans of {len(splits['train'])} worlds: {weighted}")
    for name, value in vars(config).items():
        shown = f"{math.degrees(value):g} deg" if name == "max_slope" else f"{value:g} m"
        print(f"  {name}: {shown}")
    return 0


def _table(result: dict) -> str:
    """Markdown table: precision, recall, F1, IoU and accuracy of the CNN and the baseline."""
    lines = [
        "| classifier | precision | recall | F1 | IoU | accuracy |",
        "|---|---|---|---|---|---|",
    ]
    for name in ("cnn", "geometric", "geometric_tuned"):
        if name in result:
            row = result[name]
            values = " | ".join(
                f"{row[key]:.4f}" for key in ("precision", "recall", "f1", "iou", "accuracy")
            )
            lines.append(f"| {name} | {values} |")
    return "\n".join(lines)


def read_cloud(path: str | Path):
    """A scan file as a PointCloud-like object: .npz from `husky-sim scan`, or .pcd/.ply.

    Open3D files carry no sensor pose: the identity is assumed (points in the sensor frame).
    """
    from types import SimpleNamespace

    import numpy as np

    path = Path(path)
    if not path.is_file():
        raise InputError(f"--scan: file not found: {path}")
    if path.suffix == ".npz":
        try:
            with np.load(path, allow_pickle=False) as scan:
                points = scan["points"]
                position = scan["sensor_position"] if "sensor_position" in scan else np.zeros(3)
                rotation = scan["sensor_rotation"] if "sensor_rotation" in scan else np.eye(3)
        except (OSError, KeyError, ValueError) as error:
            raise InputError(f"--scan: {path}: not a scan file ({type(error).__name__})") from None
    elif path.suffix in (".pcd", ".ply"):
        from husky_sim.system import import_open3d

        o3d = import_open3d()
        points = np.asarray(o3d.io.read_point_cloud(str(path)).points, dtype=np.float32)
        position, rotation = np.zeros(3), np.eye(3)
    else:
        raise InputError(f"--scan: expected a .npz, .pcd or .ply file, got {path.name!r}")
    return SimpleNamespace(points=points, sensor_position=position, sensor_rotation=rotation)


def _classify(args: argparse.Namespace) -> int:
    import numpy as np

    from husky_sim.perception.traversability import TraversabilityClassifier
    from husky_sim.recording.outputs import atomic_write_npz

    if args.backend not in BACKENDS:
        raise InputError(f"--backend: expected one of {', '.join(BACKENDS)}, got {args.backend!r}")
    out = Path(args.out)
    if out.suffix not in (".npz", ".ply"):
        raise InputError(f"--out: expected a .npz or .ply file name, got {args.out!r}")
    cloud = read_cloud(args.scan)
    classifier = TraversabilityClassifier(args.model, args.backend)
    result = classifier.classify(cloud)
    traversable, obstacle = classifier.split_world(cloud, result.traversable_mask)
    if out.suffix == ".ply":
        from husky_sim.system import import_open3d

        o3d = import_open3d()
        colours = np.array([OBSTACLE_RGB, TRAVERSABLE_RGB], dtype=np.float64) / 255.0
        xyz = np.concatenate([traversable, obstacle])
        labelled = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz))
        flags = np.concatenate([np.ones(len(traversable), int), np.zeros(len(obstacle), int)])
        labelled.colors = o3d.utility.Vector3dVector(colours[flags])
        out.parent.mkdir(parents=True, exist_ok=True)
        o3d.io.write_point_cloud(str(out), labelled)
    else:
        atomic_write_npz(
            out,
            traversable_mask=result.traversable_mask,
            probabilities=result.probabilities,
            valid=result.valid,
            traversable_world=traversable,
            obstacle_world=obstacle,
        )
    print(
        f"{len(traversable)} traversable, {len(obstacle)} obstacle points, "
        f"{result.dropped} dropped (non-finite), {1000 * result.time_s:.1f} ms ({args.backend})"
    )
    print(f"wrote {out}")
    return 0


def plot_training_curves(history: dict[str, list[float]], path: str | Path) -> Path:
    """PNG of the training loss per step and the validation loss and F1 per epoch."""
    import matplotlib
    import numpy as np

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    figure, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    losses = np.asarray(history.get("train_loss", []), dtype=float)
    if losses.size:
        window = max(1, losses.size // 50)
        smooth = np.convolve(losses, np.ones(window) / window, mode="valid")
        left.plot(losses, alpha=0.3, label="step")
        left.plot(np.arange(smooth.size) + window - 1, smooth, label=f"mean of {window}")
    left.set(xlabel="step", ylabel="BCE", title="training loss")
    left.legend()
    epochs = np.arange(1, len(history.get("validation_loss", [])) + 1)
    right.plot(epochs, history.get("validation_loss", []), "o-", label="validation loss")
    right.plot(epochs, history.get("validation_f1", []), "s-", label="validation F1 (best thr.)")
    right.set(xlabel="epoch", title="validation")
    right.legend()
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path
